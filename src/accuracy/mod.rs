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
//!
//! **Against the ground truth.** On the same vertices, E_n with L_i projected from the
//! full-resolution map is also compared with the ground truth S of
//! [`crate::transfer::truth`] (the lighting itself: ∫ L·V·cos/π dω over the full map by
//! multiple importance sampling, [`SweepOptions::truth_samples`] directions per technique), as
//! [`crate::shading::ErrorSum::relative_rms`]: √(Σ_{v,c} (E_n − S)² / Σ_{v,c} S²). The truth's
//! own noise, √(Σ σ² / Σ S²), is reported beside it ([`TruthInfo::noise`]).
//!
//! **With lights.** The same comparison with the map's small bright sources taken out as
//! `bake --lights auto` takes them ([`crate::env::lights::extract`] of the unrotated map, at
//! most [`SweepOptions::lights`]): E_n = Σ_{i<n²} L'_i·g_i + Σ_j E_j·t_j
//! ([`crate::shading::shade_lit`]), L' the residual projected from the full-resolution map,
//! t_j the shadowed disc transfer of light j ([`crate::transfer::sun::bake`],
//! [`SweepOptions::light_samples`] rays). The truth is the same one, over the full map: lights
//! plus residual are the map pixel for pixel, so any difference is the bake's error.
//! A map without such a source has no light, and the two curves coincide.
//!
//! The truth is linear in the map, so it splits as the map does: S = S_x + (S − S_x), S_x the
//! truth of the lights' excess alone (the map minus the residual; one more truth, same
//! directions per technique). The error of each term against its part, as a share of the
//! whole, √(Σ (E·t − S_x)² / Σ S²) ([`LightsInfo::light_rms`]) and √(Σ (E'_n − (S − S_x))² /
//! Σ S²) ([`BandRecord::residual_rms`], E'_n the residual's SH product), says which one a
//! remaining error comes from.
//!
//! **The default bake.** Both comparisons once more for the transfer `shbake bake` writes by
//! default ([`crate::transfer::DEFAULT_SAMPLES`] rays of [`crate::transfer::DEFAULT_SAMPLER`]
//! with cosine importance, one seed, [`SweepOptions::bands`] bands): the curves above use the
//! two-seed reference transfer, so they hold truncation error only; this one adds the bake's
//! own Monte Carlo noise ([`BakeCheck`]).

use crate::env::{EnvMap, ShRgb};
use crate::error::{Error, Result};
use crate::math::sequence::PointSet;
use crate::math::sh;
use crate::scene::Scene;
use crate::transfer::{self, Importance, Transfer, TransferKind, TransferOptions};
use serde::{Deserialize, Serialize};
use std::time::Instant;

mod bands;
mod table;

pub use bands::downsample;
pub use table::{fit_slope, read_json, samples_to_reach, strategies, table, write_json, Reach};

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
    /// Directions per technique and vertex of the band sweep's ground truth
    /// ([`crate::transfer::truth`], on the full-resolution map); 0 skips it.
    pub truth_samples: usize,
    /// Lights taken out of the map for the curve with lights (as `bake --lights N`; the
    /// default is `--lights auto`'s [`crate::env::lights::AUTO_MAX`]); 0 skips that curve. Only
    /// with the ground truth.
    pub lights: usize,
    /// Rays per vertex and light of the lights' disc transfer (`bake --light-samples`).
    pub light_samples: usize,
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
            truth_samples: crate::transfer::truth::DEFAULT_TRUTH_SAMPLES,
            lights: crate::env::lights::AUTO_MAX,
            light_samples: crate::bake::DEFAULT_LIGHT_SAMPLES,
        }
    }
}

/// The three error measures of one bake (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Errors {
    pub coeff_rms: f64,
    /// Relative to the RMS reference radiance.
    pub radiance_rms: f64,
    /// Relative to the RMS reference radiance.
    pub max_vertex: f64,
}

/// One measured bake.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BandRecord {
    pub bands: usize,
    /// RMS over the band-sweep vertices of |E_n − E_brute|, relative to the RMS of E_brute.
    pub radiance_rms: f64,
    /// Largest vertex error, relative to the RMS of E_brute.
    pub max_vertex: f64,
    /// [`crate::shading::ErrorSum::relative_rms`] of E_n (the environment projected from the
    /// full-resolution map) against the ground truth S on the same vertices; `None` when the
    /// truth was skipped (and in reports written before it existed).
    #[serde(default)]
    pub truth_rms: Option<f64>,
    /// The same with the lights taken out (module docs, "With lights"): the residual's E_n
    /// plus Σ_j E_j·t_j against the same truth; `None` when that curve was skipped.
    #[serde(default)]
    pub lit_truth_rms: Option<f64>,
    /// The residual's SH term alone against its part of the truth, S − S_x, as a share of the
    /// whole truth (module docs); `None` without lights.
    #[serde(default)]
    pub residual_rms: Option<f64>,
}

/// One light of the curve with lights, as [`crate::env::lights::extract`] found it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LightInfo {
    /// Unit direction towards the light, glTF axes.
    pub direction: [f64; 3],
    /// Radians.
    pub angular_radius: f64,
    /// Linear RGB, in the units of the map.
    pub irradiance: [f64; 3],
    /// Share of the map's power.
    pub share: f64,
}

/// The lights of the curve with lights and the cost of their transfer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LightsInfo {
    /// Strongest first; empty when the map has no such source (then the curves coincide).
    pub lights: Vec<LightInfo>,
    /// Rays per vertex and light.
    pub samples: usize,
    /// The lights' term Σ_j E_j·t_j alone against the truth of their excess S_x, as a share of
    /// the whole truth (module docs); `None` when no light was found.
    #[serde(default)]
    pub light_rms: Option<f64>,
    /// Wall time of the extraction, the residual's projection, the lights' transfer and the
    /// truth of their excess.
    pub seconds: f64,
}

/// The default bake's error against the ground truth (module docs, "The default bake").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BakeCheck {
    pub bands: usize,
    /// [`crate::transfer::DEFAULT_SAMPLES`].
    pub samples: usize,
    /// [`Strategy::name`] of the bake's default sampler and importance.
    pub strategy: String,
    /// Σ L_i·g_i of the whole map's projection against the truth.
    pub truth_rms: f64,
    /// With the lights taken out (`None` when the curve with lights was skipped).
    pub lit_truth_rms: Option<f64>,
}

/// The band sweep's ground truth (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthInfo {
    /// Directions per technique and vertex (MIS of the map's distribution and the cosine).
    pub samples: usize,
    /// The full map it integrates.
    pub env_width: usize,
    pub env_height: usize,
    /// The truth's own relative RMS noise, √(Σσ²/ΣS²): the floor of `truth_rms`.
    pub noise: f64,
    pub rays: u64,
    pub seconds: f64,
}

/// Error against band count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// The ground truth the records' `truth_rms` compare with (`None` when skipped).
    #[serde(default)]
    pub truth: Option<TruthInfo>,
    /// The lights of the records' `lit_truth_rms` (`None` when that curve was skipped).
    #[serde(default)]
    pub lights: Option<LightsInfo>,
    /// The default bake against the same truth (`None` without the truth).
    #[serde(default)]
    pub bake: Option<BakeCheck>,
}

/// Everything [`sweep`] measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    let plan = Plan::new(scene, opts);
    let reference = Reference::bake(scene, opts, &plan, env_sh)?;
    let records = measure(scene, opts, &plan, &reference, env_sh);
    let band_sweep = (opts.max_bands > 0).then(|| {
        bands::band_sweep(
            scene,
            env_map,
            opts,
            plan.reference_samples,
            reference.seeds,
        )
    });
    Ok(Report {
        asset: String::new(),
        environment: String::new(),
        vertices: plan.vertices,
        measured_vertices: plan.selected.len(),
        triangles: plan.triangles,
        bands: opts.bands,
        threads: rayon::current_num_threads(),
        reference_radiance_rms: reference.radiance_rms,
        reference: reference.info(opts, &plan),
        records,
        band_sweep,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// What a sweep measures: the sample ladder, the reference's sample count and the measured
/// vertices (every `stride`-th global vertex).
struct Plan {
    /// The sample counts, sorted, without repeats.
    samples: Vec<usize>,
    reference_samples: usize,
    /// Coefficients per vertex, n².
    nc: usize,
    vertices: usize,
    triangles: usize,
    stride: usize,
    /// The global indices of the measured vertices.
    selected: Vec<usize>,
}

impl Plan {
    fn new(scene: &Scene, opts: &SweepOptions) -> Self {
        let mut samples = opts.samples.clone();
        samples.sort_unstable();
        samples.dedup();
        let largest = samples.last().copied().unwrap_or(1);
        let reference_samples = if opts.reference_samples == 0 {
            largest.saturating_mul(4)
        } else {
            opts.reference_samples
        };
        let vertices: usize = scene.placements.iter().map(|p| p.positions.len()).sum();
        let triangles: usize = scene.placements.iter().map(|p| p.triangles.len()).sum();
        let stride = if opts.max_vertices == 0 {
            1
        } else {
            vertices.div_ceil(opts.max_vertices).max(1)
        };
        Plan {
            samples,
            reference_samples,
            nc: sh::num_coeffs(opts.bands),
            vertices,
            triangles,
            stride,
            selected: (0..vertices).step_by(stride).collect(),
        }
    }

    /// Whether global vertex `g` is measured.
    fn selects(&self, g: u64) -> bool {
        g as usize % self.stride == 0
    }

    /// A bake of the measured vertices only, with options `o`.
    fn bake(&self, scene: &Scene, o: &TransferOptions) -> Transfer {
        transfer::bake_vertices(scene, o, &|g| self.selects(g), &|_| {})
    }
}

/// The options of a shadowed bake of `bands` bands with strategy `s`.
fn shadowed(bands: usize, s: Strategy, samples: usize, seed: u64) -> TransferOptions {
    TransferOptions {
        kind: TransferKind::Shadowed,
        bands,
        samples,
        seed,
        sampler: s.sampler,
        importance: s.importance,
        ..TransferOptions::default()
    }
}

/// The reference ĝ: the mean of two independent bakes, its shaded radiance's RMS and the
/// error estimated from its halves, ‖r₁ − r₂‖/2.
struct Reference {
    coeffs: Vec<f64>,
    radiance_rms: f64,
    error: Errors,
    seeds: [u64; 2],
    seconds: f64,
}

impl Reference {
    /// # Errors
    /// [`Error::Usage`] when the reference radiance is zero (relative errors undefined).
    fn bake(scene: &Scene, opts: &SweepOptions, plan: &Plan, env_sh: &ShRgb) -> Result<Self> {
        let seeds = [opts.seed + 1000, opts.seed + 2000];
        let t0 = Instant::now();
        let half = |seed| {
            let o = shadowed(opts.bands, opts.reference, plan.reference_samples, seed);
            gather(&plan.bake(scene, &o), &plan.selected, plan.nc)
        };
        let (r1, r2) = (half(seeds[0]), half(seeds[1]));
        let seconds = t0.elapsed().as_secs_f64();
        let coeffs: Vec<f64> = r1.iter().zip(&r2).map(|(a, b)| 0.5 * (a + b)).collect();
        let radiance_rms = rms(&radiance_all(&coeffs, plan.nc, env_sh));
        if !(radiance_rms > 0.0 && radiance_rms.is_finite()) {
            return Err(Error::Usage(
                "accuracy: the reference radiance is zero under this environment; relative \
                 errors are undefined"
                    .into(),
            ));
        }
        let half = compare(&r1, &r2, plan.nc, env_sh, radiance_rms);
        Ok(Reference {
            coeffs,
            radiance_rms,
            error: Errors {
                coeff_rms: half.coeff_rms / 2.0,
                radiance_rms: half.radiance_rms / 2.0,
                max_vertex: half.max_vertex / 2.0,
            },
            seeds,
            seconds,
        })
    }

    fn info(&self, opts: &SweepOptions, plan: &Plan) -> ReferenceInfo {
        ReferenceInfo {
            strategy: opts.reference.name(),
            samples: plan.reference_samples,
            seeds: self.seeds,
            seconds: self.seconds,
            error: self.error,
        }
    }
}

/// One timed bake and its errors against the reference for every strategy and sample count.
fn measure(
    scene: &Scene,
    opts: &SweepOptions,
    plan: &Plan,
    reference: &Reference,
    env_sh: &ShRgb,
) -> Vec<Record> {
    let mut records = Vec::new();
    for &s in &opts.strategies {
        for &n in &plan.samples {
            let o = shadowed(opts.bands, s, n, opts.seed);
            let (t, seconds, repetitions) = timed(opts, || plan.bake(scene, &o));
            let g = gather(&t, &plan.selected, plan.nc);
            let e = compare(
                &g,
                &reference.coeffs,
                plan.nc,
                env_sh,
                reference.radiance_rms,
            );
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
    records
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

/// Σ_{i<k} L_ic·g_i ([`crate::shading::shade`] of the first k coefficients).
fn radiance_truncated(g: &[f64], env: &ShRgb, k: usize) -> [f64; 3] {
    crate::shading::shade(&g[..k.min(g.len())], 1, &env.coeffs)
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
