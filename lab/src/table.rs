//! The main table: BVH build, ray throughput of every traversal, the whole bake and the whole
//! command, per mesh, at 1 and at T threads, beside Embree in the same run.

use crate::embree::{embree, peak_ratio, round_ratios, EmbreeRates, Rate};
use crate::mesh::{load, trace};
use crate::mesh::{torus_knot, write_glb, BenchMesh, RayBatch, Traversal, BATCH_RAYS};
use shbake::accel::Accel;
use shbake::error::{Error, Result};
use shbake::scene::{asset, import};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
/// One row of the table.
#[derive(Debug, Clone, Default)]
pub struct Row {
    pub mesh: String,
    /// The glTF/GLB file both shbake and Embree traced.
    pub file: PathBuf,
    pub triangles: usize,
    pub verts: usize,
    pub rays: u64,
    pub build_ms: f64,
    /// [`Traversal::Reference`] at 1 thread.
    pub reference_1: Rate,
    /// [`Traversal::Fast`] (ray by ray) at 1 thread.
    pub fast_1: Rate,
    /// [`Traversal::Bundle`] (the bake's path) at 1 and at T threads.
    pub bundle: [Rate; 2],
    pub occluded_fraction: f64,
    /// Whole shadowed bake (`transfer::bake`, bands 3, K samples: BVH build, ray starts,
    /// tracing, SH accumulation) in million vertex·samples per second, at 1 and at T threads.
    pub bake: [Rate; 2],
    /// The whole `shbake bake` command ([`time_cli`]) in million vertex·samples per second, at
    /// 1 and at T threads (0 when not measured); one run per round, beside the bundles.
    pub cli: [Rate; 2],
    /// Medians over the rounds of the CLI's rate over the round's Embree best-mode tracing rate
    /// ([`round_ratios`]), at 1 and at T threads (NaN when not measured).
    pub ratio_cli: [f64; 2],
    /// Per-mode medians of the Embree runs, one run per round (see the module comment), with
    /// the build time of the first run (the only one that times builds).
    pub embree: Option<EmbreeRates>,
    /// Medians over the rounds of the bundle rate (the mean of the two runs around the round's
    /// Embree run, [`round_ratios`]) divided by that run's `single` rate, at 1 and at T threads
    /// (NaN without Embree).
    pub ratio_single: [f64; 2],
    /// The same against the same round's rate of Embree's best mode (by median).
    pub ratio_best: [f64; 2],
    /// Each round's ratio to Embree's best mode at 1 and at T threads.
    pub ratio_rounds: Vec<[f64; 2]>,
    /// shbake's fastest bundle run over Embree's fastest run of its best mode, at 1 and at T
    /// threads ([`peak_ratio`]).
    pub ratio_peak: [f64; 2],
}

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// glTF/GLB files.
    pub files: Vec<PathBuf>,
    /// Generated torus knots of about these many triangles.
    pub generated: Vec<usize>,
    /// Rays per vertex.
    pub k: usize,
    /// The all-thread count (the other column is 1 thread).
    pub threads: usize,
    /// Repetitions of each configuration (median and best are reported).
    pub reps: usize,
    pub seed: u64,
    /// Also time the stock obvhs traversal at 1 thread.
    pub reference: bool,
    /// `embree_rays/run.sh`, to run Embree on the same meshes in the same run.
    pub embree: Option<PathBuf>,
    /// Where generated meshes are written as GLB (for Embree).
    pub work_dir: PathBuf,
    /// Also time the whole shadowed bake of each mesh.
    pub bake: bool,
    /// Extra options of the Embree harness (e.g. `--device-config isa=avx2`, so that Embree
    /// runs the instruction set of the path measured).
    pub embree_args: Vec<String>,
    /// The `shbake` binary: with `bake`, also time its whole `shbake bake` run of each file.
    pub cli: Option<PathBuf>,
}

/// Wall time (s) of one `shbake bake FILE --transfer shadowed --bands 3 --samples k --threads
/// T` (the whole command: import, BVH, transfer, export), written to a temporary file.
pub fn time_cli(exe: &Path, file: &Path, k: usize, threads: usize) -> Result<f64> {
    let out = std::env::temp_dir().join(format!("shbake-bench-{}.glb", std::process::id()));
    let t0 = Instant::now();
    let run = std::process::Command::new(exe)
        .arg("bake")
        .arg(file)
        .arg("-o")
        .arg(&out)
        .args(["--transfer", "shadowed", "--bands", "3", "--samples"])
        .arg(k.to_string())
        .arg("--threads")
        .arg(threads.to_string())
        .output()
        .map_err(|e| Error::io(exe, e))?;
    let secs = t0.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&out);
    if !run.status.success() {
        return Err(Error::invalid(
            file,
            format!(
                "shbake bake failed: {}",
                String::from_utf8_lossy(&run.stderr)
            ),
        ));
    }
    Ok(secs)
}

/// Times `traversal` over all rays of `mesh` on a pool of each of `threads` threads, `reps`
/// times each (every batch is generated once and traced by every pool); returns the rates
/// (Mrays/s) per thread count and (rays, occluded of the first pool's first pass).
fn time_trace(
    accel: &Accel,
    mesh: &BenchMesh,
    opts: &BenchOptions,
    threads: &[usize],
    traversal: Traversal,
    reps: usize,
) -> Result<(Vec<Rate>, u64, u64)> {
    let pools = threads
        .iter()
        .map(|&t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t.max(1))
                .build()
                .map_err(|e| Error::invalid(&mesh.name, format!("thread pool: {e}")))
        })
        .collect::<Result<Vec<_>>>()?;
    let nverts = mesh.positions.len();
    let per_batch = (BATCH_RAYS / opts.k.max(1)).max(1);
    let mut secs = vec![vec![0.0_f64; reps.max(1)]; pools.len()];
    let (mut rays, mut occluded) = (0_u64, 0_u64);
    let mut start = 0;
    while start < nverts {
        let end = (start + per_batch).min(nverts);
        let batch = RayBatch::generate(accel, mesh, start..end, opts.k, opts.seed);
        rays += batch.dirs.len() as u64;
        for (p, (pool, secs)) in pools.iter().zip(&mut secs).enumerate() {
            for (rep, s) in secs.iter_mut().enumerate() {
                let t0 = Instant::now();
                let occ = pool.install(|| trace(accel, &batch, traversal));
                *s += t0.elapsed().as_secs_f64();
                if p == 0 && rep == 0 {
                    occluded += occ;
                }
            }
        }
        start = end;
    }
    let rates = secs
        .iter()
        .map(|secs| {
            Rate::of(
                secs.iter()
                    .map(|s| rays as f64 / s.max(1e-12) / 1e6)
                    .collect(),
            )
        })
        .collect();
    Ok((rates, rays, occluded))
}

/// Measures one mesh (its GLB at `file` is what Embree traces).
pub fn bench_mesh(mesh: &BenchMesh, file: &Path, opts: &BenchOptions) -> Result<Row> {
    let mut builds = Vec::new();
    let mut accel = None;
    for _ in 0..opts.reps.max(1) {
        drop(accel.take());
        let t0 = Instant::now();
        accel = Some(Accel::build(&mesh.positions, &mesh.triangles));
        builds.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let accel = accel.ok_or_else(|| Error::invalid(file, "no build"))?;
    let mut row = Row {
        mesh: mesh.name.clone(),
        file: file.to_path_buf(),
        triangles: mesh.triangles.len(),
        verts: mesh.positions.len(),
        build_ms: Rate::of(builds).median,
        ..Row::default()
    };
    let reps = opts.reps.max(1);
    if opts.reference {
        row.reference_1 = time_trace(&accel, mesh, opts, &[1], Traversal::Reference, reps)?.0[0];
    }
    let (r1, rays, occ) = time_trace(&accel, mesh, opts, &[1], Traversal::Fast, reps)?;
    row.fast_1 = r1[0];
    row.rays = rays;
    row.occluded_fraction = occ as f64 / rays.max(1) as f64;
    // Embree's first run (every mode, build times) picks its best mode at 1 and at T threads.
    // Then shbake's bundle traversal (1 and T threads) and Embree (`single` and those modes)
    // take turns, shbake first and last: reps + 1 shbake runs bracket reps Embree runs.
    let full = match &opts.embree {
        Some(script) => Some(embree(
            script,
            file,
            opts.k,
            opts.threads,
            1,
            &[],
            &opts.embree_args,
        )?),
        None => None,
    };
    let mut modes = vec!["single".to_string()];
    for best in full.iter().flat_map(|f| [f.best(0).0, f.best(1).0]) {
        if !best.is_empty() && !modes.contains(&best) {
            modes.push(best);
        }
    }
    let (mut bundle, mut cli, mut runs) = ([vec![], vec![]], [vec![], vec![]], vec![]);
    let vs = row.verts as f64 * opts.k as f64 / 1e6;
    for round in 0..=reps {
        if let Some(script) = opts.embree.as_ref().filter(|_| round > 0) {
            runs.push(embree(
                script,
                file,
                opts.k,
                opts.threads,
                1,
                &modes,
                &opts.embree_args,
            )?);
        }
        let threads = [1, opts.threads];
        let (b, _, bocc) = time_trace(&accel, mesh, opts, &threads, Traversal::Bundle, 1)?;
        if bocc != occ {
            return Err(Error::invalid(
                file,
                format!("bundle traversal occluded {bocc} rays, single rays {occ}"),
            ));
        }
        for slot in 0..2 {
            bundle[slot].push(b[slot].median);
        }
        // The whole command, in the same rounds, so that its ratio is bracketed too.
        if let (true, Some(exe)) = (opts.bake, &opts.cli) {
            for (slot, t) in threads.into_iter().enumerate() {
                let secs = time_cli(exe, file, opts.k, t)?;
                cli[slot].push(vs / secs.max(1e-12));
            }
        }
    }
    row.embree = EmbreeRates::median(&runs).map(|mut e| {
        e.build_ms = full.as_ref().map_or(0.0, |f| f.build_ms);
        e
    });
    if let Some(e) = &row.embree {
        for slot in 0..2 {
            row.ratio_single[slot] =
                Rate::of(round_ratios(&bundle[slot], &runs, "single", slot)).median;
            let best = e.best(slot).0;
            let rounds = round_ratios(&bundle[slot], &runs, &best, slot);
            row.ratio_rounds.resize(rounds.len(), [0.0; 2]);
            for (round, x) in row.ratio_rounds.iter_mut().zip(&rounds) {
                round[slot] = *x;
            }
            row.ratio_best[slot] = Rate::of(rounds).median;
            row.ratio_peak[slot] = peak_ratio(&bundle[slot], &runs, &best, slot);
            row.ratio_cli[slot] = if cli[slot].is_empty() {
                f64::NAN
            } else {
                Rate::of(round_ratios(&cli[slot], &runs, &best, slot)).median
            };
        }
    } else {
        row.ratio_single = [f64::NAN; 2];
        row.ratio_best = [f64::NAN; 2];
        row.ratio_peak = [f64::NAN; 2];
        row.ratio_cli = [f64::NAN; 2];
    }
    row.bundle = bundle.map(Rate::of);
    if !cli[0].is_empty() {
        row.cli = cli.map(Rate::of);
    }
    if opts.bake {
        let scene = import::import(&asset::read(file)?, None)?;
        for (slot, threads) in [1, opts.threads].into_iter().enumerate() {
            let secs = time_bake(&scene, opts.k, threads, opts.reps, opts.seed)?;
            row.bake[slot] = Rate::of(secs.iter().map(|s| vs / s.max(1e-12)).collect());
        }
    }
    Ok(row)
}

/// Wall times (s) of `reps` whole shadowed bakes (`transfer::bake`, bands 3, `k` samples) of
/// `scene` on a pool of `threads` threads.
pub fn time_bake(
    scene: &shbake::scene::Scene,
    k: usize,
    threads: usize,
    reps: usize,
    seed: u64,
) -> Result<Vec<f64>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| Error::invalid("bench", format!("thread pool: {e}")))?;
    let topts = shbake::transfer::TransferOptions {
        samples: k,
        seed,
        ..shbake::transfer::TransferOptions::default()
    };
    Ok((0..reps.max(1))
        .map(|_| {
            let t0 = Instant::now();
            let t = pool.install(|| shbake::transfer::bake(scene, &topts, &|_| {}));
            std::hint::black_box(&t);
            t0.elapsed().as_secs_f64()
        })
        .collect())
}

/// Runs every mesh of `opts`, printing each row to `log` as it finishes.
pub fn run(opts: &BenchOptions, log: &mut dyn std::io::Write) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    for f in &opts.files {
        let mesh = load(f)?;
        let row = bench_mesh(&mesh, f, opts)?;
        let _ = writeln!(log, "{}", row_line(&row, opts.threads));
        rows.push(row);
    }
    for &n in &opts.generated {
        let mesh = torus_knot(n);
        std::fs::create_dir_all(&opts.work_dir).map_err(|e| Error::io(&opts.work_dir, e))?;
        let file = opts.work_dir.join(format!("{}.glb", mesh.name));
        write_glb(&mesh, &file)?;
        let row = bench_mesh(&mesh, &file, opts)?;
        let _ = writeln!(log, "{}", row_line(&row, opts.threads));
        rows.push(row);
    }
    Ok(rows)
}

fn row_line(r: &Row, threads: usize) -> String {
    let rounds: Vec<String> = r
        .ratio_rounds
        .iter()
        .map(|x| format!("{:.2}/{:.2}", x[0], x[1]))
        .collect();
    let rounds = if rounds.is_empty() {
        String::new()
    } else {
        format!(
            ", × Embree best per round (1T/{threads}T) {}, peaks {:.2}/{:.2}",
            rounds.join(" "),
            r.ratio_peak[0],
            r.ratio_peak[1]
        )
    };
    format!(
        "{}: {} tris, {} verts, {} rays, build {:.0} ms, single {:.2} Mrays/s (1T), bundle {:.2} (1T) {:.2} ({threads}T), reference {:.2} (1T), occluded {:.4}, bake {:.2} / {:.2} Mvs/s",
        r.mesh, r.triangles, r.verts, r.rays, r.build_ms, r.fast_1.median, r.bundle[0].median,
        r.bundle[1].median, r.reference_1.median, r.occluded_fraction, r.bake[0].median,
        r.bake[1].median
    ) + &rounds
}

/// The first two lines of a Markdown table: `header` ("| a | b |") and its separator, with as
/// many columns as the header has.
pub(crate) fn markdown_head(header: &str) -> String {
    let columns = header.trim().trim_matches('|').split('|').count();
    format!("{}\n|{}\n", header.trim(), "---|".repeat(columns))
}

/// A Markdown table of `rows` (rates are medians; the ×single and ×best columns are medians of
/// per-round ratios, ×peak the ratio of the fastest runs; T = `threads`).
#[must_use]
pub fn table(rows: &[Row], threads: usize) -> String {
    let mut s = String::new();
    let t = threads;
    s.push_str(&markdown_head(&format!(
        "| mesh | tris | verts | build ms | obvhs 1T | shbake single 1T | shbake 1T | shbake {t}T | occl. | Embree single 1T / {t}T | Embree stream 1T / {t}T | Embree best 1T / {t}T | Embree occl. | ×single 1T | ×single {t}T | ×best 1T | ×best {t}T | ×peak 1T / {t}T | bake Mvs/s 1T / {t}T | CLI Mvs/s 1T / {t}T | CLI ×best 1T / {t}T |"
    )));
    for r in rows {
        let _ = write!(
            s,
            "| {} | {} | {} | {:.0} | {} | {:.2} | {:.2} | {:.2} | {:.4} ",
            r.mesh,
            r.triangles,
            r.verts,
            r.build_ms,
            if r.reference_1.median > 0.0 {
                format!("{:.2}", r.reference_1.median)
            } else {
                "–".into()
            },
            r.fast_1.median,
            r.bundle[0].median,
            r.bundle[1].median,
            r.occluded_fraction
        );
        match &r.embree {
            Some(e) => {
                let _ = write!(
                    s,
                    "| {:.2} / {:.2} | {:.2} / {:.2} | {:.2} ({}) / {:.2} ({}) | {:.4} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} / {:.2} ",
                    e.mode("single", 0),
                    e.mode("single", 1),
                    e.mode("stream", 0),
                    e.mode("stream", 1),
                    e.best(0).1,
                    e.best(0).0,
                    e.best(1).1,
                    e.best(1).0,
                    e.occluded_fraction,
                    r.ratio_single[0],
                    r.ratio_single[1],
                    r.ratio_best[0],
                    r.ratio_best[1],
                    r.ratio_peak[0],
                    r.ratio_peak[1],
                );
            }
            None => {
                let _ = write!(s, "| – | – | – | – | – | – | – | – | – ");
            }
        }
        // "–" where not measured (SHBAKE_BENCH_BAKE=0, no binary, no Embree).
        let pair = |x: [f64; 2]| {
            if x[0] > 0.0 && x[0].is_finite() {
                format!("{:.2} / {:.2}", x[0], x[1])
            } else {
                "–".into()
            }
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} |",
            pair([r.bake[0].median, r.bake[1].median]),
            pair([r.cli[0].median, r.cli[1].median]),
            pair(r.ratio_cli)
        );
    }
    s
}
