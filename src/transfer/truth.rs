//! The ground truth the SH product approximates: per vertex, the shaded radiance (albedo 1)
//!
//! S(v) = ∫ L(ω)·V(ω)·max(n·ω, 0)/π dω
//!
//! under the full-resolution, piecewise-constant environment map (the same function of the map
//! that [`crate::env::project`] integrates), with no SH anywhere. Estimated by Monte Carlo with
//! two techniques combined by multiple importance sampling (Veach 1997, ch. 9; Veach & Guibas
//! 1995): directions drawn from the map's luminance × pixel solid angle
//! ([`EnvSampler`]: a sun converges) and cosine-weighted hemisphere directions (pdf cos θ/π: a
//! dim overcast sky converges), M of each. With f = L·V·cos⁺/π,
//!
//! F = (1/M)·Σ_k [ w_e(ω_k)·f(ω_k)/p_e(ω_k) + w_c(ω'_k)·f(ω'_k)/p_c(ω'_k) ],
//!
//! balance heuristic w_a = p_a/(p_e + p_c) or power heuristic (β = 2) w_a = p_a²/(p_e² + p_c²)
//! (Veach 1997, eq. 9.13 and 9.15). Every direction f ≠ 0 can take has p_c > 0, so F is unbiased
//! for either weight. The pairs X_k (one direction of each technique) are independent, so
//! the standard error of F is the sample standard deviation of X over √M, per channel.
//!
//! Visibility is the transfer's: the rays of vertex g leave from [`Accel::offset_origin`] of its
//! ray start ([`RayVertices`], which moves the start of a vertex buried in other geometry,
//! [`super::buried`]) and are answered by [`Accel::occluded_bundle`], as in the
//! shadowed bake, so the truth and the SH transfer see the same occluders from the same points.
//! Each vertex draws from its own stream (seeded by the truth's seed and the vertex's global
//! index, never by thread): the result is bit-identical at any thread count.

use super::{unit_normal, RayVertices, Transfer};
use crate::accel::Accel;
use crate::env::sampling::EnvSampler;
use crate::env::{EnvMap, ShRgb};
use crate::error::{Error, Result};
use crate::math::sampling::{cosine_hemisphere, frame, to_world};
use crate::math::sequence::{mix64, Rng};
use crate::scene::Scene;
use crate::shading::{shade, ErrorSum};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use std::f64::consts::FRAC_1_PI;

/// Default directions per technique and vertex ([`TruthOptions::samples`]; up to 2× as many
/// rays). On the sample scene (`samples/scene.gltf`, the 96 vertices of `shbake accuracy`'s band
/// sweep) the truth's own relative RMS noise is 0.43% under the default sky and 0.51% under
/// `royal_esplanade_1k.hdr`, for 1.5–1.8 s on 2 cores (docs/accuracy.md); 4096 doubles the
/// noise (0.85%), which would be a visible share of a soft map's 2% error at 8 bands.
pub const DEFAULT_TRUTH_SAMPLES: usize = 16384;

/// Mixed into the seed so that a truth and a transfer bake with the same seed draw unrelated
/// streams (correlated noise would hide error).
const STREAM: u64 = 0x7472_7574_685f_6d69;

/// How the two techniques' estimates are weighted (Veach 1997, §9.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Heuristic {
    /// w_a = p_a / Σ p.
    Balance,
    /// w_a = p_a² / Σ p² (β = 2): closer to the better technique where one dominates.
    Power,
}

impl Heuristic {
    /// The weight of technique a with density `pa` against the other's `pb`.
    #[inline]
    fn weight(self, pa: f64, pb: f64) -> f64 {
        match self {
            Heuristic::Balance => pa / (pa + pb),
            Heuristic::Power => (pa * pa) / (pa * pa + pb * pb),
        }
    }
}

/// Options of [`ground_truth`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TruthOptions {
    /// Directions per technique and vertex, M (0 gives zeros with zero error).
    pub samples: usize,
    pub seed: u64,
    pub heuristic: Heuristic,
}

impl Default for TruthOptions {
    fn default() -> Self {
        TruthOptions {
            samples: DEFAULT_TRUTH_SAMPLES,
            seed: 0,
            heuristic: Heuristic::Balance,
        }
    }
}

/// One vertex's truth.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VertexTruth {
    /// The estimate of S, RGB.
    pub radiance: [f64; 3],
    /// Its standard error, RGB.
    pub std_error: [f64; 3],
}

/// The truth of a list of vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// Global vertex indices (placements concatenated, as in [`super::bake`]), in the order
    /// asked for.
    pub vertices: Vec<usize>,
    /// `values[k]` is the truth of `vertices[k]`.
    pub values: Vec<VertexTruth>,
    /// Directions per technique and vertex.
    pub samples: usize,
    /// Occlusion rays traced (directions below the horizon are not traced).
    pub rays: u64,
}

/// The error of a shaded result against the truth, over its vertices and channels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthError {
    /// √(Σ (S − r)² / Σ S²) ([`ErrorSum::relative_rms`] with the truth as reference).
    pub relative_rms: f64,
    /// The truth's own noise on the same scale, √(Σ σ² / Σ S²): the floor of what
    /// `relative_rms` can resolve.
    pub noise: f64,
    pub vertices: usize,
}

impl TruthError {
    /// `relative_rms` with the truth's noise taken out in quadrature (an independent error adds
    /// its square): √(max(rel² − noise², 0)).
    #[must_use]
    pub fn corrected(&self) -> f64 {
        (self.relative_rms.powi(2) - self.noise.powi(2))
            .max(0.0)
            .sqrt()
    }
}

impl Truth {
    /// The error of `shaded[k]`, a result for `self.vertices[k]`, against the truth.
    ///
    /// # Errors
    /// [`Error::Internal`] when the lengths differ.
    pub fn error_of(&self, shaded: &[[f64; 3]]) -> Result<TruthError> {
        if shaded.len() != self.values.len() {
            return Err(Error::Internal(format!(
                "truth of {} vertices compared with {} results",
                self.values.len(),
                shaded.len()
            )));
        }
        let mut sum = ErrorSum::default();
        let mut noise2 = 0.0;
        for (t, r) in self.values.iter().zip(shaded) {
            sum.push_f64(t.radiance, *r);
            noise2 += t.std_error.iter().map(|s| s * s).sum::<f64>();
        }
        let noise = if sum.reference2 > 0.0 {
            (noise2 / sum.reference2).sqrt()
        } else {
            0.0
        };
        Ok(TruthError {
            relative_rms: sum.relative_rms(),
            noise,
            vertices: shaded.len(),
        })
    }

    /// The error of the SH product Σ_{i<n²} L_i·g_i ([`shade`]) of `transfer`, truncated to
    /// `bands` bands, under `env`, against the truth: what `--bands auto`, `--samples auto` and
    /// `--tolerance` would compare with their tolerance to judge against the lighting itself.
    ///
    /// # Errors
    /// [`Error::Internal`] when a vertex of the truth is not in the transfer or `bands`
    /// exceeds the transfer's or the environment's.
    pub fn error_of_transfer(
        &self,
        transfer: &Transfer,
        env: &ShRgb,
        bands: usize,
    ) -> Result<TruthError> {
        if bands == 0 || bands > transfer.bands || bands > env.bands {
            return Err(Error::Internal(format!(
                "truth error at {bands} bands of a {}-band transfer under a {}-band environment",
                transfer.bands, env.bands
            )));
        }
        let per = transfer.channels * transfer.bands * transfer.bands;
        let used = transfer.channels * bands * bands;
        let mut offsets = Vec::with_capacity(transfer.coeffs.len());
        let mut start = 0;
        for c in &transfer.coeffs {
            offsets.push(start);
            start += c.len() / per.max(1);
        }
        let shaded = self
            .vertices
            .iter()
            .map(|&g| {
                let p = offsets.partition_point(|&o| o <= g).saturating_sub(1);
                let local = g - offsets.get(p).copied().unwrap_or(0);
                transfer
                    .coeffs
                    .get(p)
                    .and_then(|c| c.get(local * per..local * per + used))
                    .map(|v| shade(v, transfer.channels, &env.coeffs))
                    .ok_or_else(|| Error::Internal(format!("vertex {g} is not in the transfer")))
            })
            .collect::<Result<Vec<_>>>()?;
        self.error_of(&shaded)
    }
}

/// Per-thread buffers of one vertex's estimate.
#[derive(Default)]
struct Scratch {
    dirs: Vec<Vec3>,
    blocked: Vec<bool>,
    /// The contribution of each traced direction and the pair it belongs to.
    traced: Vec<(usize, [f64; 3])>,
    pairs: Vec<[f64; 3]>,
}

/// The ground truth of the global vertices `vertices` of `scene` under `map`: see the module
/// docs. A vertex whose normal is unusable or whose position is not finite gets zeros with zero
/// error, as the transfer gives it.
///
/// # Errors
/// [`Error::Usage`] for an empty or malformed map or a vertex index beyond the scene's.
pub fn ground_truth(
    scene: &Scene,
    map: &EnvMap,
    vertices: &[usize],
    opts: &TruthOptions,
) -> Result<Truth> {
    if map.width == 0 || map.height == 0 || map.data.len() != map.width * map.height {
        return Err(Error::Usage(format!(
            "ground truth: the environment map ({}×{}, {} pixels) is empty or malformed",
            map.width,
            map.height,
            map.data.len()
        )));
    }
    let nv = scene.vertex_count();
    if let Some(&g) = vertices.iter().find(|&&g| g >= nv) {
        return Err(Error::Usage(format!(
            "ground truth: vertex {g} beyond the scene's {nv} vertices"
        )));
    }
    // The shadowed bake's ray starts and ray tracer (`bake_vertices`), for these vertices.
    let mut chosen = vec![false; nv];
    for &g in vertices {
        chosen[g] = true;
    }
    let rays = vertices.len() as u64 * 2 * opts.samples as u64;
    let RayVertices {
        normals,
        starts,
        accel,
        ..
    } = RayVertices::of(scene, rays, &|g| chosen[g as usize]);
    let sampler = EnvSampler::new(map);
    let results: Vec<(VertexTruth, u64)> = vertices
        .par_iter()
        .map_init(Scratch::default, |s, &g| {
            let (Some(n), p) = (unit_normal(normals[g]), starts[g]) else {
                return (VertexTruth::default(), 0);
            };
            if !p.is_finite() || opts.samples == 0 {
                return (VertexTruth::default(), 0);
            }
            let origin = accel.offset_origin(p, n.as_vec3());
            let mut rng = Rng::for_element(mix64(opts.seed ^ STREAM), g as u64);
            vertex_truth(&accel, &sampler, opts, origin, n, &mut rng, s)
        })
        .collect();
    let rays = results.iter().map(|r| r.1).sum();
    Ok(Truth {
        vertices: vertices.to_vec(),
        values: results.into_iter().map(|r| r.0).collect(),
        samples: opts.samples,
        rays,
    })
}

/// One vertex's MIS estimate and its standard error (module docs), from ray origin `origin`
/// with unit normal `n`; returns the rays traced.
fn vertex_truth(
    accel: &Accel,
    sampler: &EnvSampler,
    opts: &TruthOptions,
    origin: Vec3,
    n: DVec3,
    rng: &mut Rng,
    s: &mut Scratch,
) -> (VertexTruth, u64) {
    let m = opts.samples;
    let (t, b, n) = frame(n);
    s.dirs.clear();
    s.traced.clear();
    for k in 0..m {
        // Technique e: the map's distribution. f/p_e·w_e = L·cos/π·w_e/p_e.
        let e = sampler.sample(rng.next_dvec2());
        let cos = e.dir.dot(n);
        if cos > 0.0 && e.pdf > 0.0 {
            let pc = cos * FRAC_1_PI;
            let f = cos * FRAC_1_PI * opts.heuristic.weight(e.pdf, pc) / e.pdf;
            s.traced.push((k, sampler.radiance(e.pixel).map(|l| l * f)));
            s.dirs.push(e.dir.as_vec3());
        }
        // Technique c: cosine-weighted. f/p_c·w_c = L·w_c.
        let local = cosine_hemisphere(rng.next_dvec2());
        if local.z > 0.0 {
            let dir = to_world(local, t, b, n);
            let pixel = sampler.pixel(dir);
            let w = opts
                .heuristic
                .weight(local.z * FRAC_1_PI, sampler.pdf_of_pixel(pixel));
            s.traced.push((k, sampler.radiance(pixel).map(|l| l * w)));
            s.dirs.push(dir.as_vec3());
        }
    }
    s.blocked.clear();
    s.blocked.resize(s.dirs.len(), false);
    accel.occluded_bundle(origin, &s.dirs, f32::INFINITY, &mut s.blocked);
    s.pairs.clear();
    s.pairs.resize(m, [0.0; 3]);
    for (&(k, c), &blocked) in s.traced.iter().zip(&s.blocked) {
        if !blocked {
            for (p, v) in s.pairs[k].iter_mut().zip(c) {
                *p += v;
            }
        }
    }
    let mut mean = [0.0; 3];
    for x in &s.pairs {
        for ch in 0..3 {
            mean[ch] += x[ch];
        }
    }
    let inv = 1.0 / m as f64;
    mean = mean.map(|v| v * inv);
    let mut var = [0.0; 3];
    for x in &s.pairs {
        for ch in 0..3 {
            var[ch] += (x[ch] - mean[ch]).powi(2);
        }
    }
    let std_error = if m > 1 {
        var.map(|v| (v / (m - 1) as f64 * inv).sqrt())
    } else {
        // One pair cannot estimate its own spread.
        [f64::INFINITY; 3]
    };
    (
        VertexTruth {
            radiance: mean,
            std_error,
        },
        s.dirs.len() as u64,
    )
}
