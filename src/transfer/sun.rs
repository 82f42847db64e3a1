//! Shadowed transfer of one disc light (a sun taken out of the environment by
//! [`crate::env::lights`]), for lights baked into the vertices:
//!
//! t = (1/Ω)·∫_disc V(ω)·max(n·ω, 0)/π dω,  Ω = 2π(1 − cos α),
//!
//! the disc of angular radius α around the light's direction d. A vertex lit by the light's
//! irradiance E (E = ∫_disc L dω) then shows E·t, with soft penumbrae from the disc; an
//! unoccluded vertex whose disc lies above its horizon has t = (1 + cos α)/2 · (n·d)/π, which
//! tends to (n·d)/π as α → 0.
//!
//! Estimator: (1/N)·Σ_k V(ω_k)·max(n·ω_k, 0)/π over N directions uniform on the disc's cap, a
//! Fibonacci lattice (cos θ_k = 1 − (k + ½)/N·(1 − cos α), φ_k = 2π·frac(k·φ_golden + s))
//! rotated by a shift s drawn from the vertex's own RNG stream, so results do not depend on
//! threads. Rays start where the SH transfer's rays start ([`RayVertices`], buried vertices
//! included) and are offset the same way ([`crate::accel::Accel::offset_origin`]).
//!
//! Unshadowed (V = 1), t is a function of the normal alone, as the unshadowed SH transfer is
//! (spec eq. 6): the closed form where the disc lies wholly above the horizon, 0 where wholly
//! below, and between them the lattice with a shift drawn from the seed alone. So vertices
//! whose normals agree get the same bits, and instances under pure translations still share a
//! baked mesh (spec "World space and instancing").

use super::{split_by_placement, unit_normal, RayVertices, CHUNK};
use crate::math::sampling::{frame, to_world};
use crate::math::sequence::Rng;
use crate::scene::Scene;
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Salt of the light's RNG streams, so that they differ from the SH transfer's of the same
/// seed and vertex.
const SALT: u64 = 0x0053_756e_4469_7363; // "SunDisc"

/// The golden-ratio conjugate, φ − 1.
const GOLDEN: f64 = 0.618_033_988_749_894_9;

/// t of every vertex of `scene` (per placement, one value per vertex) for a disc of angular
/// radius `alpha` around the unit direction `dir`, with `samples` rays per vertex and `seed`;
/// without `shadowed`, V = 1 (no rays: an unshadowed bake's light, a function of the normal,
/// see the module documentation). Vertices with no usable normal or a non-finite position get 0.
#[must_use]
pub fn bake(
    scene: &Scene,
    dir: DVec3,
    alpha: f64,
    samples: usize,
    seed: u64,
    shadowed: bool,
) -> Vec<Vec<f32>> {
    let rays = if shadowed {
        scene.vertex_count() as u64 * samples as u64
    } else {
        0
    };
    let RayVertices {
        normals,
        starts,
        accel,
        ..
    } = RayVertices::of(scene, rays, &|_| true);
    let accel = shadowed.then_some(&accel);
    let (t, b, d) = frame(dir.normalize_or_zero());
    let one_minus_cos = 1.0 - alpha.clamp(0.0, PI).cos();
    // The disc lies wholly on one side of a horizon when |n·d| ≥ sin α (α ≤ π/2).
    let horizon = (alpha <= FRAC_PI_2).then(|| alpha.max(0.0).sin());
    let mut all = vec![0.0_f32; starts.len()];
    all.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(ci, chunk)| {
            for (k, out) in chunk.iter_mut().enumerate() {
                let g = ci * CHUNK + k;
                let (Some(n), p) = (unit_normal(normals[g]), starts[g]) else {
                    continue;
                };
                if !p.is_finite() || samples == 0 || d == DVec3::ZERO {
                    continue;
                }
                let origin = accel.map(|a| (a, a.offset_origin(p, n.as_vec3())));
                let cos_d = n.dot(d);
                if let (None, Some(sin_a)) = (&origin, horizon) {
                    if cos_d >= sin_a {
                        *out = unoccluded(n, d, alpha) as f32;
                        continue;
                    }
                    if cos_d <= -sin_a {
                        continue;
                    }
                }
                // Unshadowed, the shift may not depend on the vertex (see the module docs).
                let element = if origin.is_some() { g as u64 } else { 0 };
                let shift = Rng::for_element(seed ^ SALT, element).next_f64();
                let mut sum = 0.0;
                for i in 0..samples {
                    let cos_t = 1.0 - (i as f64 + 0.5) / samples as f64 * one_minus_cos;
                    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
                    let phi = TAU * (i as f64 * GOLDEN + shift).fract();
                    let w = to_world(
                        DVec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t),
                        t,
                        b,
                        d,
                    );
                    let cos_n = n.dot(w);
                    let visible =
                        || origin.is_none_or(|(a, o)| !a.occluded(o, w.as_vec3(), f32::INFINITY));
                    if cos_n > 0.0 && visible() {
                        sum += cos_n;
                    }
                }
                *out = (sum / (samples as f64 * PI)) as f32;
            }
        });
    split_by_placement(scene, &all, 1)
}

/// The closed form of t for an unoccluded vertex with unit normal `n` whose disc lies wholly
/// above its horizon (n·d ≥ sin α): (1 + cos α)/2 · (n·d)/π.
#[must_use]
pub fn unoccluded(n: DVec3, dir: DVec3, alpha: f64) -> f64 {
    (1.0 + alpha.cos()) / 2.0 * n.dot(dir) / PI
}
