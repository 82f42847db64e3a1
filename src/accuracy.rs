//! Accuracy against speed: bake one scene with every sampling strategy at a ladder of
//! sample counts, time each bake, and measure its error against a high-sample reference bake;
//! separately, measure the SH truncation error against a brute-force, non-SH reference.
//!
//! Data in → data out: [`sweep`] returns a [`Report`]; the only file writer here is
//! [`write_json`] (charts: [`crate::chart`]).
//!
//! **Strategy sweep.** For each [`Strategy`] (a [`PointSet`] × [`Importance`]) and sample count
//! N, the shadowed transfer g (Sloan et al. 2002, eq. 8) is baked with a fixed seed, and the
//! median wall time of a few repetitions is kept for short runs. The reference ĝ is the mean of
//! two bakes of [`SweepOptions::reference`] at [`SweepOptions::reference_samples`] with seeds
//! s+1000 and s+2000 (independent of every measured bake). Three errors, over the measured
//! vertices v (coefficients i < n², channels c, environment coefficients L_i):
//!
//! * coefficient RMS: √(mean_{v,i} (g_vi − ĝ_vi)²) (dimensionless; an unoccluded vertex has
//!   g₀ = √π/2 ≈ 0.886);
//! * radiance RMS: with E_vc = Σ_i L_ic·g_vi the shaded radiance (albedo 1) and
//!   e_v = √(mean_c (E_vc − Ê_vc)²), √(mean_v e_v²) / √(mean_{v,c} Ê_vc²);
//! * max vertex error: max_v e_v divided by the same RMS reference radiance.
//!
//! The reference's own error is estimated from its two halves: for independent estimates
//! r₁, r₂ of the truth, the error of their mean is ≈ ‖r₁ − r₂‖/2 ([`ReferenceInfo::error`]);
//! since the reference is independent of the judged bake, a measured error m is
//! √(true² + reference²), so a reference error ≤ m/3 changes m by at most 6%.
//!
//! **Band sweep.** On a subsample of vertices, E_n = Σ_{i<n²} L_i·g_i for n = 1…max_bands (the
//! truncated SH product, L and g from the reference strategy) against a brute-force radiance
//! E = ∫ L(ω)·V(ω)·max(n·ω, 0)/π dω computed without SH: a deterministic quadrature over the
//! pixels of the (solid-angle-weighted, downsampled) equirectangular map, one ray per
//! sub-pixel, a pixel of weight w_p split into k×k sub-pixels, k = ⌈w_p/(10⁻⁴·Σw)⌉ ≤ 32, so a
//! shadow edge across it misjudges at most ~max(10⁻⁴·Σw, w_p/32) (a sun pixel of the default
//! sky at 512×256 holds ~5% of Σw: ≤ 0.15% each). Both sides use the same piecewise-constant
//! map, so the difference is the truncation error plus the (reported) Monte Carlo noise of g.

use crate::accel::Accel;
use crate::env::{self, EnvMap, ShRgb};
use crate::error::{Error, Result};
use crate::math::sequence::PointSet;
use crate::math::sh;
use crate::scene::Scene;
use crate::transfer::{self, Importance, Transfer, TransferKind, TransferOptions};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Default sample ladder: 16…16384 rays per vertex, powers of 4.
pub const DEFAULT_SAMPLES: [usize; 6] = [16, 64, 256, 1024, 4096, 16384];

/// One sampling strategy: the unit-square point set and the hemisphere warp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Strategy {
    pub sampler: PointSet,
    pub importance: Importance,
}

impl Strategy {
    /// Every combination of [`PointSet::ALL`] × [`Importance::ALL`] (point set major), so new
    /// strategies appear here automatically.
    #[must_use]
    pub fn all() -> Vec<Strategy> {
        PointSet::ALL
            .into_iter()
            .flat_map(|sampler| {
                Importance::ALL.into_iter().map(move |importance| Strategy {
                    sampler,
                    importance,
                })
            })
            .collect()
    }

    /// "sampler+importance", e.g. "sobol+cosine".
    #[must_use]
    pub fn name(self) -> String {
        format!("{}+{}", self.sampler.name(), self.importance.name())
    }

    /// Inverse of [`Strategy::name`]; a bare sampler name means cosine importance.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Strategy> {
        let (s, i) = name.split_once('+').unwrap_or((name, "cosine"));
        Some(Strategy {
            sampler: PointSet::from_name(s)?,
            importance: Importance::from_name(i)?,
        })
    }
}

/// What [`sweep`] measures.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// SH bands of the strategy sweep.
    pub bands: usize,
    pub strategies: Vec<Strategy>,
    /// Rays per vertex, ascending (duplicates are dropped).
    pub samples: Vec<usize>,
    /// Strategy of the reference bakes.
    pub reference: Strategy,
    /// Rays per vertex of each reference bake; 0 means 4 × the largest of `samples`.
    pub reference_samples: usize,
    /// Seed of the measured bakes (the references use seed + 1000 and seed + 2000).
    pub seed: u64,
    /// Measure at most this many vertices (every k-th global vertex); 0 = all. The whole scene
    /// still occludes.
    pub max_vertices: usize,
    /// Timing: repeat a bake until this much time has been spent (the median is kept, without
    /// the first, cold run when there were three or more)…
    pub min_seconds: f64,
    /// …or this many repetitions were made.
    pub max_repetitions: usize,
    /// Band sweep up to this many bands; 0 skips it.
    pub max_bands: usize,
    /// Vertices of the band sweep (spread evenly over the usable ones).
    pub band_vertices: usize,
    /// Width the map is downsampled to (at most) for the band sweep's brute-force quadrature.
    pub band_env_width: usize,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            bands: 3,
            strategies: Strategy::all(),
            samples: DEFAULT_SAMPLES.to_vec(),
            reference: Strategy {
                sampler: PointSet::Sobol,
                importance: Importance::Cosine,
            },
            reference_samples: 0,
            seed: 1,
            max_vertices: 0,
            min_seconds: 1.0,
            max_repetitions: 5,
            max_bands: 8,
            band_vertices: 96,
            band_env_width: 512,
        }
    }
}

/// The three error measures of one bake (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Errors {
    pub coeff_rms: f64,
    /// Relative to the RMS reference radiance.
    pub radiance_rms: f64,
    /// Relative to the RMS reference radiance.
    pub max_vertex: f64,
}

/// One measured bake.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Record {
    /// [`Strategy::name`].
    pub strategy: String,
    pub sampler: String,
    pub importance: String,
    pub samples: usize,
    /// Median wall time of the bake (BVH build included), seconds.
    pub seconds: f64,
    pub repetitions: usize,
    pub rays: u64,
    /// Measured vertices whose upper hemisphere is free of geometry: exact transfer, no rays.
    pub clear_vertices: u64,
    pub coeff_rms: f64,
    pub radiance_rms: f64,
    pub max_vertex: f64,
}

/// The reference and its estimated error.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReferenceInfo {
    pub strategy: String,
    pub samples: usize,
    pub seeds: [u64; 2],
    /// Wall time of both reference bakes.
    pub seconds: f64,
    /// Estimated error of the reference (the mean of the two bakes): half their difference.
    pub error: Errors,
}

/// Truncation error at one band count.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BandRecord {
    pub bands: usize,
    /// RMS over the band-sweep vertices of |E_n − E_brute|, relative to the RMS of E_brute.
    pub radiance_rms: f64,
    /// Largest vertex error, relative to the RMS of E_brute.
    pub max_vertex: f64,
}

/// Error against band count.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BandSweep {
    pub vertices: usize,
    pub env_width: usize,
    pub env_height: usize,
    /// Mean brute-force rays per vertex.
    pub brute_rays_per_vertex: f64,
    /// Rays per vertex of the SH transfer (two seeds, averaged).
    pub transfer_samples: usize,
    /// Estimated Monte Carlo error of the SH side at the largest band count, relative like
    /// the records: the floor below which truncation error cannot be seen.
    pub noise_radiance_rms: f64,
    pub seconds: f64,
    pub records: Vec<BandRecord>,
}

/// Everything [`sweep`] measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Free-form labels for charts and tables (left empty by [`sweep`]).
    pub asset: String,
    pub environment: String,
    pub vertices: usize,
    pub measured_vertices: usize,
    pub triangles: usize,
    pub bands: usize,
    pub threads: usize,
    /// RMS reference radiance (absolute), the denominator of the relative errors.
    pub reference_radiance_rms: f64,
    pub reference: ReferenceInfo,
    pub records: Vec<Record>,
    pub band_sweep: Option<BandSweep>,
    pub seconds: f64,
}

/// Runs the strategy sweep and (when `opts.max_bands > 0`) the band sweep. `env_sh` lights the
/// strategy sweep (at least `opts.bands` bands); `env_map` is the same environment as an
/// equirectangular map (unrotated, in the orientation `env_sh` was projected from), used by the
/// band sweep, which projects it itself.
///
/// # Errors
/// [`Error::Usage`] for empty or zero sample counts, no strategies, bad band counts, a scene
/// without vertices, an environment with fewer bands than `opts.bands`, or an environment under
/// which the reference radiance is zero (relative errors undefined).
pub fn sweep(
    scene: &Scene,
    env_sh: &ShRgb,
    env_map: &EnvMap,
    opts: &SweepOptions,
) -> Result<Report> {
    let started = Instant::now();
    validate(scene, env_sh, env_map, opts)?;
    let mut samples = opts.samples.clone();
    samples.sort_unstable();
    samples.dedup();
    let largest = samples.last().copied().unwrap_or(1);
    let reference_samples = if opts.reference_samples == 0 {
        largest.saturating_mul(4)
    } else {
        opts.reference_samples
    };
    let nc = sh::num_coeffs(opts.bands);
    let vertices: usize = scene.placements.iter().map(|p| p.positions.len()).sum();
    let triangles: usize = scene.placements.iter().map(|p| p.triangles.len()).sum();
    let stride = if opts.max_vertices == 0 {
        1
    } else {
        vertices.div_ceil(opts.max_vertices).max(1)
    };
    let selected: Vec<usize> = (0..vertices).step_by(stride).collect();
    let select = |g: u64| g as usize % stride == 0;

    let options = |s: Strategy, samples: usize, seed: u64| TransferOptions {
        kind: TransferKind::Shadowed,
        bands: opts.bands,
        samples,
        seed,
        sampler: s.sampler,
        importance: s.importance,
        ..TransferOptions::default()
    };
    let seeds = [opts.seed + 1000, opts.seed + 2000];
    let t0 = Instant::now();
    let r1 = gather(
        &transfer::bake_vertices(
            scene,
            &options(opts.reference, reference_samples, seeds[0]),
            &select,
            &|_| {},
        ),
        &selected,
        nc,
    );
    let r2 = gather(
        &transfer::bake_vertices(
            scene,
            &options(opts.reference, reference_samples, seeds[1]),
            &select,
            &|_| {},
        ),
        &selected,
        nc,
    );
    let reference_seconds = t0.elapsed().as_secs_f64();
    let reference: Vec<f64> = r1.iter().zip(&r2).map(|(a, b)| 0.5 * (a + b)).collect();
    let ref_radiance = radiance_all(&reference, nc, env_sh);
    let ref_rms = rms(&ref_radiance);
    if !(ref_rms > 0.0 && ref_rms.is_finite()) {
        return Err(Error::Usage(
            "accuracy: the reference radiance is zero under this environment; relative errors \
             are undefined"
                .into(),
        ));
    }
    let half = compare(&r1, &r2, nc, env_sh, ref_rms);
    let reference_error = Errors {
        coeff_rms: half.coeff_rms / 2.0,
        radiance_rms: half.radiance_rms / 2.0,
        max_vertex: half.max_vertex / 2.0,
    };

    let mut records = Vec::new();
    for &s in &opts.strategies {
        for &n in &samples {
            let o = options(s, n, opts.seed);
            let (t, seconds, repetitions) = timed(opts, || {
                transfer::bake_vertices(scene, &o, &select, &|_| {})
            });
            let e = compare(&gather(&t, &selected, nc), &reference, nc, env_sh, ref_rms);
            records.push(Record {
                strategy: s.name(),
                sampler: s.sampler.name().into(),
                importance: s.importance.name().into(),
                samples: n,
                seconds,
                repetitions,
                rays: t.rays,
                clear_vertices: t.clear_vertices,
                coeff_rms: e.coeff_rms,
                radiance_rms: e.radiance_rms,
                max_vertex: e.max_vertex,
            });
        }
    }
    let band_sweep =
        (opts.max_bands > 0).then(|| band_sweep(scene, env_map, opts, reference_samples, seeds));
    Ok(Report {
        asset: String::new(),
        environment: String::new(),
        vertices,
        measured_vertices: selected.len(),
        triangles,
        bands: opts.bands,
        threads: rayon::current_num_threads(),
        reference_radiance_rms: ref_rms,
        reference: ReferenceInfo {
            strategy: opts.reference.name(),
            samples: reference_samples,
            seeds,
            seconds: reference_seconds,
            error: reference_error,
        },
        records,
        band_sweep,
        seconds: started.elapsed().as_secs_f64(),
    })
}

fn validate(scene: &Scene, env_sh: &ShRgb, env_map: &EnvMap, opts: &SweepOptions) -> Result<()> {
    let usage = |m: String| Err(Error::Usage(format!("accuracy: {m}")));
    if !(1..=sh::MAX_BANDS).contains(&opts.bands) {
        return usage(format!(
            "bands {} outside 1..={}",
            opts.bands,
            sh::MAX_BANDS
        ));
    }
    if opts.max_bands > sh::MAX_BANDS {
        return usage(format!(
            "max bands {} above {}",
            opts.max_bands,
            sh::MAX_BANDS
        ));
    }
    if opts.samples.is_empty() || opts.samples.contains(&0) {
        return usage("sample counts must be a non-empty list of positive numbers".into());
    }
    if opts.strategies.is_empty() {
        return usage("no strategies".into());
    }
    if env_sh.coeffs.len() < sh::num_coeffs(opts.bands) {
        return usage(format!(
            "the environment has {} bands, fewer than {}",
            env_sh.bands, opts.bands
        ));
    }
    if scene.placements.iter().all(|p| p.positions.is_empty()) {
        return usage("the scene has no triangle vertices".into());
    }
    if opts.max_bands > 0
        && (env_map.width == 0 || env_map.data.len() != env_map.width * env_map.height)
    {
        return usage("the environment map is empty or malformed".into());
    }
    Ok(())
}

/// Runs `f` until `opts.min_seconds` were spent or `opts.max_repetitions` runs were made;
/// returns the first result, the median time and the number of runs.
fn timed(opts: &SweepOptions, mut f: impl FnMut() -> Transfer) -> (Transfer, f64, usize) {
    let mut times = Vec::new();
    let mut first = None;
    let mut total = 0.0;
    loop {
        let t0 = Instant::now();
        let t = f();
        let dt = t0.elapsed().as_secs_f64();
        times.push(dt);
        total += dt;
        first.get_or_insert(t);
        if total >= opts.min_seconds || times.len() >= opts.max_repetitions.max(1) {
            break;
        }
    }
    let runs = times.len();
    if runs > 2 {
        // The first run of a configuration also pays for cold caches and page faults.
        times.remove(0);
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    // `first` is always set: the loop runs at least once.
    let t = first.unwrap_or(Transfer {
        bands: 0,
        channels: 1,
        coeffs: Vec::new(),
        rays: 0,
        interreflection: None,
        clear_vertices: 0,
    });
    (t, median, runs)
}

/// The coefficients of the `selected` global vertices, as f64, vertex-major.
fn gather(t: &Transfer, selected: &[usize], nc: usize) -> Vec<f64> {
    let all: Vec<f32> = t.coeffs.iter().flatten().copied().collect();
    let mut out = Vec::with_capacity(selected.len() * nc);
    for &g in selected {
        match all.get(g * nc..(g + 1) * nc) {
            Some(v) => out.extend(v.iter().map(|&x| f64::from(x))),
            None => out.extend(std::iter::repeat_n(0.0, nc)),
        }
    }
    out
}

/// Shaded radiance E_c = Σ_i L_ic·g_i of every vertex (`nc` coefficients each, truncating to
/// the first `nc` environment coefficients).
fn radiance_all(g: &[f64], nc: usize, env: &ShRgb) -> Vec<[f64; 3]> {
    g.chunks_exact(nc)
        .map(|v| radiance_truncated(v, env, nc))
        .collect()
}

/// Σ_{i<k} L_ic·g_i.
fn radiance_truncated(g: &[f64], env: &ShRgb, k: usize) -> [f64; 3] {
    let mut e = [0.0; 3];
    for (gi, l) in g.iter().zip(&env.coeffs).take(k) {
        for c in 0..3 {
            e[c] += gi * l[c];
        }
    }
    e
}

/// √(mean_{v,c} x²).
fn rms(x: &[[f64; 3]]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let s: f64 = x.iter().flatten().map(|v| v * v).sum();
    (s / (3 * x.len()) as f64).sqrt()
}

/// The three errors of transfer `a` against `b` (both vertex-major, `nc` each).
fn compare(a: &[f64], b: &[f64], nc: usize, env: &ShRgb, ref_rms: f64) -> Errors {
    let count = a.len().min(b.len());
    let coeff: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let coeff_rms = (coeff / count.max(1) as f64).sqrt();
    let (ea, eb) = (radiance_all(a, nc, env), radiance_all(b, nc, env));
    let (sum, max) = vertex_errors(&ea, &eb);
    Errors {
        coeff_rms,
        radiance_rms: (sum / ea.len().max(1) as f64).sqrt() / ref_rms,
        max_vertex: max / ref_rms,
    }
}

/// (Σ_v e_v², max_v e_v) with e_v = √(mean_c (a_vc − b_vc)²).
fn vertex_errors(a: &[[f64; 3]], b: &[[f64; 3]]) -> (f64, f64) {
    let mut sum = 0.0;
    let mut max = 0.0_f64;
    for (x, y) in a.iter().zip(b) {
        let e2 = (0..3).map(|c| (x[c] - y[c]).powi(2)).sum::<f64>() / 3.0;
        sum += e2;
        max = max.max(e2.sqrt());
    }
    (sum, max)
}

/// Least-squares slope of ln(radiance RMS error) against ln(samples) over the records of
/// `strategy` (`None` with fewer than two usable points).
#[must_use]
pub fn fit_slope(records: &[Record], strategy: &str) -> Option<f64> {
    let pts: Vec<(f64, f64)> = records
        .iter()
        .filter(|r| r.strategy == strategy && r.radiance_rms > 0.0 && r.samples > 0)
        .map(|r| ((r.samples as f64).ln(), r.radiance_rms.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// Samples and time a strategy needs to reach a radiance RMS error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reach {
    pub samples: f64,
    pub seconds: f64,
    /// False when the smallest measured count already met the target (the values are that
    /// count's, an upper bound).
    pub interpolated: bool,
}

/// Where `strategy`'s radiance RMS error first falls to `target`, interpolated linearly in
/// log-log between the two measured counts around it (in both samples and seconds); `None`
/// when no measured count reaches it.
#[must_use]
pub fn samples_to_reach(records: &[Record], strategy: &str, target: f64) -> Option<Reach> {
    let mut rs: Vec<&Record> = records.iter().filter(|r| r.strategy == strategy).collect();
    rs.sort_by_key(|r| r.samples);
    let first = rs.first()?;
    if first.radiance_rms <= target {
        return Some(Reach {
            samples: first.samples as f64,
            seconds: first.seconds,
            interpolated: false,
        });
    }
    rs.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        (a.radiance_rms > target && b.radiance_rms <= target).then(|| {
            let t =
                (target.ln() - a.radiance_rms.ln()) / (b.radiance_rms.ln() - a.radiance_rms.ln());
            let lerp =
                |x: f64, y: f64| (x.max(1e-12).ln() * (1.0 - t) + y.max(1e-12).ln() * t).exp();
            Reach {
                samples: lerp(a.samples as f64, b.samples as f64),
                seconds: lerp(a.seconds, b.seconds),
                interpolated: true,
            }
        })
    })
}

/// Strategy names of `records`, in first-appearance order.
#[must_use]
pub fn strategies(records: &[Record]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in records {
        if !out.contains(&r.strategy) {
            out.push(r.strategy.clone());
        }
    }
    out
}

/// A plain-text table of the report (one row per record, then the reference, the band sweep
/// and the 1% radiance-error crossing of each strategy).
#[must_use]
pub fn table(report: &Report) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} under {}: {} vertices ({} measured), {} triangles, {} bands, {} threads",
        report.asset,
        report.environment,
        report.vertices,
        report.measured_vertices,
        report.triangles,
        report.bands,
        report.threads
    );
    let _ = writeln!(
        s,
        "{:<20} {:>7} {:>10} {:>12} {:>11} {:>12} {:>11}",
        "strategy", "samples", "seconds", "Mrays/s", "coeff RMS", "radiance RMS", "max vertex"
    );
    for r in &report.records {
        let mrays = if r.seconds > 0.0 {
            r.rays as f64 / r.seconds / 1e6
        } else {
            0.0
        };
        let _ = writeln!(
            s,
            "{:<20} {:>7} {:>10.4} {:>12.1} {:>11.3e} {:>12.3e} {:>11.3e}",
            r.strategy, r.samples, r.seconds, mrays, r.coeff_rms, r.radiance_rms, r.max_vertex
        );
    }
    let e = &report.reference.error;
    let _ = writeln!(
        s,
        "reference: {} at {} samples (mean of seeds {} and {}, {:.2} s); its estimated error: \
         coeff RMS {:.3e}, radiance RMS {:.3e}, max vertex {:.3e}",
        report.reference.strategy,
        report.reference.samples,
        report.reference.seeds[0],
        report.reference.seeds[1],
        report.reference.seconds,
        e.coeff_rms,
        e.radiance_rms,
        e.max_vertex
    );
    if let Some(min) = report
        .records
        .iter()
        .map(|r| r.radiance_rms)
        .min_by(f64::total_cmp)
    {
        let _ = writeln!(
            s,
            "smallest measured radiance RMS error {min:.3e} = {:.1} × the reference's",
            min / e.radiance_rms.max(f64::MIN_POSITIVE)
        );
    }
    if let Some(b) = &report.band_sweep {
        let _ = writeln!(
            s,
            "band count vs brute force ({} vertices, {}x{} map, {:.0} rays/vertex, SH noise floor {:.2e}):",
            b.vertices, b.env_width, b.env_height, b.brute_rays_per_vertex, b.noise_radiance_rms
        );
        for r in &b.records {
            let _ = writeln!(
                s,
                "  n = {:>2}: radiance RMS {:.3e}, max vertex {:.3e}",
                r.bands, r.radiance_rms, r.max_vertex
            );
        }
    }
    let _ = writeln!(
        s,
        "to reach 1% radiance RMS error (log-log interpolation between measured counts):"
    );
    for name in strategies(&report.records) {
        let slope = fit_slope(&report.records, &name).unwrap_or(f64::NAN);
        match samples_to_reach(&report.records, &name, 0.01) {
            Some(r) => {
                let _ = writeln!(
                    s,
                    "  {name:<20} {}{:>8.0} samples {:>9.3} s   (slope {slope:.2})",
                    if r.interpolated { " " } else { "≤" },
                    r.samples,
                    r.seconds
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "  {name:<20}  not reached              (slope {slope:.2})"
                );
            }
        }
    }
    s
}

/// Writes the report as pretty JSON to `path` (atomically).
///
/// # Errors
/// [`Error::Output`](crate::Error) when the file cannot be written.
pub fn write_json(report: &Report, path: &Path) -> Result<()> {
    let text = serde_json::to_string_pretty(report).map_err(|e| Error::Internal(e.to_string()))?;
    crate::fsutil::write_bytes_atomically(path, text.as_bytes())
}

// ---------------------------------------------------------------- band sweep

/// Largest sub-pixel grid side of the brute-force quadrature.
const MAX_SUBDIVISION: usize = 32;
/// A pixel is split until a visibility edge across it can change the result by about this
/// fraction of the total ∫L dω.
const EDGE_TOLERANCE: f64 = 1e-4;

fn band_sweep(
    scene: &Scene,
    env_map: &EnvMap,
    opts: &SweepOptions,
    transfer_samples: usize,
    seeds: [u64; 2],
) -> BandSweep {
    let started = Instant::now();
    let nb = opts.max_bands.max(1);
    let nc = sh::num_coeffs(nb);
    let map = downsample(env_map, opts.band_env_width.max(8));
    let env_sh = env::project(&map, nb, 0.0);
    let (positions, triangles) = transfer::world_mesh(scene);
    let normals = transfer::world_normals(scene);
    let starts = transfer::ray_starts(&positions, &normals, &triangles);
    let usable: Vec<usize> = (0..starts.len())
        .filter(|&g| starts[g].is_finite() && unit(normals[g]).is_some())
        .collect();
    let count = opts.band_vertices.clamp(1, usable.len().max(1));
    let picked: Vec<usize> = (0..count)
        .filter_map(|k| usable.get(k * usable.len() / count).copied())
        .collect();
    let mut mask = vec![false; starts.len()];
    for &g in &picked {
        mask[g] = true;
    }
    let bake = |seed: u64| {
        let o = TransferOptions {
            kind: TransferKind::Shadowed,
            bands: nb,
            samples: transfer_samples,
            seed,
            sampler: opts.reference.sampler,
            importance: opts.reference.importance,
            ..TransferOptions::default()
        };
        let t = transfer::bake_vertices(
            scene,
            &o,
            &|g| mask.get(g as usize).copied().unwrap_or(false),
            &|_| {},
        );
        gather(&t, &picked, nc)
    };
    let (g1, g2) = (bake(seeds[0]), bake(seeds[1]));
    let g: Vec<f64> = g1.iter().zip(&g2).map(|(a, b)| 0.5 * (a + b)).collect();

    let accel = Accel::build(&positions, &triangles);
    let table = PixelTable::new(&map);
    let brute: Vec<([f64; 3], u64)> = picked
        .par_iter()
        .map(|&g| {
            let n = unit(normals[g]).unwrap_or(DVec3::Y);
            let origin = accel.offset_origin(starts[g], n.as_vec3());
            brute_radiance(&accel, &map, &table, origin, n)
        })
        .collect();
    let exact: Vec<[f64; 3]> = brute.iter().map(|b| b.0).collect();
    let rays: u64 = brute.iter().map(|b| b.1).sum();
    let exact_rms = rms(&exact).max(f64::MIN_POSITIVE);
    let records = (1..=nb)
        .map(|n| {
            let k = n * n;
            let approx: Vec<[f64; 3]> = g
                .chunks_exact(nc)
                .map(|v| radiance_truncated(v, &env_sh, k))
                .collect();
            let (sum, max) = vertex_errors(&approx, &exact);
            BandRecord {
                bands: n,
                radiance_rms: (sum / approx.len().max(1) as f64).sqrt() / exact_rms,
                max_vertex: max / exact_rms,
            }
        })
        .collect();
    let noise = compare(&g1, &g2, nc, &env_sh, exact_rms).radiance_rms / 2.0;
    BandSweep {
        vertices: picked.len(),
        env_width: map.width,
        env_height: map.height,
        brute_rays_per_vertex: rays as f64 / picked.len().max(1) as f64,
        transfer_samples,
        noise_radiance_rms: noise,
        seconds: started.elapsed().as_secs_f64(),
        records,
    }
}

fn unit(n: Vec3) -> Option<DVec3> {
    let n = n.as_dvec3();
    let l2 = n.length_squared();
    (l2.is_finite() && l2 > 1e-24).then(|| n / l2.sqrt())
}

/// `map` box-filtered (solid-angle weighted) to at most `max_width` columns, keeping the aspect
/// ratio; returned unchanged when already that small.
#[must_use]
pub fn downsample(map: &EnvMap, max_width: usize) -> EnvMap {
    let (w, h) = (map.width, map.height);
    if w <= max_width || h == 0 {
        return map.clone();
    }
    let w2 = max_width;
    let h2 = (h * w2 / w).max(1);
    let mut sum = vec![[0.0_f64; 3]; w2 * h2];
    let mut weight = vec![0.0_f64; w2 * h2];
    for row in 0..h {
        let omega = env::row_solid_angle(row, w, h);
        let r2 = (row * h2 / h).min(h2 - 1);
        for col in 0..w {
            let c2 = (col * w2 / w).min(w2 - 1);
            let Some(px) = map.get(col, row) else {
                continue;
            };
            let k = r2 * w2 + c2;
            for c in 0..3 {
                sum[k][c] += omega * f64::from(px[c]);
            }
            weight[k] += omega;
        }
    }
    let data = sum
        .iter()
        .zip(&weight)
        .map(|(s, &wt)| {
            if wt > 0.0 {
                [(s[0] / wt) as f32, (s[1] / wt) as f32, (s[2] / wt) as f32]
            } else {
                [0.0; 3]
            }
        })
        .collect();
    EnvMap {
        width: w2,
        height: h2,
        data,
    }
}

/// Sub-pixel grid side of every pixel of the brute-force quadrature.
struct PixelTable {
    sub: Vec<u8>,
}

impl PixelTable {
    /// Side k of pixel p: ⌈w_p / (ε·Σw)⌉ clamped to 1…32, w_p = mean(L_p)·ΔΩ_p: a visibility
    /// edge crossing k of the k² sub-pixels misjudges at most ~w_p/k.
    fn new(map: &EnvMap) -> Self {
        let (w, h) = (map.width, map.height);
        let weight = |row: usize, px: [f32; 3]| {
            f64::from(px[0] + px[1] + px[2]) / 3.0 * env::row_solid_angle(row, w, h)
        };
        let mut total = 0.0;
        for row in 0..h {
            for col in 0..w {
                total += map.get(col, row).map_or(0.0, |px| weight(row, px));
            }
        }
        let mut sub = Vec::with_capacity(w * h);
        for row in 0..h {
            for col in 0..w {
                let wp = map.get(col, row).map_or(0.0, |px| weight(row, px));
                let k = if total > 0.0 {
                    (wp / (EDGE_TOLERANCE * total)).ceil()
                } else {
                    1.0
                };
                sub.push(k.clamp(1.0, MAX_SUBDIVISION as f64) as u8);
            }
        }
        PixelTable { sub }
    }
}

/// E = ∫ L(ω)·V(ω)·max(n·ω, 0)/π dω by sub-pixel quadrature of the piecewise-constant map: one
/// ray through the centre of each sub-pixel, weighted by its exact solid angle. Returns the RGB
/// radiance and the rays traced.
fn brute_radiance(
    accel: &Accel,
    map: &EnvMap,
    table: &PixelTable,
    origin: Vec3,
    n: DVec3,
) -> ([f64; 3], u64) {
    use std::f64::consts::{FRAC_1_PI, PI, TAU};
    let (w, h) = (map.width, map.height);
    let mut acc = [0.0_f64; 3];
    let mut rays = 0_u64;
    for row in 0..h {
        for col in 0..w {
            let (Some(px), Some(&k)) = (map.get(col, row), table.sub.get(row * w + col)) else {
                continue;
            };
            if px == [0.0; 3] {
                continue;
            }
            let k = usize::from(k);
            let kf = k as f64;
            for b in 0..k {
                // Sub-row b spans v from v0 (top) to v1; latitude λ = π(v − ½).
                let v0 = 1.0 - (row as f64 + b as f64 / kf) / h as f64;
                let v1 = 1.0 - (row as f64 + (b as f64 + 1.0) / kf) / h as f64;
                let d_omega =
                    TAU / (w as f64 * kf) * (((v0 - 0.5) * PI).sin() - ((v1 - 0.5) * PI).sin());
                let v = 0.5 * (v0 + v1);
                for a in 0..k {
                    let u = (col as f64 + (a as f64 + 0.5) / kf) / w as f64;
                    let dir = env::uv_to_dir(u, v);
                    let c = n.dot(dir);
                    if c <= 0.0 {
                        continue;
                    }
                    rays += 1;
                    if !accel.occluded(origin, dir.as_vec3(), f32::INFINITY) {
                        let f = c * FRAC_1_PI * d_omega;
                        for ch in 0..3 {
                            acc[ch] += f * f64::from(px[ch]);
                        }
                    }
                }
            }
        }
    }
    (acc, rays)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(strategy: &str, samples: usize, seconds: f64, err: f64) -> Record {
        Record {
            strategy: strategy.into(),
            sampler: String::new(),
            importance: String::new(),
            samples,
            seconds,
            repetitions: 1,
            rays: 0,
            clear_vertices: 0,
            coeff_rms: err,
            radiance_rms: err,
            max_vertex: err,
        }
    }

    #[test]
    fn slope_and_crossing_of_an_exact_power_law() {
        // err = 0.5·N^-0.5, time = 1e-3·N: 1% at N = 2500, t = 2.5 s.
        let rs: Vec<Record> = [16, 64, 256, 1024, 4096]
            .into_iter()
            .map(|n| rec("a", n, 1e-3 * n as f64, 0.5 / (n as f64).sqrt()))
            .collect();
        let slope = fit_slope(&rs, "a").unwrap_or(0.0);
        assert!((slope + 0.5).abs() < 1e-12, "{slope}");
        let r = samples_to_reach(&rs, "a", 0.01).expect("reached");
        assert!(r.interpolated);
        assert!((r.samples - 2500.0).abs() < 1e-6, "{r:?}");
        assert!((r.seconds - 2.5).abs() < 1e-9, "{r:?}");
        assert!(samples_to_reach(&rs, "a", 1e-4).is_none());
        let first = samples_to_reach(&rs, "a", 0.5).expect("first");
        assert!(!first.interpolated && first.samples == 16.0);
        assert!(fit_slope(&rs, "missing").is_none());
    }

    #[test]
    fn strategy_names_round_trip_and_cover_every_combination() {
        let all = Strategy::all();
        assert_eq!(all.len(), PointSet::ALL.len() * Importance::ALL.len());
        for s in all {
            assert_eq!(Strategy::from_name(&s.name()), Some(s));
        }
        assert_eq!(
            Strategy::from_name("sobol").map(|s| s.importance),
            Some(Importance::Cosine)
        );
        assert!(Strategy::from_name("nope+cosine").is_none());
    }

    #[test]
    fn downsample_preserves_the_integral_of_radiance() {
        // L = 1 + y (y = sin latitude): ∫ L dω = 4π; solid-angle weighting keeps it exactly
        // for any map that is constant along rows.
        let map = EnvMap::from_fn(64, 32, |d| [(1.0 + d.y) as f32, 1.0, 2.0]);
        let small = downsample(&map, 16);
        assert_eq!((small.width, small.height), (16, 8));
        let integral = |m: &EnvMap| {
            let mut s = 0.0;
            for row in 0..m.height {
                for col in 0..m.width {
                    s += f64::from(m.get(col, row).unwrap_or([0.0; 3])[0])
                        * env::row_solid_angle(row, m.width, m.height);
                }
            }
            s
        };
        let (a, b) = (integral(&map), integral(&small));
        assert!((a - b).abs() < 1e-5 * a, "{a} {b}");
    }

    #[test]
    fn brute_force_of_a_constant_sky_without_occluders_is_its_radiance() {
        // ∫ L·max(n·ω,0)/π dω = L for constant L (and no occluder: an empty BVH).
        let map = EnvMap::constant(64, 32, [2.0, 1.0, 0.5]);
        let table = PixelTable::new(&map);
        let accel = Accel::build(&[], &[]);
        for n in [DVec3::Y, DVec3::new(0.6, 0.0, 0.8), -DVec3::Z] {
            let (e, rays) = brute_radiance(&accel, &map, &table, Vec3::ZERO, n);
            assert!(rays > 0);
            for (got, want) in e.iter().zip([2.0, 1.0, 0.5]) {
                assert!((got - want).abs() < 2e-3 * want, "{n}: {e:?}");
            }
        }
    }
}
