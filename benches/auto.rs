//! The check on every corpus asset: does `bake --bands auto --samples auto --quantize auto`
//! meet `--tolerance` against a bake with more bands and far more rays, and what does it cost
//! beside the fixed defaults? `cargo bench --bench auto` (docs/automatic.md).
//!
//! For each corpus model that bakes (compressed ones are refused by design and skipped) and each
//! environment, it runs the real CLI three ways: the reference (`--bands R --samples S --sampler
//! sobol --seed 99`), the fixed defaults (no options), and all-auto at each tolerance. Every
//! output is shaded as an engine would show it (`preview::shade_file`: each primitive under its
//! stored environment, dequantized) and compared with the reference: relative RMS of the shaded
//! radiance over all vertices and channels, the `--tolerance` measure. Rays and bytes come from
//! `--report`, times are the process's wall time.
//!
//! It fails (exit 1) if an all-auto bake whose bands converged misses its tolerance, or if its
//! report (`bands.converged`) and its warning disagree.
//!
//! Environment: `SHBAKE_AUTO_ENVS` (`:`-separated maps, `default` for the embedded sky; default
//! `default:` royal_esplanade_1k.hdr from ../shared), `SHBAKE_AUTO_TOLERANCES` (`0.01,0.05,0.25`,
//! the README's), `SHBAKE_AUTO_MAX_BANDS` (6, the CLI default), `SHBAKE_AUTO_REF_BANDS` (8),
//! `SHBAKE_AUTO_REF_SAMPLES` (4096), `SHBAKE_AUTO_MODELS` (only models whose path contains one of
//! these `,`-separated strings).

use serde_json::Value;
use shbake::shading::ErrorSum;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

fn var(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|s| !s.is_empty())
}

fn models(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            models(&p, out);
        } else if p.extension().is_some_and(|e| e == "gltf" || e == "glb") {
            out.push(p);
        }
    }
}

/// One bake through the CLI: exit code, stderr, the report and the wall time.
struct Run {
    code: i32,
    stderr: String,
    report: Value,
    seconds: f64,
}

fn bake(input: &Path, output: &Path, env: &str, args: &[String]) -> Run {
    let report = output.with_extension("json");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_shbake"));
    cmd.arg("bake").arg(input).arg("-o").arg(output);
    if env != "default" {
        cmd.arg("--env").arg(env);
    }
    cmd.args(args).arg("--report").arg(&report);
    let t = Instant::now();
    let out = cmd.output().expect("run shbake");
    let seconds = t.elapsed().as_secs_f64();
    let report = std::fs::read_to_string(&report)
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or(Value::Null);
    Run {
        code: out.status.code().unwrap_or(-1),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        report,
        seconds,
    }
}

fn shaded(path: &Path) -> Vec<[f32; 3]> {
    shbake::preview::shade_file(path, None)
        .unwrap_or_else(|e| panic!("shading {}: {e}", path.display()))
        .into_iter()
        .flat_map(|s| s.radiance)
        .collect()
}

/// What one bake stored and cost, and its error against the reference.
struct Outcome {
    bands: u64,
    rays: u64,
    bytes: u64,
    seconds: f64,
    error: f64,
    /// "f32", "u16" or "u8".
    storage: String,
    /// `bands.converged` of the report (true for fixed bands).
    converged: bool,
}

impl Outcome {
    fn of(run: &Run, error: f64) -> Self {
        let num = |v: &Value, k: &str| v[k].as_u64().unwrap_or(0);
        Outcome {
            bands: num(&run.report["bands"], "bands"),
            rays: num(&run.report, "rays"),
            bytes: num(&run.report, "bytes_added"),
            seconds: run.seconds,
            error,
            storage: run.report["quantization"]["storage"]
                .as_str()
                .unwrap_or("?")
                .into(),
            converged: run.report["bands"]["converged"].as_bool().unwrap_or(true),
        }
    }
}

struct Row {
    model: String,
    vertices: u64,
    env: String,
    tolerance: f64,
    fixed: Outcome,
    auto: Outcome,
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let corpus = root.join("../shared/corpus");
    if !corpus.exists() {
        eprintln!(
            "skipping: {} not found (the corpus lives beside the project)",
            corpus.display()
        );
        return;
    }
    let envs: Vec<String> = var("SHBAKE_AUTO_ENVS")
        .map(|s| s.split(':').map(str::to_string).collect())
        .unwrap_or_else(|| {
            vec![
                "default".into(),
                corpus
                    .join("env/hdr_polyhaven_1k/royal_esplanade_1k.hdr")
                    .to_string_lossy()
                    .into_owned(),
            ]
        });
    let tolerances: Vec<f64> = var("SHBAKE_AUTO_TOLERANCES")
        .unwrap_or_else(|| "0.01,0.05,0.25".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let num = |name: &str, d: usize| var(name).and_then(|s| s.parse().ok()).unwrap_or(d);
    let max_bands = num("SHBAKE_AUTO_MAX_BANDS", shbake::bake::DEFAULT_MAX_BANDS);
    let ref_bands = num("SHBAKE_AUTO_REF_BANDS", 8);
    let ref_samples = num("SHBAKE_AUTO_REF_SAMPLES", 4096);
    let filter: Vec<String> = var("SHBAKE_AUTO_MODELS")
        .map(|s| s.split(',').map(str::to_string).collect())
        .unwrap_or_default();

    let mut all = Vec::new();
    models(&corpus.join("models"), &mut all);
    all.retain(|p| {
        let s = p.to_string_lossy();
        filter.is_empty() || filter.iter().any(|f| s.contains(f.as_str()))
    });
    let work = std::env::temp_dir().join("shbake-bench-auto");
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).expect("work dir");
    let s = |x: usize| x.to_string();
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    for (mi, model) in all.iter().enumerate() {
        let name = model
            .strip_prefix(corpus.join("models"))
            .unwrap_or(model)
            .to_string_lossy()
            .into_owned();
        for (ei, env) in envs.iter().enumerate() {
            let env_name = Path::new(env)
                .file_stem()
                .map_or(env.clone(), |s| s.to_string_lossy().into_owned());
            let dir = work.join(format!("{mi}-{ei}"));
            std::fs::create_dir_all(&dir).expect("dir");
            let fixed_out = dir.join("fixed.glb");
            let fixed = bake(model, &fixed_out, env, &[]);
            if fixed.code == 4 {
                eprintln!(
                    "skipping {name}: refused by design ({})",
                    fixed.stderr.trim()
                );
                break;
            }
            assert_eq!(fixed.code, 0, "{name}: {}", fixed.stderr);
            let ref_out = dir.join("reference.glb");
            let reference = bake(
                model,
                &ref_out,
                env,
                &[
                    "--bands".into(),
                    s(ref_bands),
                    "--samples".into(),
                    s(ref_samples),
                    "--sampler".into(),
                    "sobol".into(),
                    "--seed".into(),
                    "99".into(),
                ],
            );
            assert_eq!(reference.code, 0, "{name}: {}", reference.stderr);
            let r = shaded(&ref_out);
            let fixed_err = ErrorSum::between(&r, &shaded(&fixed_out)).relative_rms();
            for &t in &tolerances {
                let auto_out = dir.join(format!("auto-{t}.glb"));
                let auto = bake(
                    model,
                    &auto_out,
                    env,
                    &[
                        "--bands".into(),
                        "auto".into(),
                        "--max-bands".into(),
                        s(max_bands),
                        "--samples".into(),
                        "auto".into(),
                        "--quantize".into(),
                        "auto".into(),
                        "--tolerance".into(),
                        t.to_string(),
                    ],
                );
                assert_eq!(auto.code, 0, "{name}: {}", auto.stderr);
                let err = ErrorSum::between(&r, &shaded(&auto_out)).relative_rms();
                let row = Row {
                    model: name.clone(),
                    vertices: fixed.report["vertices"].as_u64().unwrap_or(0),
                    env: env_name.clone(),
                    tolerance: t,
                    fixed: Outcome::of(&fixed, fixed_err),
                    auto: Outcome::of(&auto, err),
                };
                // The report and the warning agree, and only a bake that says it did not
                // converge may miss the tolerance.
                let warned = auto.stderr.contains("bands auto did not converge");
                if row.auto.converged == warned {
                    failures.push(format!(
                        "{name} under {env_name}: report says converged = {}, but the warning was {}printed",
                        row.auto.converged,
                        if warned { "" } else { "not " }
                    ));
                }
                if row.auto.converged && err > t {
                    failures.push(format!(
                        "{name} under {env_name}: converged auto bake is {err:.4} from the reference, above {t}"
                    ));
                }
                eprintln!(
                    "{name} [{env_name}, T {t}]: fixed {} bands {} rays {} B {:.4}; auto {} bands {} {} rays {} B {:.4}{} (reference {:.1} s)",
                    row.fixed.bands, row.fixed.rays, row.fixed.bytes, row.fixed.error,
                    row.auto.bands, row.auto.storage, row.auto.rays, row.auto.bytes, row.auto.error,
                    if row.auto.converged { "" } else { " (not converged, warned)" },
                    reference.seconds
                );
                rows.push(row);
            }
        }
    }
    print!("{}", table(&rows));
    if failures.is_empty() {
        println!("\nevery converged all-auto bake met its tolerance; every other one said it had not converged");
    } else {
        for f in &failures {
            println!("FAIL {f}");
        }
        std::process::exit(1);
    }
}

fn table(rows: &[Row]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| model | verts | environment | T | fixed bands | fixed rays M | fixed bytes added | fixed s | fixed error | auto bands | storage | auto rays M | auto bytes added | auto s | auto error | converged | meets T | bytes ÷ fixed | rays ÷ fixed |"
    );
    let _ = writeln!(s, "|{}", "---|".repeat(19));
    for r in rows {
        let ratio = |a: u64, b: u64| {
            if b == 0 {
                if a == 0 {
                    "0 / 0".into()
                } else {
                    "–".into()
                }
            } else {
                format!("{:.2}", a as f64 / b as f64)
            }
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.2} | {} | {:.2} | {:.4} | {} | {} | {:.2} | {} | {:.2} | {:.4} | {} | {} | {} | {} |",
            r.model,
            r.vertices,
            r.env,
            r.tolerance,
            r.fixed.bands,
            r.fixed.rays as f64 / 1e6,
            r.fixed.bytes,
            r.fixed.seconds,
            r.fixed.error,
            r.auto.bands,
            r.auto.storage,
            r.auto.rays as f64 / 1e6,
            r.auto.bytes,
            r.auto.seconds,
            r.auto.error,
            if r.auto.converged { "yes" } else { "no" },
            if r.auto.error <= r.tolerance { "yes" } else { "no" },
            ratio(r.auto.bytes, r.fixed.bytes),
            ratio(r.auto.rays, r.fixed.rays),
        );
    }
    // One line per environment × tolerance.
    let mut keys: Vec<(String, String)> = rows
        .iter()
        .map(|r| (r.env.clone(), r.tolerance.to_string()))
        .collect();
    keys.sort();
    keys.dedup();
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "| environment | T | models | auto meets T | auto not converged (warned) | fixed defaults meet T | where they do, auto meets T with fewer bytes and no more rays | auto fewer bytes | auto fewer rays (or both none) | fixed error range | auto error range |"
    );
    let _ = writeln!(s, "|{}", "---|".repeat(11));
    for (env, t) in keys {
        let g: Vec<&Row> = rows
            .iter()
            .filter(|r| r.env == env && r.tolerance.to_string() == t)
            .collect();
        let count = |f: &dyn Fn(&Row) -> bool| g.iter().filter(|r| f(r)).count();
        let range = |f: &dyn Fn(&Row) -> f64| {
            let v: Vec<f64> = g.iter().map(|r| f(r)).collect();
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(0.0, f64::max);
            format!("{:.2}–{:.2}%", 100.0 * lo, 100.0 * hi)
        };
        let _ = writeln!(
            s,
            "| {env} | {t} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            g.len(),
            count(&|r| r.auto.error <= r.tolerance),
            count(&|r| !r.auto.converged),
            count(&|r| r.fixed.error <= r.tolerance),
            count(&|r| r.fixed.error <= r.tolerance
                && r.auto.error <= r.tolerance
                && r.auto.bytes < r.fixed.bytes
                && r.auto.rays <= r.fixed.rays),
            count(&|r| r.auto.bytes < r.fixed.bytes),
            count(&|r| r.auto.rays < r.fixed.rays || (r.fixed.rays == 0 && r.auto.rays == 0)),
            range(&|r| r.fixed.error),
            range(&|r| r.auto.error),
        );
    }
    s
}
