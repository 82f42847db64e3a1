//! Adaptive sample counts (`--samples auto`): per vertex, trace rounds of rays until the
//! estimated standard error of the *shaded* result S = Σ_i L_i·g_i falls below the tolerance.
//!
//! Points: one progressive Owen-scrambled Sobol' sequence per vertex ([`OwenSobol`], Burley
//! 2020), drawn from `Rng::for_element(seed, g)` exactly like a fixed `--sampler sobol` bake, so
//! a vertex that stops at N rays holds exactly that bake's N-ray value. Round k traces points
//! up to N_k = N_0·2^k; every such prefix is a (0, log₂N_k, 2)-net.
//!
//! Error estimate (randomized QMC by batch means): the prefix of N = R·m points is cut into R
//! aligned blocks of m points, each itself a scrambled net and an unbiased estimate S_b. Then
//!
//!   se = R^(−1/6) · √( Σ_b (S_b − S̄)² / (R·(R − 1)) )     ([`BLOCK_SE_EXPONENT`]).
//!
//! Independent replicas (R separately scrambled sequences, L'Ecuyer & Lemieux 2002) were tried
//! first: averaging R independent nets of N/R points is ~1.4× noisier than one net of N, so at
//! equal error they cost about twice the rays (measured on the sample scene). Blocks of one net
//! are negatively correlated, so their spread over-estimates the error of the whole prefix
//! (conservative); the R^(−1/6) factor removes part of that (see the constant).
//!
//! Stopping rule: the tolerance T is a relative RMS error of the shaded radiance over the
//! asset, √(Σ_v err_v² / Σ_v S_v²). A vertex stops when se ≤ T·S_rms for every environment and
//! channel, S_rms the asset's RMS shaded radiance estimated by a pilot pass (16 rays per
//! vertex, the first net of its own sequence, counted in the rays); then Σ_v se_v² ≤ T²·Σ_v S_v².
//! Or when the next round would exceed `max_samples`. The brief's per-vertex relative rule
//! (se ≤ T·max(|S_v|, floor)) is kept as [`AdaptiveOptions::per_vertex_relative`]: it spends
//! ~3× the rays on dark vertices for the same asset error (tests/adaptive.rs numbers).
//! Vertices whose hemisphere is clear ([`Accel::hemisphere_clear`]) get the exact unshadowed
//! transfer and trace no rays, not even pilot rays.
//!
//! Determinism: the pilot sum is serial in vertex order, and each vertex's decisions depend
//! only on its own rays and that sum, so results are bit-identical at any thread count.

use super::{
    accumulate, split_by_placement, unit_normal, warp, write_unshadowed, RayVertices, Scratch,
    Transfer, TransferOptions, CHUNK,
};
use crate::accel::Accel;
use crate::env::ShRgb;
use crate::math::sampling::{frame, to_world};
use crate::math::sequence::{OwenSobol, Rng};
use crate::math::sh::Basis;
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;

/// Default `--min-samples`.
pub const DEFAULT_MIN_SAMPLES: usize = 64;
/// Default `--max-samples`.
pub const DEFAULT_MAX_SAMPLES: usize = 4096;
/// Default number of blocks R the standard error is estimated from.
pub const DEFAULT_REPLICAS: usize = 4;
/// Absolute floor of the stopping threshold, as a fraction of the environment's mean radiance:
/// a vertex darker than this is judged against this instead of its own radiance.
pub const DARK_FLOOR: f64 = 0.05;
/// Factor on the block-means standard error: the R blocks together are one (0, k+2, 2)-net,
/// whose error is below that of R independent nets (the blocks are negatively correlated), so
/// the spread of block means over-estimates it. For integrands with discontinuities along
/// curves (visibility) the RMSE of scrambled nets decays at least like N^(−2/3) in 2-D (He &
/// Wang 2015, "On the convergence rate of randomized quasi-Monte Carlo for discontinuous
/// functions", d = 2), against N^(−1/2) for independent blocks, hence the factor R^(−1/6).
/// Measured on the sample scene, the corrected estimate is still conservative (tests/adaptive.rs).
pub const BLOCK_SE_EXPONENT: f64 = -1.0 / 6.0;

/// Options of `--samples auto`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveOptions {
    /// Rays per vertex of the first round (rounded up to R·2^k).
    pub min_samples: usize,
    /// Most rays per vertex (rounds stop before exceeding it, but never below the first round).
    pub max_samples: usize,
    /// Relative standard error of the shaded radiance to reach (`--tolerance`).
    pub tolerance: f64,
    /// Blocks R (even, ≥ 2) of the batch-means error estimate.
    pub replicas: usize,
    /// Stop each vertex at se ≤ max(T·|S̄_v|, T·f·L̄) (relative to the vertex, [`DARK_FLOOR`])
    /// instead of the default se ≤ T·S_rms (S_rms the asset's RMS shaded radiance). Kept for
    /// comparison: it spends rays on dark vertices that barely move the asset's error.
    pub per_vertex_relative: bool,
}

impl Default for AdaptiveOptions {
    fn default() -> Self {
        AdaptiveOptions {
            min_samples: DEFAULT_MIN_SAMPLES,
            max_samples: DEFAULT_MAX_SAMPLES,
            tolerance: 0.01,
            replicas: DEFAULT_REPLICAS,
            per_vertex_relative: false,
        }
    }
}

impl AdaptiveOptions {
    /// (points per replica in the first round, most points per replica), both powers of two.
    fn rounds(&self) -> (usize, usize) {
        let r = self.replicas.max(2);
        let first = self.min_samples.div_ceil(r).max(1).next_power_of_two();
        let most = (self.max_samples / r).max(1);
        // Largest power of two not above `most`, but at least the first round.
        let most = (1usize << most.ilog2()).max(first);
        (first, most)
    }
}

/// What an adaptive bake did: the transfer, and the rays of every vertex (0 for clear or
/// unusable vertices), scene-global vertex order.
#[derive(Debug, Clone)]
pub struct AdaptiveBake {
    pub transfer: Transfer,
    pub samples: Vec<u32>,
    /// Vertices that reached `max_samples` before the tolerance.
    pub unconverged: u64,
    /// Rays of the pilot pass (included in `transfer.rays`, not in `samples`).
    pub pilot_rays: u64,
}

/// If `p` (a ray start) with normal `n` has a clear hemisphere, writes the exact unshadowed
/// transfer into `out` and returns true; otherwise leaves `out` untouched and returns false.
pub(super) fn clear_transfer(
    accel: &Accel,
    basis: &Basis,
    p: Vec3,
    n: Vec3,
    s: &mut Scratch,
    out: &mut [f32],
) -> bool {
    let Some(unit) = unit_normal(n) else {
        return false;
    };
    if !accel.hemisphere_clear(p, unit.as_vec3()) {
        return false;
    }
    write_unshadowed(basis, unit, &mut s.acc, out);
    true
}

/// Per-thread scratch of the adaptive loop: R·n² running sums, n² SH values, shaded values.
struct AdaptiveScratch {
    base: Scratch,
    /// R blocks of n² sums.
    sums: Vec<f64>,
    /// R shaded values.
    shaded: Vec<f64>,
}

/// Shaded value Σ_i L_i,c·sums_i / m of one replica's sums.
#[inline]
fn shade(sums: &[f64], env: &ShRgb, c: usize, inv_m: f64) -> f64 {
    crate::shading::shade_channel(sums, &env.coeffs, c) * inv_m
}

/// The stopping test: true when every environment e and channel c has se ≤ thr[3e + c], or, in
/// per-vertex relative mode, se ≤ max(T·|S̄|, thr[3e + c]).
fn converged(
    sums: &[f64],
    nc: usize,
    m: usize,
    envs: &[ShRgb],
    a: &AdaptiveOptions,
    thr: &[f64],
    shaded: &mut [f64],
) -> bool {
    let r = sums.len() / nc;
    let inv_m = 1.0 / m as f64;
    for (e, env) in envs.iter().enumerate() {
        for c in 0..3 {
            for (k, sr) in shaded.iter_mut().enumerate().take(r) {
                *sr = shade(&sums[k * nc..(k + 1) * nc], env, c, inv_m);
            }
            let s = &shaded[..r];
            let mean = s.iter().sum::<f64>() / r as f64;
            let var = s.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>();
            let se = (var / (r * (r - 1)) as f64).sqrt() * (r as f64).powf(BLOCK_SE_EXPONENT);
            let floor = thr.get(3 * e + c).copied().unwrap_or(0.0);
            let limit = if a.per_vertex_relative {
                (a.tolerance * mean.abs()).max(floor)
            } else {
                floor
            };
            if se > limit {
                return false;
            }
        }
    }
    true
}

/// y_0^0 = 1/(2√π).
fn sh_y00() -> f64 {
    0.5 / std::f64::consts::PI.sqrt()
}

/// Points of the pilot pass per vertex (a (0, 4, 2)-net).
const PILOT_POINTS: usize = 16;

/// One vertex of [`bake_adaptive`]: writes n² values into `out`, returns (rays, clear,
/// stopped at the maximum without converging). With `pilot`, traces only the first
/// [`PILOT_POINTS`] points and writes their estimate.
#[allow(clippy::too_many_arguments)]
fn vertex(
    accel: &Accel,
    basis: &Basis,
    opts: &TransferOptions,
    a: &AdaptiveOptions,
    envs: &[ShRgb],
    thr: &[f64],
    g: u64,
    p: Vec3,
    n: Vec3,
    s: &mut AdaptiveScratch,
    out: &mut [f32],
    pilot: bool,
) -> (u64, bool, bool) {
    out.fill(0.0);
    let Some(unit) = unit_normal(n) else {
        return (0, false, false);
    };
    if !p.is_finite() {
        return (0, false, false);
    }
    if opts.skip_clear && clear_transfer(accel, basis, p, n, &mut s.base, out) {
        return (0, true, false);
    }
    let nc = basis.len();
    let r = s.shaded.len();
    let (mut m, most) = a.rounds();
    let (t, b, nn) = frame(unit);
    let origin = accel.offset_origin(p, nn.as_vec3());
    // The same stream as a fixed `--sampler sobol` bake: a vertex that stops at N rays has
    // exactly the value of that bake with N samples.
    let sobol = OwenSobol::new(&mut Rng::for_element(opts.seed, g));
    // Points [from, to) traced as one bundle (the fixed bake's path; answers are bit-identical
    // to single rays) and summed in point order into `acc`.
    let trace = |from: usize, to: usize, acc: &mut [f64], base: &mut Scratch| {
        base.dirs.clear();
        base.weights.clear();
        for i in from..to {
            let (local, w) = warp(opts.importance, sobol.point(i as u32));
            base.dirs.push(to_world(local, t, b, nn).as_vec3());
            base.weights.push(w);
        }
        base.blocked.clear();
        base.blocked.resize(base.dirs.len(), false);
        accel.occluded_bundle(origin, &base.dirs, f32::INFINITY, &mut base.blocked);
        acc.fill(0.0);
        accumulate(
            basis,
            &base.dirs,
            &base.weights,
            &base.blocked,
            &mut base.y,
            acc,
        );
    };
    if pilot {
        trace(0, PILOT_POINTS, &mut s.sums[..nc], &mut s.base);
        let inv = 1.0 / PILOT_POINTS as f64;
        for (o, x) in out.iter_mut().zip(&s.sums[..nc]) {
            *o = (x * inv) as f32;
        }
        return (PILOT_POINTS as u64, false, false);
    }
    // Round 0: R blocks of m points; block k = points [k·m, (k+1)·m).
    for k in 0..r {
        trace(
            k * m,
            (k + 1) * m,
            &mut s.sums[k * nc..(k + 1) * nc],
            &mut s.base,
        );
    }
    let unconverged = loop {
        if converged(&s.sums, nc, m, envs, a, thr, &mut s.shaded) {
            break false;
        }
        if 2 * m > most {
            break true;
        }
        // Doubling: new block k < R/2 is old blocks 2k and 2k+1; blocks R/2.. are new points.
        for k in 0..r / 2 {
            for i in 0..nc {
                s.sums[k * nc + i] = s.sums[2 * k * nc + i] + s.sums[(2 * k + 1) * nc + i];
            }
        }
        for k in r / 2..r {
            let (from, to) = (k * 2 * m, (k + 1) * 2 * m);
            trace(from, to, &mut s.sums[k * nc..(k + 1) * nc], &mut s.base);
        }
        m *= 2;
    };
    let inv = 1.0 / (r * m) as f64;
    for (i, o) in out.iter_mut().enumerate() {
        let sum: f64 = (0..r).map(|k| s.sums[k * nc + i]).sum();
        *o = (sum * inv) as f32;
    }
    ((r * m) as u64, false, unconverged)
}

/// Shadowed transfer of every vertex of `scene` with per-vertex adaptive sample counts (module
/// docs). `envs` are the environments the result will be shaded with, projected to at least
/// `opts.bands` bands (fewer coefficients simply truncate the shaded sum). `opts.samples` and
/// `opts.sampler` are ignored (the rays are always progressive Owen-scrambled Sobol').
///
/// # Panics
/// If `opts.bands` is 0 or above [`crate::math::sh::MAX_BANDS`]: call
/// [`TransferOptions::validate`] first ([`crate::bake::bake`] does).
pub fn bake_adaptive(
    scene: &Scene,
    opts: &TransferOptions,
    a: &AdaptiveOptions,
    envs: &[ShRgb],
    progress: &(dyn Fn(usize) + Sync),
) -> AdaptiveBake {
    let basis = Basis::new(opts.bands);
    let nc = basis.len();
    let RayVertices {
        normals,
        starts,
        accel,
        ..
    } = RayVertices::of(scene, u64::MAX, &|_| true);
    // An even block count ≥ 2 (blocks merge pairwise when a round doubles the points).
    let r = a.replicas.max(2).div_ceil(2) * 2;
    let nv = starts.len();
    let pilot = std::cell::Cell::new(0_u64);
    let mut all = vec![0.0_f32; nv * nc];
    let mut samples = vec![0_u32; nv];
    let pass = |all: &mut [f32],
                samples: &mut [u32],
                thr: &[f64],
                pilot: bool,
                progress: &(dyn Fn(usize) + Sync)| {
        all.par_chunks_mut(CHUNK * nc)
            .zip(samples.par_chunks_mut(CHUNK))
            .enumerate()
            .map_init(
                || AdaptiveScratch {
                    base: Scratch::new(0, nc),
                    sums: vec![0.0; r * nc],
                    shaded: vec![0.0; r],
                },
                |s, (ci, (chunk, counts))| {
                    let (mut chunk_rays, mut chunk_clear, mut chunk_unconverged) = (0, 0, 0);
                    for (k, (o, count)) in chunk
                        .chunks_exact_mut(nc)
                        .zip(counts.iter_mut())
                        .enumerate()
                    {
                        let g = ci * CHUNK + k;
                        let (rays, clear, unconverged) = vertex(
                            &accel, &basis, opts, a, envs, thr, g as u64, starts[g], normals[g], s,
                            o, pilot,
                        );
                        *count = u32::try_from(rays).unwrap_or(u32::MAX);
                        chunk_rays += rays;
                        chunk_clear += u64::from(clear);
                        chunk_unconverged += u64::from(unconverged);
                    }
                    progress(counts.len());
                    (chunk_rays, chunk_clear, chunk_unconverged)
                },
            )
            .reduce(|| (0, 0, 0), |x, y| (x.0 + y.0, x.1 + y.1, x.2 + y.2))
    };
    let thr = if a.per_vertex_relative {
        // The brief's rule: relative to the vertex, floored at a fraction of the mean radiance.
        envs.iter()
            .flat_map(|e| {
                (0..3).map(move |c| {
                    let mean = e.coeffs.first().map_or(0.0, |l| l[c]) * sh_y00();
                    a.tolerance * DARK_FLOOR * mean.abs()
                })
            })
            .collect::<Vec<f64>>()
    } else {
        // Pilot: the first round of replica 0 at every vertex estimates the asset's RMS shaded
        // radiance per environment and channel (summed serially: deterministic).
        let (pilot_rays, _, _) = pass(&mut all, &mut samples, &[], true, &|_| {});
        let mut sq = vec![0.0_f64; 3 * envs.len()];
        let mut gd = vec![0.0_f64; nc];
        for g in all.chunks_exact(nc) {
            for (d, x) in gd.iter_mut().zip(g) {
                *d = f64::from(*x);
            }
            for (e, env) in envs.iter().enumerate() {
                for c in 0..3 {
                    let v = shade(&gd, env, c, 1.0);
                    sq[3 * e + c] += v * v;
                }
            }
        }
        pilot.set(pilot_rays);
        sq.iter()
            .map(|s| a.tolerance * (s / nv.max(1) as f64).sqrt())
            .collect()
    };
    let (rays, clear_vertices, unconverged) = pass(&mut all, &mut samples, &thr, false, progress);
    let rays = rays + pilot.get();
    let coeffs = split_by_placement(scene, &all, nc);
    AdaptiveBake {
        transfer: Transfer {
            bands: opts.bands,
            channels: 1,
            coeffs,
            rays,
            clear_vertices,
            interreflection: None,
        },
        samples,
        unconverged,
        pilot_rays: pilot.get(),
    }
}

/// Summary of rays per vertex: min / median / mean / max and a histogram over power-of-two
/// buckets (bucket b counts vertices with b/2 < samples ≤ b; bucket 0 the vertices with none).
#[derive(Debug, Clone, PartialEq)]
pub struct SampleStats {
    pub vertices: u64,
    pub min: u64,
    pub median: u64,
    pub mean: f64,
    pub max: u64,
    /// (bucket upper bound, vertices), increasing bucket.
    pub histogram: Vec<(u64, u64)>,
}

impl SampleStats {
    /// Statistics of per-vertex ray counts (median: the lower middle value).
    #[must_use]
    pub fn from_counts(counts: &[u32]) -> Self {
        let mut sorted: Vec<u64> = counts.iter().map(|&c| u64::from(c)).collect();
        sorted.sort_unstable();
        let n = sorted.len();
        let mut histogram: Vec<(u64, u64)> = Vec::new();
        for &c in &sorted {
            let bucket = if c == 0 { 0 } else { c.next_power_of_two() };
            match histogram.last_mut() {
                Some((b, k)) if *b == bucket => *k += 1,
                _ => histogram.push((bucket, 1)),
            }
        }
        SampleStats {
            vertices: n as u64,
            min: sorted.first().copied().unwrap_or(0),
            median: if n == 0 { 0 } else { sorted[(n - 1) / 2] },
            mean: if n == 0 {
                0.0
            } else {
                sorted.iter().sum::<u64>() as f64 / n as f64
            },
            max: sorted.last().copied().unwrap_or(0),
            histogram,
        }
    }

    /// Statistics of a fixed-count bake: `traced` vertices with `samples` rays, the rest none.
    #[must_use]
    pub fn fixed(vertices: u64, traced: u64, samples: u64) -> Self {
        let traced = traced.min(vertices);
        let idle = vertices - traced;
        let mut histogram = Vec::new();
        if idle > 0 {
            histogram.push((0, idle));
        }
        if traced > 0 {
            histogram.push((samples.next_power_of_two(), traced));
        }
        let pick = |k: u64| if k < idle { 0 } else { samples };
        SampleStats {
            vertices,
            min: if vertices == 0 { 0 } else { pick(0) },
            median: if vertices == 0 {
                0
            } else {
                pick((vertices - 1) / 2)
            },
            mean: if vertices == 0 {
                0.0
            } else {
                (traced * samples) as f64 / vertices as f64
            },
            max: if traced > 0 { samples } else { 0 },
            histogram,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_are_powers_of_two_within_bounds() {
        let a = AdaptiveOptions::default();
        assert_eq!(a.rounds(), (16, 1024));
        let b = AdaptiveOptions {
            min_samples: 100,
            max_samples: 50,
            ..a
        };
        // The first round is never cut below min_samples / R rounded up.
        assert_eq!(b.rounds(), (32, 32));
    }

    #[test]
    fn stats_from_counts() {
        let s = SampleStats::from_counts(&[0, 64, 64, 128, 512, 0, 100]);
        assert_eq!((s.min, s.median, s.max), (0, 64, 512));
        assert!((s.mean - 868.0 / 7.0).abs() < 1e-12);
        assert_eq!(s.histogram, vec![(0, 2), (64, 2), (128, 2), (512, 1)]);
        let f = SampleStats::fixed(10, 4, 512);
        assert_eq!((f.min, f.median, f.max), (0, 0, 512));
        assert_eq!(f.histogram, vec![(0, 6), (512, 4)]);
        assert_eq!(f, {
            let mut c = vec![0_u32; 6];
            c.extend([512; 4]);
            SampleStats::from_counts(&c)
        });
    }
}
