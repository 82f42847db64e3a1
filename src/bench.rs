//! Library side of `shbake bench`: BVH build time and occlusion-ray throughput of [`Accel`] for
//! the rays a shadowed bake really traces (per vertex: origin [`Accel::offset_origin`], `k`
//! cosine-weighted directions from the stratified point set of [`Rng::for_element`]`(seed,
//! vertex)`, exactly as `transfer::bake`), on glTF files and on generated torus knots, optionally
//! next to Intel Embree 3 traced by `shared/tools/embree_rays/run.sh` in the same run.
//!
//! Timed region: only the visibility loop (rays are generated beforehand, in batches of at most
//! [`BATCH_RAYS`]), like the Embree harness; build time is reported separately. Every
//! configuration runs `reps` times and the median and best are reported. The bundle traversal
//! and Embree take turns: a first Embree run of every mode picks its best mode at 1 and at T
//! threads (and times its builds); then shbake at 1 and T threads and the Embree harness with
//! only `single` and those modes alternate, shbake first and last, so that each of the `reps`
//! Embree runs sits between two shbake runs. A round's ratio is the mean of those two over the
//! Embree run ([`round_ratios`]), and the table's ratios are medians of the rounds, so a slow
//! minute of a shared machine weighs on both sides of a ratio instead of on one. The table also
//! gives the ratio of the two sides' fastest runs ([`peak_ratio`]): interference only slows a
//! run down, so the fastest run of each side is its least disturbed.

use crate::accel::Accel;
use crate::error::{Error, Result};
use crate::math::sampling::frame;
use crate::math::sequence::Rng;
use crate::scene::{asset, import};
use crate::transfer::{VertexRays, DEFAULT_IMPORTANCE, DEFAULT_SAMPLER};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Rays generated and traced per batch (≈ 50 MB of directions).
pub const BATCH_RAYS: usize = 1 << 22;

/// A triangle soup plus the bake vertices (position, normal) of a scene.
#[derive(Debug, Clone)]
pub struct BenchMesh {
    pub name: String,
    pub positions: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub normals: Vec<Vec3>,
}

/// Loads every placement of the default scene of a glTF/GLB file, flattened the way
/// `transfer::bake` flattens it (one bake vertex per placement vertex).
pub fn load(path: &Path) -> Result<BenchMesh> {
    let scene = import::import(&asset::read(path)?, None)?;
    let mut m = BenchMesh {
        name: path
            .file_stem()
            .map_or_else(|| "mesh".into(), |s| s.to_string_lossy().into_owned()),
        positions: Vec::new(),
        triangles: Vec::new(),
        normals: Vec::new(),
    };
    for pl in &scene.placements {
        let base = m.positions.len() as u32;
        let n = pl.positions.len();
        m.positions.extend_from_slice(&pl.positions);
        m.normals
            .extend((0..n).map(|v| pl.normals.get(v).copied().unwrap_or(Vec3::ZERO)));
        m.triangles.extend(
            pl.triangles
                .iter()
                .map(|t| t.map(|i| if (i as usize) < n { base + i } else { u32::MAX })),
        );
    }
    Ok(m)
}

/// A (2,3) torus knot tube with about `triangles` triangles (a self-shadowing closed surface;
/// Mrays/s of a convex mesh would only measure misses). Vertices are welded along the tube
/// grid; normals are the analytic tube normals.
#[must_use]
pub fn torus_knot(triangles: usize) -> BenchMesh {
    let nv = ((triangles as f64 / 16.0).sqrt().round() as usize).max(3);
    let nu = (triangles / (2 * nv)).max(3);
    let curve = |t: f64| {
        let (p, q) = (2.0, 3.0);
        let r = 2.0 + (q * t).cos();
        DVec3::new(r * (p * t).cos(), (q * t).sin(), r * (p * t).sin())
    };
    let radius = 0.45;
    let mut positions = Vec::with_capacity(nu * nv);
    let mut normals = Vec::with_capacity(nu * nv);
    let h = 1e-4;
    for i in 0..nu {
        let t = std::f64::consts::TAU * i as f64 / nu as f64;
        let c = curve(t);
        let tan = curve(t + h) - curve(t - h);
        let acc = curve(t + h) + curve(t - h) - 2.0 * c;
        let b = tan.cross(acc).normalize();
        let n = b.cross(tan).normalize();
        for j in 0..nv {
            let a = std::f64::consts::TAU * j as f64 / nv as f64;
            let dir = n * a.cos() + b * a.sin();
            positions.push((c + dir * radius).as_vec3());
            normals.push(dir.as_vec3());
        }
    }
    let idx = |i: usize, j: usize| ((i % nu) * nv + (j % nv)) as u32;
    let mut tris = Vec::with_capacity(2 * nu * nv);
    for i in 0..nu {
        for j in 0..nv {
            tris.push([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)]);
            tris.push([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]);
        }
    }
    // Make the winding counter-clockwise seen from outside (the normals' side).
    let [a, b, c] = tris[0].map(|k| positions[k as usize]);
    if (b - a).cross(c - a).dot(normals[tris[0][0] as usize]) < 0.0 {
        for t in &mut tris {
            t.swap(1, 2);
        }
    }
    BenchMesh {
        name: format!("torusknot-{}", human(tris.len())),
        positions,
        triangles: tris,
        normals,
    }
}

/// 10k, 100k, 1M style counts.
fn human(n: usize) -> String {
    if n >= 1_000_000 && n % 1000 == 0 {
        format!("{:.0}M", n as f64 / 1e6)
    } else if n >= 1000 {
        format!("{:.0}k", n as f64 / 1e3)
    } else {
        n.to_string()
    }
}

/// Writes `mesh` as a minimal GLB (one node, one primitive with POSITION, NORMAL and u32
/// indices) so other tools (the Embree harness) trace the same geometry.
pub fn write_glb(mesh: &BenchMesh, path: &Path) -> Result<()> {
    let data = crate::samples::MeshData {
        positions: mesh.positions.clone(),
        normals: mesh.normals.clone(),
        indices: mesh.triangles.iter().flatten().copied().collect(),
    };
    crate::samples::write_glb(path, &[(&mesh.name, data, [1.0; 4])])
}

/// The rays of bake vertices `range`: per vertex an origin and `k` directions (vertices that a
/// bake skips — zero or non-finite normal or position — get an empty direction list).
pub struct RayBatch {
    pub origins: Vec<Vec3>,
    /// `starts[v]..starts[v + 1]` indexes `dirs` for vertex v of the batch.
    pub starts: Vec<usize>,
    pub dirs: Vec<Vec3>,
}

impl RayBatch {
    /// Generates the rays of `transfer::bake` (default sampler, cosine-weighted) for vertices
    /// `range` (global indices).
    #[must_use]
    pub fn generate(
        accel: &Accel,
        mesh: &BenchMesh,
        range: std::ops::Range<usize>,
        k: usize,
        seed: u64,
    ) -> Self {
        let mut b = RayBatch {
            origins: Vec::with_capacity(range.len()),
            starts: Vec::with_capacity(range.len() + 1),
            dirs: Vec::with_capacity(range.len() * k),
        };
        let mut rays = VertexRays::new();
        let mut weights = Vec::with_capacity(k);
        b.starts.push(0);
        for v in range {
            let p = mesh.positions[v];
            let n = mesh.normals[v].as_dvec3();
            let len2 = n.length_squared();
            if len2.is_finite() && len2 > 1e-24 && p.is_finite() {
                let (t, bt, n) = frame(n / len2.sqrt());
                b.origins.push(accel.offset_origin(p, n.as_vec3()));
                let mut rng = Rng::for_element(seed, v as u64);
                weights.clear();
                rays.generate(
                    DEFAULT_SAMPLER,
                    DEFAULT_IMPORTANCE,
                    k,
                    &mut rng,
                    (t, bt, n),
                    &mut b.dirs,
                    &mut weights,
                );
            } else {
                b.origins.push(Vec3::ZERO);
            }
            b.starts.push(b.dirs.len());
        }
        b
    }

    /// Number of vertices.
    #[must_use]
    pub fn len(&self) -> usize {
        self.origins.len()
    }

    /// True when there are no vertices.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.origins.is_empty()
    }
}

/// Which traversal to time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Traversal {
    /// [`Accel::occluded`] ray by ray.
    Fast,
    /// [`Accel::occluded_bundle`] of each vertex's rays (the bake's path).
    Bundle,
    /// [`Accel::occluded_reference`] (stock obvhs BVH2 traversal).
    Reference,
}

/// Traces every ray of `batch` (vertices in parallel chunks of 64 on the current rayon pool) and
/// returns the number occluded.
#[must_use]
pub fn trace(accel: &Accel, batch: &RayBatch, traversal: Traversal) -> u64 {
    (0..batch.len())
        .into_par_iter()
        .with_min_len(64)
        .map_init(Vec::new, |out: &mut Vec<bool>, v| {
            let o = batch.origins[v];
            let dirs = &batch.dirs[batch.starts[v]..batch.starts[v + 1]];
            let occ = |d: &&Vec3| match traversal {
                Traversal::Fast | Traversal::Bundle => accel.occluded(o, **d, f32::INFINITY),
                Traversal::Reference => accel.occluded_reference(o, **d, f32::INFINITY),
            };
            if traversal == Traversal::Bundle {
                out.resize(dirs.len(), false);
                accel.occluded_bundle(o, dirs, f32::INFINITY, out);
                return out.iter().filter(|&&b| b).count() as u64;
            }
            dirs.iter().filter(occ).count() as u64
        })
        .sum()
}

/// Median and best of a list of rates.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Rate {
    pub median: f64,
    pub best: f64,
}

impl Rate {
    fn of(mut xs: Vec<f64>) -> Self {
        xs.sort_by(f64::total_cmp);
        let median = xs.get(xs.len() / 2).copied().unwrap_or(0.0);
        Rate {
            median,
            best: xs.last().copied().unwrap_or(0.0),
        }
    }
}

/// Embree 3 figures of the same mesh and K from the harness (Mrays/s, median over its reps).
/// Modes include `single` (`rtcOccluded1`) and `stream` (`rtcOccluded1M`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EmbreeRates {
    /// Occluded fraction of the `single` 1-thread run.
    pub occluded_fraction: f64,
    pub verts: u64,
    pub build_ms: f64,
    /// Every mode the harness ran (name, Mrays/s at 1 and at T threads), in its order.
    pub modes: Vec<(String, [f64; 2])>,
}

impl EmbreeRates {
    /// The fastest mode at thread slot `slot` (name, Mrays/s; the first of equals; empty and 0
    /// without modes).
    #[must_use]
    pub fn best(&self, slot: usize) -> (String, f64) {
        let mut best = (String::new(), 0.0);
        for (name, rates) in &self.modes {
            if rates[slot] > best.1 {
                best = (name.clone(), rates[slot]);
            }
        }
        best
    }

    /// Mrays/s of `mode` at thread slot `slot` (0 when it did not run).
    #[must_use]
    pub fn mode(&self, mode: &str, slot: usize) -> f64 {
        self.modes
            .iter()
            .find(|(m, _)| m == mode)
            .map_or(0.0, |(_, r)| r[slot])
    }

    /// The per-mode medians of several runs of the harness (so [`EmbreeRates::best`] is the mode
    /// with the highest median); `None` when `runs` is empty.
    #[must_use]
    pub fn median(runs: &[EmbreeRates]) -> Option<EmbreeRates> {
        let first = runs.first()?;
        let med = |f: &dyn Fn(&EmbreeRates) -> f64| Rate::of(runs.iter().map(f).collect()).median;
        let mut r = EmbreeRates {
            occluded_fraction: first.occluded_fraction,
            verts: first.verts,
            build_ms: med(&|e| e.build_ms),
            ..EmbreeRates::default()
        };
        for (name, _) in &first.modes {
            let rates = [0, 1].map(|slot| med(&|e| e.mode(name, slot)));
            r.modes.push((name.clone(), rates));
        }
        Some(r)
    }
}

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

/// The Embree harness options that make Embree use the instruction set of shbake's `path`:
/// `isa=avx2` for the AVX2 path on a CPU that also has AVX-512 (Embree would pick AVX-512),
/// none otherwise (Embree's best on this CPU).
#[must_use]
pub fn embree_isa_args(path: crate::accel::Simd) -> Vec<String> {
    use crate::accel::Simd;
    if path == Simd::Avx2 && Simd::Avx512.is_available() {
        vec!["--device-config".into(), "isa=avx2".into()]
    } else {
        Vec::new()
    }
}

/// The CPU's model name as Linux reports it (`/proc/cpuinfo`), or the architecture elsewhere;
/// printed with every table.
#[must_use]
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name") || l.starts_with("Model"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// The CPU's x86 vector features that matter to the paths (`avx512f avx2 fma bmi2`), or the
/// architecture's name elsewhere.
#[must_use]
pub fn cpu_features() -> String {
    #[cfg(target_arch = "x86_64")]
    {
        use std::is_x86_feature_detected as has;
        let f = [
            ("avx512f", has!("avx512f")),
            ("avx512vl", has!("avx512vl")),
            ("avx2", has!("avx2")),
            ("fma", has!("fma")),
            ("bmi2", has!("bmi2")),
        ];
        let on: Vec<&str> = f.iter().filter(|x| x.1).map(|x| x.0).collect();
        format!("x86_64 {}", on.join(" "))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        std::env::consts::ARCH.to_string()
    }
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

/// Runs the Embree harness on `file` and parses its JSON lines: every mode and the build
/// times when `modes` is empty, else only `modes` (`--modes`) and no build timing.
#[allow(clippy::too_many_arguments)]
pub fn embree(
    script: &Path,
    file: &Path,
    k: usize,
    threads: usize,
    reps: usize,
    modes: &[String],
    extra: &[String],
) -> Result<EmbreeRates> {
    let json = std::env::temp_dir().join(format!("shbake-embree-{}.jsonl", std::process::id()));
    let mut cmd = std::process::Command::new(script);
    cmd.arg(file).arg(k.to_string()).arg(threads.to_string());
    if !modes.is_empty() || !extra.is_empty() {
        cmd.arg("--").args(extra);
    }
    if !modes.is_empty() {
        cmd.args(["--modes", &modes.join(","), "--build-reps", "0"]);
    }
    let out = cmd
        .env("JSON_OUT", &json)
        .env("REPS", reps.max(1).to_string())
        .output()
        .map_err(|e| Error::io(script, e))?;
    if !out.status.success() {
        let tail = String::from_utf8_lossy(&out.stderr);
        let tail: String = tail.lines().rev().take(5).collect::<Vec<_>>().join(" | ");
        return Err(Error::invalid(
            script,
            format!("Embree harness failed: {tail}"),
        ));
    }
    let text = std::fs::read_to_string(&json).map_err(|e| Error::io(&json, e))?;
    let _ = std::fs::remove_file(&json);
    parse_embree(&text, threads).ok_or_else(|| Error::invalid(&json, "no Embree trace lines"))
}

/// Parses the harness' JSON lines (`kind` = `trace` with `mode`, `threads`, `mrays_median`;
/// `kind` = `build`).
#[must_use]
pub fn parse_embree(text: &str, threads: usize) -> Option<EmbreeRates> {
    let mut r = EmbreeRates::default();
    let mut any = false;
    for line in text.lines() {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else {
            continue;
        };
        let num = |k: &str| v.get(k).and_then(serde_json::Value::as_f64);
        match v.get("kind").and_then(|k| k.as_str()) {
            Some("trace") => {
                let (Some(t), Some(m)) = (num("threads"), num("mrays_median")) else {
                    continue;
                };
                let slot = if t as usize == 1 {
                    0
                } else if t as usize == threads {
                    1
                } else {
                    continue;
                };
                let mode = v.get("mode").and_then(|k| k.as_str()).unwrap_or("");
                any = true;
                match r.modes.iter_mut().find(|(m, _)| m == mode) {
                    Some((_, rates)) => rates[slot] = m,
                    None => {
                        let mut rates = [0.0; 2];
                        rates[slot] = m;
                        r.modes.push((mode.to_string(), rates));
                    }
                }
                if mode == "single" && slot == 0 {
                    r.occluded_fraction = num("occluded_fraction").unwrap_or(0.0);
                    r.verts = num("verts").unwrap_or(0.0) as u64;
                }
            }
            Some("build") => {
                let q = v.get("quality").and_then(|k| k.as_str()).unwrap_or("");
                if q.eq_ignore_ascii_case("high") || r.build_ms == 0.0 {
                    let ms = num("build_ms")
                        .or_else(|| num("build_s_median").map(|s| s * 1e3))
                        .or_else(|| num("build_s").map(|s| s * 1e3));
                    if let Some(ms) = ms {
                        r.build_ms = ms;
                    }
                }
            }
            _ => {}
        }
    }
    any.then_some(r)
}

/// Bracketed per-round ratios: Embree run i sat between shbake's runs i and i + 1, so round i
/// is the mean of those two shbake rates over run i's rate of `mode` at thread slot `slot`
/// (a drift of the machine's speed during a round then weighs on both sides alike).
/// `shbake` has one entry more than `runs`.
#[must_use]
pub fn round_ratios(shbake: &[f64], runs: &[EmbreeRates], mode: &str, slot: usize) -> Vec<f64> {
    shbake
        .windows(2)
        .zip(runs)
        .map(|(b, run)| 0.5 * (b[0] + b[1]) / run.mode(mode, slot))
        .collect()
}

/// The ratio of the peaks: shbake's fastest run over Embree's fastest run of `mode` (at thread
/// slot `slot`) in the same rounds. On a shared machine, interference only ever slows a run
/// down, so each side's fastest run is its least disturbed one (as the harness' own "best").
#[must_use]
pub fn peak_ratio(shbake: &[f64], runs: &[EmbreeRates], mode: &str, slot: usize) -> f64 {
    let embree = runs.iter().map(|r| r.mode(mode, slot)).collect();
    Rate::of(shbake.to_vec()).best / Rate::of(embree).best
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
    scene: &crate::scene::Scene,
    k: usize,
    threads: usize,
    reps: usize,
    seed: u64,
) -> Result<Vec<f64>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| Error::invalid("bench", format!("thread pool: {e}")))?;
    let topts = crate::transfer::TransferOptions {
        samples: k,
        seed,
        ..crate::transfer::TransferOptions::default()
    };
    Ok((0..reps.max(1))
        .map(|_| {
            let t0 = Instant::now();
            let t = pool.install(|| crate::transfer::bake(scene, &topts, &|_| {}));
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

/// A Markdown table of `rows` (rates are medians; the ×single and ×best columns are medians of
/// per-round ratios, ×peak the ratio of the fastest runs; T = `threads`).
#[must_use]
pub fn table(rows: &[Row], threads: usize) -> String {
    let mut s = String::new();
    let t = threads;
    let _ = writeln!(
        s,
        "| mesh | tris | verts | build ms | obvhs 1T | shbake single 1T | shbake 1T | shbake {t}T | occl. | Embree single 1T / {t}T | Embree stream 1T / {t}T | Embree best 1T / {t}T | Embree occl. | ×single 1T | ×single {t}T | ×best 1T | ×best {t}T | ×peak 1T / {t}T | bake Mvs/s 1T / {t}T | CLI Mvs/s 1T / {t}T | CLI ×best 1T / {t}T |"
    );
    let _ = writeln!(s, "|{}", "---|".repeat(21));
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

/// One measurement of the scaling table: a whole shadowed bake of `mesh` at `k` samples on
/// `threads` threads.
#[derive(Debug, Clone)]
pub struct ScalingRow {
    pub mesh: String,
    pub verts: usize,
    pub triangles: usize,
    pub k: usize,
    pub threads: usize,
    /// Median wall time (s).
    pub seconds: f64,
}

impl ScalingRow {
    /// Nanoseconds per vertex·sample.
    #[must_use]
    pub fn ns_per_vs(&self) -> f64 {
        self.seconds * 1e9 / (self.verts as f64 * self.k as f64).max(1.0)
    }
}

/// Whole-bake time of `scene` at each `k` of `ks` and each thread count of `threads` (median of
/// `reps` rounds).
pub fn scaling(
    name: &str,
    scene: &crate::scene::Scene,
    ks: &[usize],
    threads: &[usize],
    reps: usize,
) -> Result<Vec<ScalingRow>> {
    let verts = scene.placements.iter().map(|p| p.positions.len()).sum();
    let triangles = scene.placements.iter().map(|p| p.triangles.len()).sum();
    let mut rows = Vec::new();
    for &k in ks {
        // The thread counts take turns, one bake each per round (as the ray table's rounds), so
        // a slow minute does not land on one side of a speed-up.
        let mut secs = vec![Vec::new(); threads.len()];
        for _ in 0..reps.max(1) {
            for (s, &t) in secs.iter_mut().zip(threads) {
                s.extend(time_bake(scene, k, t, 1, 0)?);
            }
        }
        for (s, &t) in secs.into_iter().zip(threads) {
            rows.push(ScalingRow {
                mesh: name.to_string(),
                verts,
                triangles,
                k,
                threads: t,
                seconds: Rate::of(s).median,
            });
        }
    }
    Ok(rows)
}

/// A Markdown table of scaling measurements: time, ns per vertex·sample (flat = linear in
/// vertices and samples) and the speed-up over 1 thread of the same mesh and K.
#[must_use]
pub fn scaling_table(rows: &[ScalingRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| mesh | tris | verts | K | threads | bake s | ns / vertex·sample | speed-up vs 1T |"
    );
    let _ = writeln!(s, "|{}", "---|".repeat(8));
    for r in rows {
        let one = rows
            .iter()
            .find(|o| o.mesh == r.mesh && o.k == r.k && o.threads == 1)
            .map_or(f64::NAN, |o| o.seconds / r.seconds.max(1e-12));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.3} | {:.1} | {:.2} |",
            r.mesh,
            r.triangles,
            r.verts,
            r.k,
            r.threads,
            r.seconds,
            r.ns_per_vs(),
            one
        );
    }
    s
}

/// Peak resident memory of one `shbake bake` process, from `/usr/bin/time -v`.
#[derive(Debug, Clone)]
pub struct MemoryRow {
    pub mesh: String,
    pub triangles: usize,
    pub verts: usize,
    pub transfer: String,
    pub samples: usize,
    /// Maximum resident set size (bytes).
    pub peak_bytes: u64,
}

/// Runs `time -v EXE bake FILE --transfer KIND --samples K -o OUT` and parses "Maximum resident
/// set size (kbytes)".
pub fn peak_memory(
    time: &Path,
    exe: &Path,
    file: &Path,
    transfer: &str,
    samples: usize,
    out: &Path,
) -> Result<u64> {
    let o = std::process::Command::new(time)
        .arg("-v")
        .arg(exe)
        .arg("bake")
        .arg(file)
        .args([
            "--transfer",
            transfer,
            "--samples",
            &samples.to_string(),
            "-o",
        ])
        .arg(out)
        .output()
        .map_err(|e| Error::io(time, e))?;
    let _ = std::fs::remove_file(out);
    let err = String::from_utf8_lossy(&o.stderr);
    if !o.status.success() {
        let tail: String = err.lines().rev().take(5).collect::<Vec<_>>().join(" | ");
        return Err(Error::invalid(exe, format!("bake failed: {tail}")));
    }
    parse_max_rss(&err).ok_or_else(|| Error::invalid(time, "no \"Maximum resident set size\""))
}

/// The "Maximum resident set size (kbytes): N" line of GNU time's `-v` report, in bytes.
#[must_use]
pub fn parse_max_rss(report: &str) -> Option<u64> {
    report.lines().find_map(|l| {
        let (key, val) = l.trim().split_once(':')?;
        (key == "Maximum resident set size (kbytes)")
            .then(|| val.trim().parse::<u64>().ok())
            .flatten()
            .map(|kb| kb * 1024)
    })
}

/// A Markdown table of peak memory: per million triangles and vertices, both as peak ÷ size
/// and as the slope from the smallest mesh of the same transfer (which removes the fixed cost of
/// the process: code, thread stacks, the embedded default sky and its projection).
#[must_use]
pub fn memory_table(rows: &[MemoryRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| mesh | tris | verts | transfer | K | peak RSS MB | MB per M tris | MB per M verts | slope MB per M tris | slope MB per M verts |"
    );
    let _ = writeln!(s, "|{}", "---|".repeat(10));
    for r in rows {
        let mb = |b: u64| b as f64 / (1 << 20) as f64;
        let per = |x: f64, n: usize| x / (n as f64 / 1e6).max(1e-9);
        let _ = write!(
            s,
            "| {} | {} | {} | {} | {} | {:.0} | {:.0} | {:.0} ",
            r.mesh,
            r.triangles,
            r.verts,
            r.transfer,
            r.samples,
            mb(r.peak_bytes),
            per(mb(r.peak_bytes), r.triangles),
            per(mb(r.peak_bytes), r.verts),
        );
        let first = rows
            .iter()
            .filter(|o| o.transfer == r.transfer)
            .min_by_key(|o| o.triangles);
        match first {
            Some(f) if f.triangles < r.triangles => {
                let d = mb(r.peak_bytes) - mb(f.peak_bytes);
                let _ = writeln!(
                    s,
                    "| {:.0} | {:.0} |",
                    per(d, r.triangles - f.triangles),
                    per(d, r.verts.saturating_sub(f.verts))
                );
            }
            _ => {
                let _ = writeln!(s, "| – | – |");
            }
        }
    }
    s
}

/// The end-to-end comparison: a bake's cost is the rays it *needs*. For one mesh, the
/// rays per vertex each sampling strategy needs to reach a shaded-radiance error (from an
/// [`crate::accuracy::sweep`] on a subset of the vertices, default environment, 3 bands), the
/// time Embree's best mode would spend on just the rays of a plain bake with that strategy (all
/// vertices × K ÷ Embree's measured rate: a lower bound for an Embree-based baker, which still
/// has to generate rays and accumulate SH), and shbake's whole bake at the K its default
/// sampler needs (BVH build, ray starts, clear-hemisphere test, tracing, accumulation).
#[derive(Debug, Clone)]
pub struct EndToEnd {
    pub mesh: String,
    pub verts: usize,
    pub target: f64,
    pub threads: usize,
    /// (strategy, rays per vertex to reach `target`, or `None` when not reached by the largest
    /// count measured, which is then the value used as a lower bound).
    pub needed: Vec<(String, Option<f64>)>,
    /// Largest count measured.
    pub max_samples: usize,
    /// Embree's best mode at `threads` (name, Mrays/s).
    pub embree_best: (String, f64),
    /// Rays per vertex shbake baked with (its default sampler's need, rounded up).
    pub shbake_k: usize,
    /// Median wall time of shbake's whole bake at `shbake_k`, seconds.
    pub shbake_seconds: f64,
}

/// Measures [`EndToEnd`] for `row` (which must have Embree figures) at `target` error.
pub fn end_to_end(
    row: &Row,
    target: f64,
    threads: usize,
    reps: usize,
    vertices: usize,
) -> Result<Option<EndToEnd>> {
    use crate::accuracy::{samples_to_reach, sweep, Strategy, SweepOptions};
    use crate::math::sequence::PointSet;
    use crate::transfer::Importance;
    let Some(embree) = &row.embree else {
        return Ok(None);
    };
    let scene = import::import(&asset::read(&row.file)?, None)?;
    let env = crate::bake::EnvInput::default_env(1024, 512);
    let sh = env.project(3)?.sh();
    let strategy = |sampler| Strategy {
        sampler,
        importance: Importance::Cosine,
    };
    let samples: Vec<usize> = (4..=14).map(|p| 1 << p).collect();
    let max_samples = *samples.last().unwrap_or(&1);
    let strategies = vec![
        strategy(PointSet::Uniform),
        strategy(PointSet::Stratified),
        strategy(crate::transfer::DEFAULT_SAMPLER),
    ];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| Error::invalid("bench", format!("thread pool: {e}")))?;
    let report = pool.install(|| {
        sweep(
            &scene,
            &sh,
            &env.map.image,
            &SweepOptions {
                bands: 3,
                strategies: strategies.clone(),
                samples,
                reference_samples: 4 * max_samples,
                max_vertices: vertices,
                min_seconds: 0.0,
                max_repetitions: 1,
                max_bands: 0,
                ..SweepOptions::default()
            },
        )
    })?;
    let needed: Vec<(String, Option<f64>)> = strategies
        .iter()
        .map(|s| {
            let name = s.name();
            let reach = samples_to_reach(&report.records, &name, target).map(|r| r.samples);
            (name, reach)
        })
        .collect();
    // shbake bakes with its default sampler, at the count that strategy needs.
    let default_name = strategy(crate::transfer::DEFAULT_SAMPLER).name();
    let fib = needed
        .iter()
        .find(|(name, _)| *name == default_name)
        .and_then(|(_, k)| *k)
        .map_or(max_samples, |k| k.ceil() as usize);
    let seconds = Rate::of(time_bake(&scene, fib, threads, reps, 0)?).median;
    Ok(Some(EndToEnd {
        mesh: row.mesh.clone(),
        verts: row.verts,
        target,
        threads,
        needed,
        max_samples,
        embree_best: embree.best(usize::from(threads > 1)),
        shbake_k: fib,
        shbake_seconds: seconds,
    }))
}

/// A Markdown table of [`EndToEnd`] rows: per strategy, the rays per vertex it needs and the
/// Embree ray time of a plain bake with it, against shbake's whole bake.
#[must_use]
pub fn end_to_end_table(rows: &[EndToEnd]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| mesh | verts | threads | error target | strategy | rays/vertex needed | Embree best Mrays/s | Embree ray time of a plain bake s | shbake rays/vertex | shbake whole bake s | Embree time ÷ shbake time |"
    );
    let _ = writeln!(s, "|{}", "---|".repeat(11));
    for r in rows {
        for (name, k) in &r.needed {
            let (kv, shown) = match k {
                Some(k) => (*k, format!("{k:.0}")),
                None => (r.max_samples as f64, format!("> {}", r.max_samples)),
            };
            let embree_s = r.verts as f64 * kv / (r.embree_best.1 * 1e6);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {}% | {} | {} | {:.2} ({}) | {}{:.2} | {} | {:.2} | {}{:.1} |",
                r.mesh,
                r.verts,
                r.threads,
                100.0 * r.target,
                name,
                shown,
                r.embree_best.1,
                r.embree_best.0,
                if k.is_none() { "> " } else { "" },
                embree_s,
                r.shbake_k,
                r.shbake_seconds,
                if k.is_none() { "> " } else { "" },
                embree_s / r.shbake_seconds.max(1e-12),
            );
        }
    }
    s
}
