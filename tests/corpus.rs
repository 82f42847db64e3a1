//! End-to-end tier: the `shbake` binary on the shared corpus (../shared/corpus/models), checked
//! by the Khronos glTF-Validator and read back with the test's own decoder (tests/common), plus
//! the spec's test vectors and closed forms through the whole pipeline (glTF in → glTF out).
//!
//! Run: `cargo test --release --test integration corpus:: -- --nocapture` (prints per-asset
//! timings and the validator warnings seen). Without ../shared or the validator the corpus tests
//! skip with a one-line message, except under `CI=true`, where they fail.

use crate::common::{
    self, corpus, json_of, list, read_doc, shbake, shbake_env, tempdir, validator_report, Doc,
};
use serde_json::Value;
use shbake::accel::Simd;
use std::collections::BTreeSet;
use std::path::Path;
use std::time::Instant;

/// Rays per vertex of the corpus bakes: 64 in release (the corpus setting of the README's figures); 4 in debug
/// builds, where tracing is ~40x slower (ReciprocatingSaw: 34 s at 8 rays), so that a debug
/// `cargo test` stays within minutes.
const SAMPLES: &str = if cfg!(debug_assertions) { "4" } else { "64" };

const EXT: &str = "EXT_sh_radiance_transfer";
/// 1/(2√π) = y_0^0: the largest possible band-0 transfer (∫ V·max(n·ω,0)/π dω · y_00 ≤ y_00).
const Y00: f64 = 0.282_094_791_773_878_14;

/// Every .gltf/.glb under `dir`, as paths relative to it, sorted.
fn models(dir: &Path) -> Vec<String> {
    list(dir)
        .into_iter()
        .filter(|p| p.ends_with(".gltf") || p.ends_with(".glb"))
        .collect()
}

/// Compression extensions an asset requires (shbake must refuse these).
fn required_compression(json: &Value) -> Vec<String> {
    json["extensionsRequired"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .filter(|e| *e == "KHR_draco_mesh_compression" || *e == "EXT_meshopt_compression")
        .map(str::to_string)
        .collect()
}

fn flat_name(rel: &str) -> String {
    rel.replace(['/', '.'], "_")
}

/// Bakes `input` to `output` through the binary with `extra` options and asserts success, empty
/// stdout and the one-paragraph summary on stderr. Returns the stderr.
fn bake_ok(input: &Path, output: &Path, extra: &[&str]) -> String {
    let mut args: Vec<String> = vec![
        "bake".into(),
        input.display().to_string(),
        "-o".into(),
        output.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let run = shbake(&args);
    assert_eq!(
        run.code,
        0,
        "shbake {}: exit {}:\n{}",
        args.join(" "),
        run.code,
        run.stderr
    );
    assert!(run.stdout.is_empty(), "stdout not empty: {}", run.stdout);
    assert_summary(&run.stderr);
    assert!(output.is_file(), "{} not written", output.display());
    run.stderr
}

/// The bake summary: one paragraph naming primitives, vertices, rays, time and Mrays/s.
fn assert_summary(stderr: &str) {
    let first = stderr.lines().next().unwrap_or("");
    for needle in [
        "baked ",
        " primitive placements, ",
        " vertices, ",
        " rays in ",
        " s (",
        " Mrays/s); total ",
    ] {
        assert!(first.contains(needle), "summary lacks {needle:?}: {stderr}");
    }
    // The numbers are numbers.
    let after = first.split(": ").nth(1).unwrap_or("");
    let placements: usize = after
        .split(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("placement count in {first:?}"));
    assert!(placements > 0, "{first}");
}

/// Warnings (severity 1) of a validator report, by code, excluding the unknown-extension notice.
fn warning_codes(report: &Value) -> BTreeSet<String> {
    common::messages(report, 1)
        .into_iter()
        .map(|(c, _)| c)
        .filter(|c| c != "UNSUPPORTED_EXTENSION")
        .collect()
}

/// Validates a bake output: zero errors; warnings only those the input already had; every image
/// decodes (the validator reads image headers of data-URI, bufferView and external images).
/// Returns the output's warning messages. `None` when the validator is missing (skip).
fn validate_output(input: &Path, output: &Path) -> Option<Vec<String>> {
    let report = validator_report(output)?;
    let errors = common::messages(&report, 0);
    assert!(
        errors.is_empty() && report["issues"]["numErrors"] == 0,
        "{}: validator errors:\n{}",
        output.display(),
        errors
            .iter()
            .map(|(_, m)| m.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    );
    let out_warnings = warning_codes(&report);
    if !out_warnings.is_empty() {
        let input_report = validator_report(input)?;
        let input_warnings = warning_codes(&input_report);
        let new: Vec<&String> = out_warnings.difference(&input_warnings).collect();
        assert!(
            new.is_empty(),
            "{}: warnings the input {} does not have: {new:?}\n{:?}",
            output.display(),
            input.display(),
            common::messages(&report, 1)
        );
    }
    let images = json_of(output)["images"].as_array().map_or(0, Vec::len);
    let resources = report["info"]["resources"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    for i in 0..images {
        let pointer = format!("/images/{i}");
        let r = resources
            .iter()
            .find(|r| r["pointer"] == pointer.as_str())
            .unwrap_or_else(|| panic!("{}: no resource {pointer}", output.display()));
        assert!(
            r["image"]["width"].as_u64().unwrap_or(0) > 0,
            "{}: {pointer} did not decode: {r}",
            output.display()
        );
    }
    Some(
        common::messages(&report, 1)
            .into_iter()
            .map(|(_, m)| m)
            .collect(),
    )
}

/// Checks what the output must contain: the extension declared once, every baked primitive's
/// coefficients finite with one set per vertex, and 0 ≤ g_0 ≤ y_00 (visibility ∈ [0, 1]).
fn check_coefficients(output: &Path) -> Doc {
    let doc = read_doc(output);
    let used: Vec<&str> = doc.json["extensionsUsed"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .filter(|e| *e == EXT)
        .collect();
    assert_eq!(used.len(), 1, "{}: extensionsUsed", output.display());
    let baked = doc.baked_primitives();
    assert!(!baked.is_empty(), "{}: nothing baked", output.display());
    for &(m, p) in &baked {
        let (bands, g) = doc.coefficients(m, p);
        let n2 = bands * bands;
        let pos = doc.prim(m, p)["attributes"]["POSITION"].as_u64().unwrap() as usize;
        let count = doc.json["accessors"][pos]["count"].as_u64().unwrap() as usize;
        assert_eq!(
            g.len(),
            count * n2,
            "{}: mesh {m} prim {p}",
            output.display()
        );
        for (v, c) in g.chunks_exact(n2).enumerate() {
            assert!(
                c.iter().all(|x| x.is_finite()),
                "{}: mesh {m} prim {p} vertex {v}: {c:?}",
                output.display()
            );
            let g0 = f64::from(c[0]);
            assert!(
                (0.0..=Y00 + 1e-6).contains(&g0),
                "{}: mesh {m} prim {p} vertex {v}: g0 = {g0}",
                output.display()
            );
        }
    }
    doc
}

/// `shbake inspect` (text and JSON) on a baked output.
fn check_inspect(output: &Path, baked_primitives: usize) {
    let run = shbake(&["inspect", &output.display().to_string()]);
    assert_eq!(run.code, 0, "inspect {}: {}", output.display(), run.stderr);
    assert!(
        run.stdout.starts_with(&format!("{EXT}: used\n")),
        "inspect {}:\n{}",
        output.display(),
        run.stdout
    );
    assert!(
        run.stdout
            .contains(&format!("primitives: {baked_primitives}\n")),
        "inspect {}: expected {baked_primitives} primitives:\n{}",
        output.display(),
        run.stdout
    );
    let run = shbake(&["inspect", "--json", &output.display().to_string()]);
    assert_eq!(
        run.code,
        0,
        "inspect --json {}: {}",
        output.display(),
        run.stderr
    );
    let v: Value = serde_json::from_str(&run.stdout).expect("inspect --json is JSON");
    assert_eq!(v["extension"], EXT);
    assert_eq!(v["declared"], true);
    let prims = v["primitives"].as_array().expect("primitives");
    assert_eq!(prims.len(), baked_primitives);
    for p in prims {
        assert!(p.get("error").is_none(), "inspect error: {p}");
        assert!(p["vertices"].as_u64().unwrap_or(0) > 0, "{p}");
    }
}

/// `shbake render` → a PNG of the requested size.
fn check_render(output: &Path, png: &Path) {
    let run = shbake(&[
        "render",
        &output.display().to_string(),
        "-o",
        &png.display().to_string(),
        "--width",
        "96",
        "--height",
        "64",
    ]);
    assert_eq!(run.code, 0, "render {}: {}", output.display(), run.stderr);
    let bytes = std::fs::read(png).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let reader = decoder.read_info().expect("PNG");
    let info = reader.info();
    assert_eq!((info.width, info.height), (96, 64));
}

// ---------------------------------------------------------------------------------------------
// 1. The whole corpus

/// The assets that must be refused (compressed geometry), by relative path.
const COMPRESSED: [&str; 4] = [
    "Box/glTF-Draco/Box.gltf",
    "Duck/glTF-Draco/Duck.gltf",
    "gltf-transform/BoxMeshopt.glb",
    "gltf-transform/BoxMeshopt.gltf",
];

#[test]
fn every_corpus_model_bakes_validates_and_inspects() {
    let Some(corpus) = corpus() else { return };
    let dir = corpus.join("models");
    let all = models(&dir);
    assert!(all.len() >= 25, "corpus has only {} models", all.len());
    let out = tempdir();
    let mut compressed = Vec::new();
    let mut warnings_seen: Vec<String> = Vec::new();
    let started = Instant::now();
    for rel in &all {
        let input = dir.join(rel);
        let json = json_of(&input);
        let needs = required_compression(&json);
        let output = out.path().join(format!("{}.glb", flat_name(rel)));
        let t = Instant::now();
        if !needs.is_empty() {
            compressed.push(rel.clone());
            let args = [
                "bake".to_string(),
                input.display().to_string(),
                "-o".into(),
                output.display().to_string(),
                "--samples".into(),
                SAMPLES.into(),
            ];
            let run = shbake(&args);
            let mut needles: Vec<&str> = needs.iter().map(String::as_str).collect();
            needles.push(rel.rsplit('/').next().unwrap());
            common::assert_fails(&run, &args, 4, &needles);
            assert!(!output.exists(), "{rel}: output left behind");
            eprintln!("refused  {rel} ({:.2} s)", t.elapsed().as_secs_f64());
            continue;
        }
        let stderr = bake_ok(&input, &output, &["--samples", SAMPLES, "--threads", "2"]);
        let bake_time = t.elapsed();
        let doc = check_coefficients(&output);
        let baked = doc.baked_primitives().len();
        check_inspect(&output, baked);
        if let Some(w) = validate_output(&input, &output) {
            for m in w {
                warnings_seen.push(format!("{rel}: {m}"));
            }
        }
        eprintln!(
            "baked    {rel}: bake {:.2} s, checks {:.2} s; {}",
            bake_time.as_secs_f64(),
            (t.elapsed() - bake_time).as_secs_f64(),
            stderr
                .lines()
                .next()
                .unwrap_or("")
                .split(": ")
                .nth(1)
                .unwrap_or("")
        );
    }
    let leftovers: Vec<String> = list(out.path())
        .into_iter()
        .filter(|f| f.ends_with(".tmp") || f.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    compressed.sort();
    assert_eq!(
        compressed, COMPRESSED,
        "compressed assets found in the corpus"
    );
    eprintln!(
        "corpus: {} models in {:.1} s; validator warnings seen ({}):",
        all.len(),
        started.elapsed().as_secs_f64(),
        warnings_seen.len()
    );
    for w in &warnings_seen {
        eprintln!("  {w}");
    }
}

/// Outputs whose inputs have textures, written as .gltf into another folder: every image still
/// resolves and decodes, external images are copied beside the output.
#[test]
fn textured_models_keep_their_images_in_gltf_output_elsewhere() {
    let Some(corpus) = corpus() else { return };
    let dir = corpus.join("models");
    let out = tempdir();
    for rel in [
        "BoxTextured/glTF/BoxTextured.gltf",
        "Duck/glTF-Binary/Duck.glb",
        "Duck/glTF-Embedded/Duck.gltf",
        "DamagedHelmet/glTF-Binary/DamagedHelmet.glb",
        "CesiumMilkTruck/glTF/CesiumMilkTruck.gltf",
        "Suzanne/glTF/Suzanne.gltf",
    ] {
        let input = dir.join(rel);
        let t = Instant::now();
        let stem = rel.rsplit('/').next().unwrap().split('.').next().unwrap();
        let output = out
            .path()
            .join(flat_name(rel))
            .join("nested")
            .join(format!("{stem}.gltf"));
        bake_ok(&input, &output, &["--samples", "16", "--threads", "2"]);
        let doc = check_coefficients(&output);
        let json = &doc.json;
        let images = json["images"].as_array().cloned().unwrap_or_default();
        assert!(!images.is_empty(), "{rel}: images lost");
        let in_images = json_of(&input)["images"].as_array().map_or(0, Vec::len);
        assert_eq!(images.len(), in_images, "{rel}: image count");
        let folder = output.parent().unwrap();
        for (i, img) in images.iter().enumerate() {
            match img["uri"].as_str() {
                Some(uri) if !uri.starts_with("data:") => {
                    let f = folder.join(uri);
                    assert!(f.is_file(), "{rel}: image {i} {uri} not beside the output");
                    assert!(std::fs::metadata(&f).unwrap().len() > 0);
                }
                Some(_) => {}
                None => assert!(img["bufferView"].is_u64(), "{rel}: image {i} has no source"),
            }
        }
        // The .bin beside it.
        for b in json["buffers"].as_array().into_iter().flatten() {
            if let Some(uri) = b["uri"].as_str().filter(|u| !u.starts_with("data:")) {
                assert!(folder.join(uri).is_file(), "{rel}: buffer {uri}");
            }
        }
        validate_output(&input, &output);
        check_inspect(&output, doc.baked_primitives().len());
        eprintln!("gltf out {rel}: {:.2} s", t.elapsed().as_secs_f64());
    }
}

#[test]
fn render_writes_png_for_a_few_outputs() {
    let Some(corpus) = corpus() else { return };
    let dir = corpus.join("models");
    let out = tempdir();
    for rel in [
        "Box/glTF-Binary/Box.glb",
        "SimpleMeshes/glTF/SimpleMeshes.gltf",
        "Duck/glTF-Binary/Duck.glb",
    ] {
        let baked = out.path().join(format!("{}.glb", flat_name(rel)));
        bake_ok(&dir.join(rel), &baked, &["--samples", "16"]);
        check_render(&baked, &out.path().join(format!("{}.png", flat_name(rel))));
    }
}

/// Interreflected bakes of textured corpus assets: valid output, inspect and render work, the
/// transfer is RGB where the texture is coloured, and bounced light only ever adds: band 0 of
/// every channel is ≥ the shadowed band 0 of the same rays (same seed) and ≤ y_0^0 (albedo ≤ 1
/// under a unit white sky cannot reflect more than arrives).
#[test]
fn interreflected_textured_models_validate_and_render() {
    let Some(corpus) = corpus() else { return };
    let dir = corpus.join("models");
    let out = tempdir();
    for (rel, rgb) in [
        ("Duck/glTF-Binary/Duck.glb", true),
        // The texture sampled at the box's corners is grey: a mono transfer is right there.
        ("BoxTextured/glTF/BoxTextured.gltf", false),
        ("CesiumMilkTruck/glTF/CesiumMilkTruck.gltf", true),
    ] {
        let input = dir.join(rel);
        let ir = out.path().join(format!("{}.ir.glb", flat_name(rel)));
        let sh = out.path().join(format!("{}.sh.glb", flat_name(rel)));
        let common = ["--samples", "32", "--pack", "custom"];
        let mut args = common.to_vec();
        args.extend(["--transfer", "interreflected", "--bounces", "2"]);
        let stderr = bake_ok(&input, &ir, &args);
        assert!(stderr.contains("interreflection: "), "{stderr}");
        bake_ok(&input, &sh, &common);
        validate_output(&input, &ir);
        let doc = read_doc(&ir);
        let baked = doc.baked_primitives();
        check_inspect(&ir, baked.len());
        check_render(&ir, &out.path().join(format!("{}.png", flat_name(rel))));
        let shadowed = read_doc(&sh);
        for &(m, p) in &baked {
            let ext = &doc.prim(m, p)["extensions"][EXT];
            assert_eq!(ext["transfer"], "interreflected");
            let ch = ext["channels"].as_u64().unwrap_or(1) as usize;
            if rgb {
                assert_eq!(ch, 3, "{rel}: mesh {m} prim {p} should be RGB");
            }
            let (bands, g) = doc.coefficients(m, p);
            let (_, s) = shadowed.coefficients(m, p);
            let per = bands * bands * ch;
            for (v, (gv, sv)) in g
                .chunks_exact(per)
                .zip(s.chunks_exact(bands * bands))
                .enumerate()
            {
                for (c, &g0) in gv.iter().take(ch).enumerate() {
                    let g0 = f64::from(g0);
                    assert!(g0.is_finite() && g0 <= Y00 + 1e-6, "{rel} v{v} c{c}: {g0}");
                    assert!(
                        g0 >= f64::from(sv[0]) - 1e-7,
                        "{rel} v{v} c{c}: {g0} < shadowed {}",
                        sv[0]
                    );
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 2. Determinism across thread counts and runs

/// Every corpus asset that bakes gives the same bytes at `--threads 1`, `2` and `4`
/// (more threads than this machine's cores: the split of work changes, the result must not) and
/// across two runs at the same count, for shadowed (bundle tracing) and interreflected (closest
/// hits and the coupled bounce pass) transfer.
#[test]
fn every_corpus_asset_is_byte_identical_at_1_2_4_threads_and_across_runs() {
    let Some(corpus) = corpus() else { return };
    let dir = corpus.join("models");
    let out = tempdir();
    let samples = if cfg!(debug_assertions) { "2" } else { "16" };
    let mut checked = 0;
    for rel in models(&dir) {
        let input = dir.join(&rel);
        if !required_compression(&json_of(&input)).is_empty() {
            continue;
        }
        for transfer in ["shadowed", "interreflected"] {
            let base = out.path().join(flat_name(&rel)).join(transfer);
            let mut glbs = Vec::new();
            for (run, threads) in [("a", "1"), ("b", "2"), ("c", "4"), ("d", "4")] {
                let o = base.join(run).join("out.glb");
                let args = [
                    "--transfer",
                    transfer,
                    "--bounces",
                    "1",
                    "--samples",
                    samples,
                    "--threads",
                    threads,
                ];
                bake_ok(&input, &o, &args);
                glbs.push(std::fs::read(&o).unwrap());
            }
            assert!(
                glbs[0] == glbs[1],
                "{rel} {transfer}: --threads 1 and 2 differ"
            );
            assert!(
                glbs[1] == glbs[2],
                "{rel} {transfer}: --threads 2 and 4 differ"
            );
            assert!(
                glbs[2] == glbs[3],
                "{rel} {transfer}: two runs at --threads 4 differ"
            );
        }
        checked += 1;
    }
    assert!(checked >= 20, "only {checked} corpus assets baked");
    eprintln!("{checked} corpus assets byte-identical at --threads 1, 2, 4 and across runs");
}

/// Every traversal path this CPU can run (`SHBAKE_SIMD`: the ray streams of AVX-512, AVX2 and
/// portable code, and the scalar path) bakes the same bytes: shadowed bakes (bundles) of the
/// saw's thin instanced parts and the helmet, and an interreflected bake (closest hits).
#[test]
fn every_traversal_path_bakes_identical_bytes() {
    let Some(corpus) = corpus() else { return };
    let models = corpus.join("models");
    let out = tempdir();
    let samples = if cfg!(debug_assertions) { "4" } else { "64" };
    let cases: [(&str, &[&str]); 3] = [
        (
            "ReciprocatingSaw/glTF-Binary/ReciprocatingSaw.glb",
            &["--transfer", "shadowed"],
        ),
        (
            "DamagedHelmet/glTF-Binary/DamagedHelmet.glb",
            &["--transfer", "shadowed"],
        ),
        (
            "DamagedHelmet/glTF-Binary/DamagedHelmet.glb",
            &["--transfer", "interreflected", "--bounces", "1"],
        ),
    ];
    let paths = Simd::available();
    assert!(paths.contains(&Simd::Portable) && paths.contains(&Simd::Scalar));
    for (case, (rel, extra)) in cases.iter().enumerate() {
        let mut first: Option<(Simd, Vec<u8>)> = None;
        for &path in &paths {
            let o = out.path().join(format!("{case}-{path}.glb"));
            let mut args = vec!["bake".to_string(), models.join(rel).display().to_string()];
            args.extend(["-o", &o.display().to_string(), "--samples", samples].map(String::from));
            args.extend(extra.iter().map(|s| s.to_string()));
            let run = shbake_env(None, &[("SHBAKE_SIMD", path.name())], &args);
            assert_eq!(run.code, 0, "SHBAKE_SIMD={path} {args:?}:\n{}", run.stderr);
            let bytes = std::fs::read(&o).unwrap();
            match &first {
                None => first = Some((path, bytes)),
                Some((p0, b0)) => assert!(
                    *b0 == bytes,
                    "{rel} {extra:?}: the {p0} and {path} paths bake different bytes"
                ),
            }
        }
    }
    eprintln!("paths {paths:?} bake identical bytes");
}

#[test]
fn outputs_are_byte_identical_across_threads_and_runs() {
    let Some(corpus) = corpus() else { return };
    let dir = corpus.join("models");
    let out = tempdir();
    for rel in [
        "SimpleMeshes/glTF/SimpleMeshes.gltf", // one mesh on two nodes
        "CesiumMilkTruck/glTF/CesiumMilkTruck.gltf", // instanced wheels, shadowing
        "OrientationTest/glTF-Binary/OrientationTest.glb", // 13 placements shadowing each other
        "Duck/glTF-Binary/Duck.glb",
    ] {
        let input = dir.join(rel);
        let base = out.path().join(flat_name(rel));
        let mut glbs = Vec::new();
        for (run, threads) in [("a", "1"), ("b", "2"), ("c", "2")] {
            let o = base.join(run).join("out.glb");
            bake_ok(&input, &o, &["--samples", SAMPLES, "--threads", threads]);
            glbs.push(std::fs::read(&o).unwrap());
        }
        assert!(glbs[0] == glbs[1], "{rel}: --threads 1 and 2 differ (.glb)");
        assert!(glbs[1] == glbs[2], "{rel}: two runs differ (.glb)");
        let mut gltfs = Vec::new();
        for (run, threads) in [("d", "1"), ("e", "2")] {
            let o = base.join(run).join("out.gltf");
            bake_ok(&input, &o, &["--samples", SAMPLES, "--threads", threads]);
            let files = list(o.parent().unwrap());
            let contents: Vec<(String, Vec<u8>)> = files
                .iter()
                .map(|f| {
                    (
                        f.clone(),
                        std::fs::read(o.parent().unwrap().join(f)).unwrap(),
                    )
                })
                .collect();
            gltfs.push(contents);
        }
        assert_eq!(
            gltfs[0].iter().map(|f| &f.0).collect::<Vec<_>>(),
            gltfs[1].iter().map(|f| &f.0).collect::<Vec<_>>(),
            "{rel}: .gltf output file sets differ"
        );
        assert!(
            gltfs[0].iter().any(|f| f.0.ends_with(".bin")),
            "{rel}: no .bin beside the .gltf"
        );
        for (a, b) in gltfs[0].iter().zip(&gltfs[1]) {
            assert!(
                a.1 == b.1,
                "{rel}: {} differs between --threads 1 and 2",
                a.0
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 3. Re-baking a baked output

fn attribute_names(doc: &Doc) -> Vec<Vec<String>> {
    doc.json["meshes"]
        .as_array()
        .into_iter()
        .flatten()
        .flat_map(|m| m["primitives"].as_array().cloned().unwrap_or_default())
        .map(|p| {
            p["attributes"]
                .as_object()
                .map(|a| a.keys().cloned().collect())
                .unwrap_or_default()
        })
        .collect()
}

#[test]
fn rebake_gives_same_coefficients_without_stacking_attributes() {
    let Some(corpus) = corpus() else { return };
    let dir = corpus.join("models");
    let out = tempdir();
    for rel in [
        "Duck/glTF-Binary/Duck.glb",
        "CesiumMilkTruck/glTF/CesiumMilkTruck.gltf",
        "SimpleSparseAccessor/glTF/SimpleSparseAccessor.gltf",
    ] {
        let once = out.path().join(format!("{}.1.glb", flat_name(rel)));
        let twice = out.path().join(format!("{}.2.glb", flat_name(rel)));
        let opts = ["--samples", "32", "--threads", "2"];
        bake_ok(&dir.join(rel), &once, &opts);
        bake_ok(&once, &twice, &opts);
        let (a, b) = (check_coefficients(&once), check_coefficients(&twice));
        assert_eq!(
            attribute_names(&a),
            attribute_names(&b),
            "{rel}: attributes changed"
        );
        assert_eq!(a.baked_primitives(), b.baked_primitives(), "{rel}");
        assert_eq!(
            a.json["accessors"].as_array().map(Vec::len),
            b.json["accessors"].as_array().map(Vec::len),
            "{rel}: accessor count grew"
        );
        assert_eq!(
            b.json["extensions"][EXT]["environments"]
                .as_array()
                .map(Vec::len),
            Some(1),
            "{rel}: environments stacked"
        );
        for (m, p) in a.baked_primitives() {
            assert_eq!(
                a.coefficients(m, p),
                b.coefficients(m, p),
                "{rel}: mesh {m} prim {p}"
            );
        }
        validate_output(&once, &twice);
    }
}

// ---------------------------------------------------------------------------------------------
// 4. The spec's test vectors through the CLI

#[test]
fn spec_test_vectors_through_the_cli() {
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("spec/EXT_sh_radiance_transfer");
    let vectors: Value =
        serde_json::from_slice(&std::fs::read(spec.join("test-vectors.json")).unwrap()).unwrap();
    let input = spec.join(vectors["asset"].as_str().unwrap());
    let out = tempdir();
    let output = out.path().join("tetrahedron.glb");
    let bands = vectors["bands"].as_u64().unwrap() as usize;
    bake_ok(
        &input,
        &output,
        &["--transfer", "unshadowed", "--bands", &bands.to_string()],
    );
    let doc = read_doc(&output);
    let ext = &doc.prim(0, 0)["extensions"][EXT];
    assert_eq!(ext["transfer"], "unshadowed");
    let (got_bands, g) = doc.coefficients(0, 0);
    assert_eq!(got_bands, bands);
    let n2 = bands * bands;
    let pos_accessor = doc.prim(0, 0)["attributes"]["POSITION"].as_u64().unwrap() as usize;
    let (_, positions) = doc.floats(pos_accessor);
    let env: Vec<[f64; 3]> = vectors["environment"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| [0, 1, 2].map(|k| c[k].as_f64().unwrap()))
        .collect();
    let expected = vectors["vertices"].as_array().unwrap();
    assert_eq!(positions.len() / 3, expected.len());
    let mut worst = 0.0f64;
    for v in expected {
        let p: Vec<f64> = v["position"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let i = (0..positions.len() / 3)
            .find(|&i| (0..3).all(|k| (f64::from(positions[3 * i + k]) - p[k]).abs() < 1e-7))
            .unwrap_or_else(|| panic!("vertex at {p:?} not in the output"));
        let got = &g[i * n2..(i + 1) * n2];
        for (k, want) in v["transfer"].as_array().unwrap().iter().enumerate() {
            let d = (f64::from(got[k]) - want.as_f64().unwrap()).abs();
            worst = worst.max(d);
            assert!(d < 1e-6, "vertex {i} coefficient {k}: {} vs {want}", got[k]);
        }
        // Radiance = Σ L_i g_i (spec eq. 9, white base colour) with the vectors' environment.
        for c in 0..3 {
            let r: f64 = (0..n2).map(|k| f64::from(got[k]) * env[k][c]).sum();
            let want = v["radiance"][c].as_f64().unwrap();
            assert!(
                (r - want).abs() < 1e-6,
                "vertex {i} radiance {c}: {r} vs {want}"
            );
        }
    }
    eprintln!("test vectors: max transfer error {worst:.2e}");
}

// ---------------------------------------------------------------------------------------------
// 5. Closed forms through the whole pipeline

/// Real SH (Condon–Shortley) up to l = 2 in glTF coordinates, written out independently of the
/// crate: basis (x, y, z) = glTF (Z, X, Y) (spec/conventions.md).
fn sh9(n: [f64; 3]) -> [f64; 9] {
    let (x, y, z) = (n[2], n[0], n[1]);
    let c0 = 0.282_094_791_773_878_14;
    let c1 = 0.488_602_511_902_919_9;
    let c2 = 1.092_548_430_592_079_2;
    let c20 = 0.315_391_565_252_520_05;
    let c22 = 0.546_274_215_296_039_6;
    [
        c0,
        -c1 * y,
        c1 * z,
        -c1 * x,
        c2 * x * y,
        -c2 * y * z,
        c20 * (3.0 * z * z - 1.0),
        -c2 * x * z,
        c22 * (x * x - y * y),
    ]
}

/// Â_l/π for the clamped cosine (Ramamoorthi & Hanrahan 2001): 1, 2/3, 1/4.
const AHAT_OVER_PI: [f64; 3] = [1.0, 2.0 / 3.0, 0.25];

fn unshadowed_closed_form(n: [f64; 3]) -> [f64; 9] {
    let y = sh9(n);
    std::array::from_fn(|i| {
        let l = if i == 0 {
            0
        } else if i < 4 {
            1
        } else {
            2
        };
        AHAT_OVER_PI[l] * y[i]
    })
}

/// A UV sphere of radius 1 with exact normals.
fn uv_sphere(rings: u32, segments: u32) -> (Vec<[f32; 3]>, Vec<u32>) {
    let mut p = Vec::new();
    for r in 0..=rings {
        let theta = std::f64::consts::PI * f64::from(r) / f64::from(rings);
        for s in 0..=segments {
            let phi = 2.0 * std::f64::consts::PI * f64::from(s) / f64::from(segments);
            p.push([
                (theta.sin() * phi.cos()) as f32,
                theta.cos() as f32,
                (theta.sin() * phi.sin()) as f32,
            ]);
        }
    }
    let mut idx = Vec::new();
    let w = segments + 1;
    for r in 0..rings {
        for s in 0..segments {
            let (a, b, c, d) = (
                r * w + s,
                r * w + s + 1,
                (r + 1) * w + s,
                (r + 1) * w + s + 1,
            );
            idx.extend_from_slice(&[a, b, c, b, d, c]);
        }
    }
    (p, idx)
}

fn normalized(p: [f32; 3]) -> [f32; 3] {
    let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    [p[0] / l, p[1] / l, p[2] / l]
}

#[test]
fn unit_sphere_unshadowed_matches_the_closed_form() {
    let dir = tempdir();
    let (p, idx) = uv_sphere(12, 16);
    let n: Vec<[f32; 3]> = p.iter().map(|&q| normalized(q)).collect();
    let input = dir.path().join("sphere.gltf");
    common::write_mesh_gltf(&input, &p, Some(&n), &idx);
    let output = dir.path().join("sphere.baked.glb");
    bake_ok(&input, &output, &["--transfer", "unshadowed"]);
    let doc = read_doc(&output);
    let (bands, g) = doc.coefficients(0, 0);
    assert_eq!(bands, 3);
    let nacc = doc.prim(0, 0)["attributes"]["NORMAL"].as_u64().unwrap() as usize;
    let (_, normals) = doc.floats(nacc);
    assert_eq!(normals.len() / 3, p.len());
    let mut worst = 0.0f64;
    for v in 0..p.len() {
        let nv = [0, 1, 2].map(|k| f64::from(normals[3 * v + k]));
        let len = (nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2]).sqrt();
        let want = unshadowed_closed_form(nv.map(|c| c / len));
        for k in 0..9 {
            let d = (f64::from(g[9 * v + k]) - want[k]).abs();
            worst = worst.max(d);
            assert!(
                d < 1e-6,
                "vertex {v} coefficient {k}: {} vs {}",
                g[9 * v + k],
                want[k]
            );
        }
    }
    eprintln!("sphere: max |g - Â_l/π y_lm(n)| = {worst:.2e}");
    validate_output(&input, &output);
}

/// An n×n-quad grid on y = 0 over [-h, h]², normal +Y, counter-clockwise seen from above.
fn plane(h: f32, n: u32) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u32>) {
    let mut p = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let t = |k: u32| -h + 2.0 * h * k as f32 / n as f32;
            p.push([t(i), 0.0, t(j)]);
        }
    }
    let w = n + 1;
    let mut idx = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (
                j * w + i,
                j * w + i + 1,
                (j + 1) * w + i,
                (j + 1) * w + i + 1,
            );
            idx.extend_from_slice(&[a, c, b, b, c, d]);
        }
    }
    let normals = vec![[0.0, 1.0, 0.0]; p.len()];
    (p, normals, idx)
}

#[test]
fn open_plane_shadowed_equals_unshadowed_within_noise() {
    let dir = tempdir();
    let (p, n, idx) = plane(1.0, 4);
    let input = dir.path().join("plane.gltf");
    common::write_mesh_gltf(&input, &p, Some(&n), &idx);
    let un = dir.path().join("un.glb");
    let sh = dir.path().join("sh.glb");
    bake_ok(&input, &un, &["--transfer", "unshadowed"]);
    bake_ok(&input, &sh, &["--transfer", "shadowed", "--samples", "256"]);
    let (_, gu) = read_doc(&un).coefficients(0, 0);
    let (_, gs) = read_doc(&sh).coefficients(0, 0);
    let want = unshadowed_closed_form([0.0, 1.0, 0.0]);
    let mut worst = 0.0f64;
    let mut mean = [0.0f64; 9];
    for v in 0..p.len() {
        for k in 0..9 {
            assert!((f64::from(gu[9 * v + k]) - want[k]).abs() < 1e-6);
            let d = f64::from(gs[9 * v + k] - gu[9 * v + k]);
            worst = worst.max(d.abs());
            mean[k] += d / p.len() as f64;
        }
        // Nothing occludes a plane: band 0 is exact (V = 1, y_00 constant), the rest is noise.
        assert!(
            (f64::from(gs[9 * v]) - Y00).abs() < 1e-6,
            "vertex {v}: {}",
            gs[9 * v]
        );
    }
    // Measured at 256 stratified cosine-weighted rays: per-coefficient standard deviation over
    // vertices ≤ 0.0031 (bands 1-2), so 0.015 is ~5σ per value; the mean over the 25 independent
    // vertex streams must be unbiased (5σ/√25 = 0.003).
    assert!(
        worst < 0.015,
        "shadowed vs unshadowed on an open plane: {worst}"
    );
    for (k, m) in mean.iter().enumerate() {
        assert!(
            m.abs() < 0.003,
            "coefficient {k}: mean shadowed - unshadowed = {m}"
        );
    }
    eprintln!("plane: max |shadowed - unshadowed| = {worst:.2e} at 256 rays");
}

type V3 = [f32; 3];

/// A closed box [-1,1]×[0,2]×[-1,1] seen from inside: six faces, each a 2×2-quad grid, normals
/// pointing inwards. Returns (positions, normals, indices, index of the floor's centre vertex).
fn closed_box_inside() -> (Vec<V3>, Vec<V3>, Vec<u32>, usize) {
    let mut p = Vec::new();
    let mut nrm = Vec::new();
    let mut idx = Vec::new();
    let mut centre = 0;
    // (origin, u, v, inward normal), each face spans origin + s·u + t·v, s, t ∈ [0, 1].
    let faces: [(V3, V3, V3, V3); 6] = [
        (
            [-1.0, 0.0, -1.0],
            [2.0, 0.0, 0.0],
            [0.0, 0.0, 2.0],
            [0.0, 1.0, 0.0],
        ), // floor
        (
            [-1.0, 2.0, -1.0],
            [2.0, 0.0, 0.0],
            [0.0, 0.0, 2.0],
            [0.0, -1.0, 0.0],
        ), // ceiling
        (
            [-1.0, 0.0, -1.0],
            [0.0, 2.0, 0.0],
            [0.0, 0.0, 2.0],
            [1.0, 0.0, 0.0],
        ), // x = -1
        (
            [1.0, 0.0, -1.0],
            [0.0, 2.0, 0.0],
            [0.0, 0.0, 2.0],
            [-1.0, 0.0, 0.0],
        ), // x = +1
        (
            [-1.0, 0.0, -1.0],
            [2.0, 0.0, 0.0],
            [0.0, 2.0, 0.0],
            [0.0, 0.0, 1.0],
        ), // z = -1
        (
            [-1.0, 0.0, 1.0],
            [2.0, 0.0, 0.0],
            [0.0, 2.0, 0.0],
            [0.0, 0.0, -1.0],
        ), // z = +1
    ];
    for (f, (o, u, v, n)) in faces.iter().enumerate() {
        let base = p.len() as u32;
        for j in 0..3 {
            for i in 0..3 {
                let (s, t) = (i as f32 * 0.5, j as f32 * 0.5);
                p.push([0, 1, 2].map(|k| o[k] + s * u[k] + t * v[k]));
                nrm.push(*n);
                if f == 0 && i == 1 && j == 1 {
                    centre = p.len() - 1;
                }
            }
        }
        for j in 0..2 {
            for i in 0..2 {
                let a = base + j * 3 + i;
                idx.extend_from_slice(&[a, a + 3, a + 1, a + 1, a + 3, a + 4]);
            }
        }
    }
    (p, nrm, idx, centre)
}

#[test]
fn closed_box_interior_gets_zero_shadowed_transfer_even_at_edges() {
    let dir = tempdir();
    let (p, n, idx, centre) = closed_box_inside();
    assert_eq!(p[centre], [0.0, 0.0, 0.0]);
    let input = dir.path().join("box.gltf");
    common::write_mesh_gltf(&input, &p, Some(&n), &idx);
    let sh = dir.path().join("sh.glb");
    let un = dir.path().join("un.glb");
    bake_ok(&input, &sh, &["--samples", "256"]);
    bake_ok(&input, &un, &["--transfer", "unshadowed"]);
    let (_, gs) = read_doc(&sh).coefficients(0, 0);
    let (_, gu) = read_doc(&un).coefficients(0, 0);
    let c = &gs[9 * centre..9 * centre + 9];
    assert!(
        c.iter().all(|&x| x == 0.0),
        "floor centre shadowed transfer {c:?}"
    );
    // The same vertex is lit without visibility, so the zero above is the occlusion's doing.
    assert!((f64::from(gu[9 * centre]) - Y00).abs() < 1e-6);
    // Every vertex of every face sees only the box — including those ON an edge or corner,
    // which lie in the adjacent face's plane (regression: their rays used to escape there).
    for (v, c) in gs.chunks(9).enumerate() {
        assert!(c.iter().all(|&x| x == 0.0), "vertex {v}: {c:?}");
    }
}

/// White furnace on a real asset: albedo 1 and double-sided everywhere (Suzanne is an open mesh
/// whose back faces would otherwise absorb) under a constant unit environment, where the exact
/// exit radiance is 1. Each bounce adds what the previous ones failed to deliver: the mean
/// residual 1 − radiance must fall monotonically and geometrically to 0 (measured: 0.187 after the
/// direct term, ratio per bounce rising to ≈ 0.53, 1e-5 after 12 bounces).
#[test]
fn white_furnace_on_a_corpus_asset() {
    use shbake::transfer::{bake_interreflected, Surfaces, TransferKind, TransferOptions};
    let Some(corpus) = corpus() else { return };
    let path = corpus.join("models/Suzanne/glTF/Suzanne.gltf");
    let asset = shbake::scene::asset::read(&path).expect("read");
    let scene = shbake::scene::import::import(&asset, None).expect("import");
    let albedo: Vec<Vec<[f32; 3]>> = scene
        .placements
        .iter()
        .map(|p| vec![[1.0; 3]; p.positions.len()])
        .collect();
    let double_sided = vec![true; scene.placements.len()];
    let surfaces = Surfaces {
        albedo: &albedo,
        double_sided: &double_sided,
    };
    let opts = TransferOptions {
        kind: TransferKind::Interreflected,
        bands: 1,
        samples: 64,
        seed: 3,
        bounces: 12,
        tolerance: 0.0,
        ..TransferOptions::default()
    };
    let t = bake_interreflected(&scene, Some(surfaces), &opts, &|_| {});
    let ir = t.interreflection.as_ref().expect("stats");
    let mut residual = 1.0;
    let mut residuals = Vec::new();
    for b in &ir.bounces {
        residual -= b.mean_added;
        residuals.push(residual);
    }
    let ratios: Vec<f64> = residuals.windows(2).map(|w| w[1] / w[0]).collect();
    eprintln!("Suzanne furnace: mean residual per bounce {residuals:.5?}, ratios {ratios:.3?}");
    for w in residuals.windows(2) {
        assert!(w[1] < w[0], "residual did not fall: {residuals:?}");
    }
    assert!(
        residuals.iter().all(|&r| r >= -1e-6),
        "overshoot: {residuals:?}"
    );
    assert!(ratios.iter().all(|&q| q < 0.7), "{ratios:?}");
    let late = &ratios[ratios.len() - 4..];
    let spread =
        late.iter().copied().fold(0.0, f64::max) - late.iter().copied().fold(1.0, f64::min);
    assert!(
        spread < 0.05,
        "late ratios not constant (geometric): {ratios:?}"
    );
    let last = residuals[residuals.len() - 1];
    assert!(
        last < 1e-4,
        "furnace residual after 12 bounces {last}: {residuals:?}"
    );
}
