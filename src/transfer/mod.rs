//! Per-vertex diffuse transfer vectors g_i = ∫ g(ω)·y_i(ω) dω (Sloan et al. 2002, eq. 7 and 8),
//! for ρ = 1 (the shader multiplies by the material's base colour). Parallel over vertices; each
//! vertex draws from its own RNG stream so results do not depend on threads.
//!
//! * Unshadowed: g(ω) = (1/π)·max(n·ω, 0), exact: g_lm = Â_l/π·y_lm(n)
//!   ([`sh::unshadowed_transfer`]); no rays.
//! * Shadowed: g(ω) = V(ω)·(1/π)·max(n·ω, 0), by Monte Carlo with cosine-weighted hemisphere
//!   directions (pdf cos θ/π), so the estimator is (1/N)·Σ_k V(ω_k)·y_i(ω_k). The N points on
//!   the unit square come from [`TransferOptions::sampler`] (by default a randomly shifted
//!   Fibonacci lattice, see [`DEFAULT_SAMPLER`]) before Malley's warp. Sums are kept in f64,
//!   stored as f32.
//!
//! * Interreflected: the shadowed transfer plus `bounces` diffuse interreflection bounces
//!   (Sloan et al. 2002 §5, Green 2003 "Spherical Harmonic Lighting: The Gritty Details" §
//!   "Diffuse Interreflected Transfer"): see [`bake_interreflected`] and the spec README,
//!   "Interreflected transfer", eq. (11)–(14).
//!
//! A vertex whose normal is zero or not finite gets an all-zero transfer (it cannot be lit);
//! so does a vertex with a non-finite position in the shadowed bake (visibility is undefined).

use crate::accel::Accel;
use crate::env::ShRgb;
use crate::math::sampling::{
    cosine_hemisphere, frame, to_world, uniform_hemisphere, FibonacciCosine,
};
use crate::math::sequence::{unit_square, PointSet, Rng};
use crate::math::sh::{self, Basis};
use crate::scene::Scene;
use glam::{DVec2, DVec3, Vec3};
use rayon::prelude::*;

/// Default rays per vertex of a shadowed bake. Measured on a half-occluded floor vertex next to
/// a sphere under a sky-like light (`tests/transfer.rs`, `noise_at_default_samples`), the
/// standard error of the shaded result with the default sampler ([`DEFAULT_SAMPLER`]) is 3.6%
/// of it at 64 rays, 1.05% at 512, 0.43% at 1024 (jittered stratification: 5.9%, 1.1%,
/// 0.71%); 512 keeps per-vertex noise near 0.5% of the unoccluded brightness, about one 8-bit
/// display step.
pub const DEFAULT_SAMPLES: usize = 512;

/// Vertices per parallel work item (and per `progress` call).
const CHUNK: usize = 64;

/// Which transfer to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransferKind {
    /// (1/π)·max(n·ω, 0), computed exactly from the clamped-cosine zonal harmonics.
    Unshadowed,
    /// V(ω)·(1/π)·max(n·ω, 0), V by occlusion rays against every triangle of the scene.
    Shadowed,
    /// Shadowed plus diffuse interreflections ([`bake_interreflected`]).
    Interreflected,
}

impl TransferKind {
    /// The name used on the command line and in the extension.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            TransferKind::Unshadowed => "unshadowed",
            TransferKind::Shadowed => "shadowed",
            TransferKind::Interreflected => "interreflected",
        }
    }
}

/// How the hemisphere directions of a vertex are distributed (`--importance`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Importance {
    /// pdf cos θ/π (Malley's method): the estimator is (1/N)·Σ V(ω_k)·y_i(ω_k).
    Cosine,
    /// pdf 1/(2π): the estimator is (1/N)·Σ 2·cos θ_k·V(ω_k)·y_i(ω_k).
    Uniform,
}

impl Importance {
    /// All variants, in a fixed order.
    pub const ALL: [Importance; 2] = [Importance::Cosine, Importance::Uniform];

    /// Lower-case name (for the command line and reports).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Importance::Cosine => "cosine",
            Importance::Uniform => "uniform",
        }
    }

    /// Inverse of [`Importance::name`].
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// Options of a transfer bake.
#[derive(Debug, Clone)]
pub struct TransferOptions {
    pub kind: TransferKind,
    pub bands: usize,
    /// Rays per vertex (shadowed, interreflected). 0 gives an all-zero transfer.
    pub samples: usize,
    pub seed: u64,
    /// The points on the unit square each vertex warps to its hemisphere (`--sampler`).
    pub sampler: PointSet,
    /// The hemisphere warp (`--importance`). Interreflected bakes always use
    /// [`Importance::Cosine`]: their bounce pass gives every stored hit the same weight 1/N.
    pub importance: Importance,
    /// Interreflected: most bounces added to the shadowed transfer (0 = shadowed only).
    pub bounces: usize,
    /// Interreflected: stop early after a bounce whose added radiance under a unit white
    /// environment is below this at every vertex and channel (eq. 14). 0 disables.
    pub tolerance: f64,
    /// Shadowed and interreflected: give a vertex whose upper hemisphere is free of scene
    /// geometry ([`Accel::hemisphere_clear`]) the exact unshadowed transfer and trace none of
    /// its rays. Changes nothing but speed: the exact value replaces an unbiased estimate of it.
    pub skip_clear: bool,
}

/// Default of [`TransferOptions::sampler`] and [`TransferOptions::importance`]: the measured
/// best at equal rays (`tests/stability.rs` `the_default_sampler_is_the_measured_best`, run
/// with `SHBAKE_MEASURE_FULL=1`). RMS shaded-radiance error under the default environment
/// (3 bands), % of the RMS radiance, against a 16384-ray reference whose own error (0.04%) is
/// removed in quadrature, at 64 / 256 / 1024 rays:
///
/// | sampler × importance | sample scene (1003 vertices) | Duck.glb (800 vertices) | score |
/// |---|---|---|---|
/// | uniform × cosine     | 14.97 / 7.42 / 3.69 | 15.78 / 7.65 / 3.91 | 8.33 |
/// | uniform × uniform    | 18.49 / 9.25 / 4.69 | 19.62 / 9.47 / 5.20 | 10.49 |
/// | stratified × cosine  | 5.15 / 1.70 / 0.585 | 5.18 / 1.48 / 0.504 | 1.80 |
/// | stratified × uniform | 6.10 / 1.90 / 0.595 | 5.84 / 1.72 / 0.598 | 2.04 |
/// | **fibonacci × cosine** | 3.30 / **0.952** / 0.305 | 2.95 / 0.899 / **0.273** | **1.03** |
/// | fibonacci × uniform  | 3.51 / 1.01 / **0.303** | 3.34 / 1.00 / 0.348 | 1.13 |
/// | sobol × cosine       | **3.01** / 1.00 / 0.330 | **2.89** / **0.867** / 0.315 | 1.05 |
/// | sobol × uniform      | 3.87 / 1.10 / 0.393 | 3.81 / 1.01 / 0.406 | 1.29 |
///
/// (score: geometric mean over the six columns of error ÷ the column's best.) Fibonacci ×
/// cosine and Sobol' × cosine are within 10% of each other everywhere and ≈ 2× better than
/// jittered stratification (the former default) at 1024 rays; Fibonacci wins at the counts
/// around the default 512 and works equally at any N, while Sobol' is best at 64 and is the
/// only progressive set (any 2^k prefix is a (0,k,2)-net: rays can be added later without
/// losing stratification; Fibonacci and stratified sets of N points are not prefixes of 2N).
pub const DEFAULT_SAMPLER: PointSet = PointSet::Fibonacci;
/// Default of [`TransferOptions::importance`] (see [`DEFAULT_SAMPLER`]): cosine beats uniform
/// hemisphere sampling for every point set.
pub const DEFAULT_IMPORTANCE: Importance = Importance::Cosine;

/// Default of [`TransferOptions::bounces`].
pub const DEFAULT_BOUNCES: usize = 3;
/// Default of [`TransferOptions::tolerance`]: a quarter of an 8-bit display step of a white
/// surface under a unit sky.
pub const DEFAULT_TOLERANCE: f64 = 1.0 / 1024.0;

/// Most rays per vertex a bake accepts (2^24: beyond it the f32 sums of a vertex lose the
/// last ray's contribution).
pub const MAX_SAMPLES: usize = 1 << 24;

/// Checks a band count: 1…[`sh::MAX_BANDS`].
///
/// # Errors
/// [`crate::Error::Usage`] naming the count.
pub fn check_bands(bands: usize) -> crate::Result<()> {
    if (1..=sh::MAX_BANDS).contains(&bands) {
        Ok(())
    } else {
        Err(crate::Error::Usage(format!(
            "--bands {bands}: must be between 1 and {}",
            sh::MAX_BANDS
        )))
    }
}

impl TransferOptions {
    /// Checks what [`bake`], [`bake_interreflected`] and [`adaptive::bake_adaptive`] require:
    /// bands within 1…[`sh::MAX_BANDS`] and a finite, non-negative bounce tolerance. Messages
    /// name the options by their command-line spelling, which is how users set them.
    ///
    /// # Errors
    /// [`crate::Error::Usage`] naming the option and its value.
    pub fn validate(&self) -> crate::Result<()> {
        check_bands(self.bands)?;
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(crate::Error::Usage(format!(
                "--bounce-tolerance {}: must be a finite number ≥ 0",
                self.tolerance
            )));
        }
        Ok(())
    }
}

impl Default for TransferOptions {
    fn default() -> Self {
        TransferOptions {
            kind: TransferKind::Shadowed,
            bands: 3,
            samples: DEFAULT_SAMPLES,
            seed: 0,
            sampler: DEFAULT_SAMPLER,
            importance: DEFAULT_IMPORTANCE,
            bounces: DEFAULT_BOUNCES,
            tolerance: DEFAULT_TOLERANCE,
            skip_clear: true,
        }
    }
}

/// Transfer of every placement: `coeffs[p]` holds `channels`·n² f32 per vertex of
/// `scene.placements[p]`, vertex-major. With `channels` = 3 a vertex's values are
/// coefficient-major RGB triples: value 3·i + c is coefficient i of channel c (R, G, B).
#[derive(Debug, Clone, PartialEq)]
pub struct Transfer {
    pub bands: usize,
    /// 1 (the same transfer for R, G and B) or 3 (coloured interreflections).
    pub channels: usize,
    pub coeffs: Vec<Vec<f32>>,
    /// Occlusion rays traced.
    pub rays: u64,
    /// Vertices that took the clear-hemisphere shortcut ([`TransferOptions::skip_clear`]).
    pub clear_vertices: u64,
    /// Interreflected bakes: what each bounce added and why the iteration stopped.
    pub interreflection: Option<Interreflection>,
}

/// Why the bounce iteration stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// `bounces` bounces were added.
    MaxBounces,
    /// The last bounce added less than `tolerance` (eq. 14) before `bounces` was reached.
    Tolerance,
}

/// Statistics of one bounce (bounce 0 = the shadowed transfer itself).
#[derive(Debug, Clone, PartialEq)]
pub struct BounceStats {
    /// Radiance this bounce adds under a unit white environment (√(4π)·g₀ of the bounce,
    /// eq. 14), averaged over vertices and channels.
    pub mean_added: f64,
    /// The same, largest over vertices and channels.
    pub max_added: f64,
    /// Wall time of the bounce (bounce 0: tracing every ray and storing hits).
    pub time: std::time::Duration,
}

/// What an interreflected bake did.
#[derive(Debug, Clone, PartialEq)]
pub struct Interreflection {
    /// `bounces[0]` is the shadowed (direct) term, `bounces[b]` bounce b.
    pub bounces: Vec<BounceStats>,
    pub stop: StopReason,
    /// Hits kept for the bounces (occluded rays whose hit surface can reflect).
    pub stored_hits: u64,
    /// Bytes of the hit store: [`HIT_BYTES`] per stored hit + 4 per vertex (+ 4 per chunk).
    pub hit_bytes: u64,
}

/// Bytes per stored hit: triangle (u32) and barycentrics (u, v) as u16 (2⁻¹⁶ resolution).
pub const HIT_BYTES: usize = std::mem::size_of::<StoredHit>();

/// The shader's math, radiance (albedo 1) of one vertex's transfer under `env`, rounded to f32
/// as a shader computes it: [`crate::shading::shade`] for `channels` (1 or 3) values per
/// coefficient.
#[must_use]
pub fn radiance_channels(transfer: &[f32], channels: usize, env: &ShRgb) -> [f32; 3] {
    crate::shading::shade(transfer, channels, &env.coeffs).map(|x| x as f32)
}

/// [`radiance_channels`] of a one-value-per-coefficient transfer.
#[must_use]
pub fn radiance(transfer: &[f32], env: &ShRgb) -> [f32; 3] {
    radiance_channels(transfer, 1, env)
}

/// The hemisphere rays of one vertex as the bake draws them: `sampler` points on the unit
/// square warped by `importance` (estimator weight 1 for cosine, 2·cos θ for uniform), from the
/// vertex's RNG. The default set (Fibonacci × cosine) goes through its prepared lattice
/// ([`FibonacciCosine`], the same rays without a sincos per ray). Holds only buffers: the
/// rays depend on the arguments alone. The bench traces exactly these rays.
#[derive(Debug, Default)]
pub struct VertexRays {
    points: Vec<DVec2>,
    fibonacci: Option<FibonacciCosine>,
}

impl VertexRays {
    /// Empty buffers.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends `samples` world directions, in the frame (t, b, n) whose pole is n, to `dirs`
    /// and their weights to `weights`, drawing from `rng`.
    #[allow(clippy::too_many_arguments)]
    pub fn generate(
        &mut self,
        sampler: PointSet,
        importance: Importance,
        samples: usize,
        rng: &mut Rng,
        (t, b, n): (DVec3, DVec3, DVec3),
        dirs: &mut Vec<Vec3>,
        weights: &mut Vec<f64>,
    ) {
        let start = dirs.len();
        if sampler == PointSet::Fibonacci && importance == Importance::Cosine {
            // unit_square's Fibonacci set draws only its shift.
            let fib = match &mut self.fibonacci {
                Some(f) if f.len() == samples => f,
                slot => slot.insert(FibonacciCosine::new(samples)),
            };
            fib.directions(rng.next_dvec2(), |local| {
                dirs.push(to_world(local, t, b, n).as_vec3());
            });
            weights.resize(weights.len() + dirs.len() - start, 1.0);
        } else {
            unit_square(sampler, samples, rng, &mut self.points);
            for &u in &self.points {
                let (local, w) = warp(importance, u);
                dirs.push(to_world(local, t, b, n).as_vec3());
                weights.push(w);
            }
        }
    }
}

/// Per-thread scratch: SH values of one direction and the running sums (n² each).
struct Scratch {
    /// Buffers of the current vertex's ray generation.
    rays: VertexRays,
    /// The current vertex's ray directions, their estimator weights and occlusion answers.
    dirs: Vec<Vec3>,
    weights: Vec<f64>,
    blocked: Vec<bool>,
    y: Vec<f32>,
    acc: Vec<f64>,
}

impl Scratch {
    /// Scratch for `samples` rays and `nc` coefficients.
    fn new(samples: usize, nc: usize) -> Self {
        Scratch {
            rays: VertexRays::new(),
            dirs: Vec::with_capacity(samples),
            weights: Vec::with_capacity(samples),
            blocked: Vec::with_capacity(samples),
            y: vec![0.0; nc],
            acc: vec![0.0; nc],
        }
    }
}

/// The unit normal used for vertex `n`, or `None` when it is zero or not finite.
fn unit_normal(n: Vec3) -> Option<DVec3> {
    let n = n.as_dvec3();
    let len2 = n.length_squared();
    (len2.is_finite() && len2 > 1e-24).then(|| n / len2.sqrt())
}

/// Writes the exact unshadowed transfer of unit normal `n` into `out` (n² values), through the
/// f64 scratch `acc`.
fn write_unshadowed(basis: &Basis, n: DVec3, acc: &mut [f64], out: &mut [f32]) {
    sh::unshadowed_transfer(basis, n, acc);
    for (o, g) in out.iter_mut().zip(acc.iter()) {
        *o = *g as f32;
    }
}

/// The hemisphere warp of `importance` for a point `u` of the unit square: the local direction
/// (z along the normal) and its estimator weight w — 1 for cosine-weighted directions (pdf
/// cos θ/π), 2·cos θ for uniform ones (pdf 1/(2π)), so that (1/N)·Σ w·V·y estimates eq. 8.
#[inline]
fn warp(importance: Importance, u: DVec2) -> (DVec3, f64) {
    match importance {
        Importance::Cosine => (cosine_hemisphere(u), 1.0),
        Importance::Uniform => {
            let d = uniform_hemisphere(u);
            (d, 2.0 * d.z)
        }
    }
}

/// Adds w_k·y(dir_k) into `acc` for every ray k that is not `blocked`, in ray order (`y` is
/// n² scratch for the basis values).
fn accumulate(
    basis: &Basis,
    dirs: &[Vec3],
    weights: &[f64],
    blocked: &[bool],
    y: &mut [f32],
    acc: &mut [f64],
) {
    for ((dir, w), blocked) in dirs.iter().zip(weights).zip(blocked) {
        if !blocked {
            basis.eval_f32(*dir, y);
            for (a, y) in acc.iter_mut().zip(y.iter()) {
                *a += w * f64::from(*y);
            }
        }
    }
}

/// The per-placement arrays of a scene-wide result: `all` holds `stride` values per vertex,
/// placements one after another (as [`world_mesh`] concatenates them).
fn split_by_placement(scene: &Scene, all: &[f32], stride: usize) -> Vec<Vec<f32>> {
    let mut rest = all;
    scene
        .placements
        .iter()
        .map(|pl| {
            let (mine, tail) = rest.split_at((pl.positions.len() * stride).min(rest.len()));
            rest = tail;
            mine.to_vec()
        })
        .collect()
}

/// Writes one vertex's transfer into `out` (n² values) and returns the rays traced and whether
/// it took the clear-hemisphere shortcut.
#[allow(clippy::too_many_arguments)]
fn vertex_transfer(
    accel: Option<&Accel>,
    basis: &Basis,
    opts: &TransferOptions,
    global_index: u64,
    p: Vec3,
    n: Vec3,
    s: &mut Scratch,
    out: &mut [f32],
) -> (u64, bool) {
    let Some(accel) = accel else {
        out.fill(0.0);
        if let Some(n) = unit_normal(n) {
            write_unshadowed(basis, n, &mut s.acc, out);
        }
        return (0, false);
    };
    if opts.skip_clear && opts.samples > 0 && adaptive::clear_transfer(accel, basis, p, n, s, out) {
        return (0, true);
    }
    let rays = sample_visibility_bundle(
        accel,
        basis,
        opts,
        global_index,
        p,
        n,
        s,
        out,
        |origin, dirs, blocked| accel.occluded_bundle(origin, dirs, f32::INFINITY, blocked),
    );
    (rays, false)
}

/// The Monte Carlo estimate of eq. 8 shared by the shadowed and the interreflected bakes:
/// vertex `global_index`'s rays from its ray start `p` (`opts.sampler` points warped by
/// `opts.importance`), summing w(ω)·y(ω) over the rays for which `blocked(origin, dir)` is
/// false, divided by N; w = 1 for cosine-weighted directions, 2·cos θ for uniform ones. Writes
/// n² values into `out` (zeros for an unusable normal or position) and returns the rays traced.
/// `blocked` is called once per ray, in sample order.
#[allow(clippy::too_many_arguments)]
fn sample_visibility(
    accel: &Accel,
    basis: &Basis,
    opts: &TransferOptions,
    global_index: u64,
    p: Vec3,
    n: Vec3,
    s: &mut Scratch,
    out: &mut [f32],
    mut blocked: impl FnMut(Vec3, Vec3) -> bool,
) -> u64 {
    sample_visibility_bundle(
        accel,
        basis,
        opts,
        global_index,
        p,
        n,
        s,
        out,
        |origin, dirs, answers| {
            for (a, d) in answers.iter_mut().zip(dirs) {
                *a = blocked(origin, *d);
            }
        },
    )
}

/// [`sample_visibility`] with the vertex's rays answered all at once: the directions are
/// generated first, `blocked_all(origin, dirs, answers)` sets `answers[k]` for `dirs[k]` (e.g.
/// [`Accel::occluded_bundle`]), then the unblocked rays are summed in sample order, so the
/// result is bit-identical to answering ray by ray with the same answers.
#[allow(clippy::too_many_arguments)]
fn sample_visibility_bundle(
    accel: &Accel,
    basis: &Basis,
    opts: &TransferOptions,
    global_index: u64,
    p: Vec3,
    n: Vec3,
    s: &mut Scratch,
    out: &mut [f32],
    blocked_all: impl FnOnce(Vec3, &[Vec3], &mut [bool]),
) -> u64 {
    out.fill(0.0);
    let Some(n) = unit_normal(n) else {
        return 0;
    };
    if !p.is_finite() || opts.samples == 0 {
        return 0;
    }
    let (t, b, n) = frame(n);
    let origin = accel.offset_origin(p, n.as_vec3());
    let mut rng = Rng::for_element(opts.seed, global_index);
    s.dirs.clear();
    s.weights.clear();
    s.rays.generate(
        opts.sampler,
        opts.importance,
        opts.samples,
        &mut rng,
        (t, b, n),
        &mut s.dirs,
        &mut s.weights,
    );
    s.blocked.clear();
    s.blocked.resize(s.dirs.len(), false);
    blocked_all(origin, &s.dirs, &mut s.blocked);
    s.acc.fill(0.0);
    accumulate(basis, &s.dirs, &s.weights, &s.blocked, &mut s.y, &mut s.acc);
    let inv = 1.0 / opts.samples as f64;
    for (o, a) in out.iter_mut().zip(&s.acc) {
        *o = (a * inv) as f32;
    }
    opts.samples as u64
}

/// Computes the transfer of every vertex of `scene`. `progress` is called with the number of
/// vertices just finished (from any thread).
///
/// Vertex v of placement p uses the RNG stream `Rng::for_element(seed, g)` with g its global
/// index (vertices of earlier placements first), so results are bit-identical at any thread
/// count. Triangle indices out of range are ignored by the ray tracer.
///
/// # Panics
/// If `opts.bands` is 0 or above [`sh::MAX_BANDS`]: call [`TransferOptions::validate`] first
/// ([`crate::bake::bake`] does).
///
/// `TransferKind::Interreflected` is [`bake_interreflected`] with albedo 1 everywhere and every
/// material single-sided (use that function to pass the materials' albedo).
pub fn bake(scene: &Scene, opts: &TransferOptions, progress: &(dyn Fn(usize) + Sync)) -> Transfer {
    if opts.kind == TransferKind::Interreflected {
        return bake_interreflected(scene, None, opts, progress);
    }
    bake_vertices(scene, opts, &|_| true, progress)
}

/// [`bake`] of unshadowed or shadowed transfer for only the vertices whose global index g
/// satisfies `select(g)`; the others are left all-zero and trace no rays. A selected vertex gets
/// exactly the values of the full bake (its RNG stream depends only on seed and g), which is what
/// sharded bakes ([`crate::shard`]) rely on. Interreflected transfer couples all vertices and is
/// computed in full, ignoring `select`.
pub fn bake_vertices(
    scene: &Scene,
    opts: &TransferOptions,
    select: &(dyn Fn(u64) -> bool + Sync),
    progress: &(dyn Fn(usize) + Sync),
) -> Transfer {
    let basis = Basis::new(opts.bands);
    let nc = basis.len();
    let (accel, starts, normals) = match opts.kind {
        TransferKind::Unshadowed => {
            let (positions, _) = world_mesh(scene);
            (None, positions, world_normals(scene))
        }
        TransferKind::Shadowed => {
            let rays = scene.vertex_count() as u64 * opts.samples as u64;
            let RayVertices {
                normals,
                starts,
                accel,
                ..
            } = RayVertices::of(scene, rays, select);
            (Some(accel), starts, normals)
        }
        TransferKind::Interreflected => return bake_interreflected(scene, None, opts, progress),
    };

    // One parallel pass over every vertex of the scene (not placement by placement), so many
    // small placements still keep every thread busy; vertex g is the same work at any split.
    let mut all = vec![0.0_f32; starts.len() * nc];
    let (rays, clear_vertices) = all
        .par_chunks_mut(CHUNK * nc)
        .enumerate()
        .map_init(
            || Scratch::new(opts.samples, nc),
            |s, (ci, chunk)| {
                let (mut chunk_rays, mut chunk_clear) = (0, 0);
                for (k, o) in chunk.chunks_exact_mut(nc).enumerate() {
                    let g = ci * CHUNK + k;
                    if select(g as u64) {
                        let (p, n) = (starts[g], normals[g]);
                        let (r, clear) =
                            vertex_transfer(accel.as_ref(), &basis, opts, g as u64, p, n, s, o);
                        chunk_rays += r;
                        chunk_clear += u64::from(clear);
                    }
                }
                progress(chunk.len() / nc);
                (chunk_rays, chunk_clear)
            },
        )
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    let coeffs = split_by_placement(scene, &all, nc);
    Transfer {
        bands: opts.bands,
        channels: 1,
        coeffs,
        rays,
        clear_vertices,
        interreflection: None,
    }
}

/// Every vertex of a scene as the ray tracer sees it: the world mesh ([`world_mesh`] order), the
/// vertex normals ([`world_normals`]), the BVH over the mesh, and where each vertex's rays start:
/// [`ray_starts`], then moved out of other geometry for a vertex buried in it ([`buried`]). What
/// every ray-traced estimate (shadowed, adaptive, interreflected, disc light, ground truth, the
/// accuracy sweep) starts from, so that they agree on each vertex's rays.
pub(crate) struct RayVertices {
    pub(crate) positions: Vec<Vec3>,
    pub(crate) triangles: Vec<[u32; 3]>,
    pub(crate) normals: Vec<Vec3>,
    pub(crate) starts: Vec<Vec3>,
    /// [`Accel::build_for`] of the mesh: the one ray tracer of the caller and of the rule.
    pub(crate) accel: Accel,
    /// What the buried-vertex rule found among the selected vertices.
    pub(crate) buried: buried::Census,
}

impl RayVertices {
    /// The ray vertices of `scene` for a caller that traces about `rays` rays
    /// ([`Accel::build_for`]; `u64::MAX` when unknown) from the vertices whose global index
    /// satisfies `select`. Only those are tested by the buried-vertex rule; the others keep
    /// their [`ray_starts`]. A selected vertex's start depends only on the scene, never on
    /// `select`, `rays` or the thread count.
    pub(crate) fn of(scene: &Scene, rays: u64, select: &(dyn Fn(u64) -> bool + Sync)) -> Self {
        Self::with_reach(scene, rays, select, buried::REACH)
    }

    /// [`RayVertices::of`] with the rule's probe reach `reach_rel` (relative to the scene
    /// extent), for the measurement of [`buried::census`].
    pub(crate) fn with_reach(
        scene: &Scene,
        rays: u64,
        select: &(dyn Fn(u64) -> bool + Sync),
        reach_rel: f32,
    ) -> Self {
        let (positions, triangles) = world_mesh(scene);
        let normals = world_normals(scene);
        let mut starts = ray_starts(&positions, &normals, &triangles);
        let accel = Accel::build_for(&positions, &triangles, rays);
        let buried = buried::relocate(
            &accel,
            &positions,
            &normals,
            &triangles,
            &mut starts,
            select,
            reach_rel,
        );
        RayVertices {
            positions,
            triangles,
            normals,
            starts,
            accel,
            buried,
        }
    }
}

/// Fraction of the way from a vertex toward the mean centroid of its triangles by which its rays
/// start (see [`ray_starts`]).
const CREASE_NUDGE: f32 = 1e-3;

/// |cos| between a face normal and a vertex normal below which [`ray_starts`] ignores the face
/// (within ~0.6° of edge-on).
pub(crate) const EDGE_ON_COS: f32 = 0.01;

/// Where each vertex's rays start before the normal offset. With d the vector from the vertex p
/// to the mean centroid of the triangles that use it and n the unit vertex normal,
///
/// p' = p + ε·(d − (d·n)·n + |d·n|·n),  ε = [`CREASE_NUDGE`]:
///
/// the tangential part of d, and its normal part always on the front side.
///
/// Offsetting along the normal alone is not enough at concave creases: a vertex on the edge
/// between a floor and a wall that are separate faces lies in the wall's plane, so rays toward
/// the wall start on it and escape (half the rays on an edge, 3/4 in a corner — light leaks).
/// The tangential move carries the start into the vertex's own triangles, strictly in front of
/// every neighbouring face, changing the sampled point by 0.1% of the local triangle size.
/// The normal part matters on curved meshes: a convex fan's centroids lie under the tangent
/// plane, so moving toward them would sink the start under the surface (regression: a torus
/// shadowed itself); mirrored to the front, it keeps the start above the tangent plane and so
/// above every facet of a convex fan, and a concave fan's centroids (a coarse cavity) already
/// lie in front (regression: a pure tangent move left the facets and leaked light into a closed
/// cavity). Triangles seen edge-on from the vertex normal (|cos| ≤ [`EDGE_ON_COS`]) do not
/// count. Vertices with no usable normal or no other triangle keep their position.
pub(crate) fn ray_starts(
    positions: &[Vec3],
    normals: &[Vec3],
    triangles: &[[u32; 3]],
) -> Vec<Vec3> {
    let mut sum = vec![Vec3::ZERO; positions.len()];
    let mut count = vec![0_u32; positions.len()];
    for t in triangles {
        let (Some(&a), Some(&b), Some(&c)) = (
            positions.get(t[0] as usize),
            positions.get(t[1] as usize),
            positions.get(t[2] as usize),
        ) else {
            continue;
        };
        let centroid = (a + b + c) / 3.0;
        let face = (b - a).cross(c - a).normalize_or_zero();
        if !centroid.is_finite() || face == Vec3::ZERO {
            continue;
        }
        for &v in t {
            // A facet seen edge-on from the vertex normal is not the surface the vertex shades
            // (either winding counts: normals and winding disagree in some assets).
            let n = normals.get(v as usize).and_then(|&n| unit_normal(n));
            if n.is_some_and(|n| face.dot(n.as_vec3()).abs() > EDGE_ON_COS) {
                sum[v as usize] += centroid;
                count[v as usize] += 1;
            }
        }
    }
    positions
        .iter()
        .enumerate()
        .map(|(v, &p)| {
            let n = normals.get(v).and_then(|&n| unit_normal(n));
            let (Some(n), k @ 1..) = (n, count[v]) else {
                return p;
            };
            let n = n.as_vec3();
            let d = sum[v] / k as f32 - p;
            let dn = d.dot(n);
            let q = p + CREASE_NUDGE * (d - dn * n + dn.abs() * n);
            if q.is_finite() {
                q
            } else {
                p
            }
        })
        .collect()
}

/// Every placement's vertex normals concatenated like [`world_mesh`]'s positions (zero where a
/// placement has fewer normals than positions).
pub(crate) fn world_normals(scene: &Scene) -> Vec<Vec3> {
    scene
        .placements
        .iter()
        .flat_map(|pl| {
            (0..pl.positions.len()).map(|v| pl.normals.get(v).copied().unwrap_or(Vec3::ZERO))
        })
        .collect()
}

/// Every placement's positions and triangles concatenated (vertices of earlier placements first);
/// out-of-range indices become `u32::MAX`, which the ray tracer ignores.
pub(crate) fn world_mesh(scene: &Scene) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for pl in &scene.placements {
        let base = positions.len() as u32;
        positions.extend_from_slice(&pl.positions);
        triangles.extend(pl.triangles.iter().map(|t| {
            t.map(|i| {
                if (i as usize) < pl.positions.len() {
                    base + i
                } else {
                    u32::MAX
                }
            })
        }));
    }
    (positions, triangles)
}

pub mod adaptive;
mod bounce;
pub mod buried;
pub mod sun;
pub mod truth;
use bounce::StoredHit;
pub use bounce::{bake_interreflected, Surfaces};

#[cfg(test)]
mod tests {
    use super::*;

    /// The bake's bundle path (directions first, [`Accel::occluded_bundle`], then the sum) gives
    /// bit for bit the per-ray path (one [`Accel::occluded`] call per direction, summed as it
    /// goes), for every sampler and importance.
    #[test]
    fn bundle_path_is_bit_identical_to_per_ray_path() {
        let m = crate::samples::torus_knot(2_000);
        let tris: Vec<[u32; 3]> = m
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        let accel = Accel::build(&m.positions, &tris);
        let basis = Basis::new(3);
        let nc = basis.len();
        let (mut a, mut b) = (vec![0.0_f32; nc], vec![0.0_f32; nc]);
        let mut s = Scratch::new(64, nc);
        let (mut blocked, mut total) = (0_u64, 0_u64);
        for sampler in [PointSet::Stratified, PointSet::Sobol, PointSet::Uniform] {
            for importance in Importance::ALL {
                let opts = TransferOptions {
                    samples: 37,
                    sampler,
                    importance,
                    // Compare the tracers themselves, not the clear-hemisphere shortcut.
                    skip_clear: false,
                    ..TransferOptions::default()
                };
                for v in (0..m.positions.len()).step_by(7) {
                    let (p, n) = (m.positions[v], m.normals[v]);
                    let ra = sample_visibility(
                        &accel,
                        &basis,
                        &opts,
                        v as u64,
                        p,
                        n,
                        &mut s,
                        &mut a,
                        |o, d| {
                            let hit = accel.occluded(o, d, f32::INFINITY);
                            blocked += u64::from(hit);
                            total += 1;
                            hit
                        },
                    );
                    let rb = vertex_transfer(
                        Some(&accel),
                        &basis,
                        &opts,
                        v as u64,
                        p,
                        n,
                        &mut s,
                        &mut b,
                    );
                    assert_eq!((ra, false), rb);
                    let (ba, bb): (Vec<u32>, Vec<u32>) = a
                        .iter()
                        .zip(&b)
                        .map(|(x, y)| (x.to_bits(), y.to_bits()))
                        .unzip();
                    assert_eq!(ba, bb, "vertex {v} {sampler:?} {importance:?}");
                }
            }
        }
        // The mesh shadows itself, so both answers occur.
        assert!(
            blocked > total / 20 && blocked < total * 19 / 20,
            "{blocked}/{total}"
        );
    }
}
