//! Sphere and hemisphere warps as pure (sample, pdf) pairs taking their random numbers as
//! arguments (pbrt-v4 style), and the tangent frame used to orient hemisphere samples.

use glam::{DVec2, DVec3};
use std::f64::consts::PI;

/// Uniform direction on the unit sphere from u ∈ [0,1)²; pdf 1/(4π).
#[must_use]
pub fn uniform_sphere(u: DVec2) -> DVec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// pdf of [`uniform_sphere`].
#[must_use]
pub const fn uniform_sphere_pdf() -> f64 {
    1.0 / (4.0 * PI)
}

/// Cosine-weighted direction on the hemisphere around +Z (Malley's method); pdf cos θ/π.
#[must_use]
pub fn cosine_hemisphere(u: DVec2) -> DVec3 {
    let r = u.x.sqrt();
    let phi = 2.0 * PI * u.y;
    DVec3::new(r * phi.cos(), r * phi.sin(), (1.0 - u.x).max(0.0).sqrt())
}

/// pdf of [`cosine_hemisphere`] for a direction with cos θ = `cos_theta`.
#[must_use]
pub fn cosine_hemisphere_pdf(cos_theta: f64) -> f64 {
    cos_theta.max(0.0) / PI
}

/// Orthonormal frame (t, b, n) around the unit normal `n` (Duff et al. 2017), mapping local +Z to n.
#[must_use]
pub fn frame(n: DVec3) -> (DVec3, DVec3, DVec3) {
    let (t, b) = n.any_orthonormal_pair();
    (t, b, n)
}

/// Rotates a local direction (around +Z) into the frame of `n`.
#[must_use]
#[inline]
pub fn to_world(local: DVec3, t: DVec3, b: DVec3, n: DVec3) -> DVec3 {
    t * local.x + b * local.y + n * local.z
}
