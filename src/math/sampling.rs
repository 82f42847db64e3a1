//! Sphere and hemisphere warps as pure (sample, pdf, inverse) triples taking their random numbers
//! as arguments (pbrt-v4 style, Pharr, Jakob & Humphreys 2023, §A.5), and the tangent frame used
//! to orient hemisphere samples. Warps work in a local frame whose pole is +Z; the hemisphere ones
//! return z ≥ 0. All map u ∈ [0,1)² with u.x selecting cos θ and u.y selecting φ = 2π·u.y, so a
//! point set stratified in the unit square stays stratified in (cos θ, φ).

use glam::{DVec2, DVec3};
use std::f64::consts::PI;

/// u.y of azimuth φ = atan2(y, x), wrapped into [0, 1).
#[inline]
fn phi_to_unit(y: f64, x: f64) -> f64 {
    let t = y.atan2(x) / (2.0 * PI);
    let t = if t < 0.0 { t + 1.0 } else { t };
    // t + 1 may round up to exactly 1 for tiny negative t.
    if t >= 1.0 {
        0.0
    } else {
        t
    }
}

/// Uniform direction on the unit sphere from u ∈ [0,1)²: z = 1 − 2u.x, φ = 2π·u.y; pdf 1/(4π).
#[must_use]
pub fn uniform_sphere(u: DVec2) -> DVec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// pdf of [`uniform_sphere`] with respect to solid angle.
#[must_use]
pub const fn uniform_sphere_pdf() -> f64 {
    1.0 / (4.0 * PI)
}

/// Inverse of [`uniform_sphere`] for a unit direction, in [0,1]×[0,1) (u.x = 1 only at −Z).
#[must_use]
pub fn invert_uniform_sphere(d: DVec3) -> DVec2 {
    DVec2::new(((1.0 - d.z) * 0.5).clamp(0.0, 1.0), phi_to_unit(d.y, d.x))
}

/// Uniform direction on the hemisphere z ≥ 0: z = u.x, φ = 2π·u.y; pdf 1/(2π).
#[must_use]
pub fn uniform_hemisphere(u: DVec2) -> DVec3 {
    let z = u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// pdf of [`uniform_hemisphere`] with respect to solid angle (on z ≥ 0).
#[must_use]
pub const fn uniform_hemisphere_pdf() -> f64 {
    1.0 / (2.0 * PI)
}

/// Inverse of [`uniform_hemisphere`] for a unit direction with z ≥ 0.
#[must_use]
pub fn invert_uniform_hemisphere(d: DVec3) -> DVec2 {
    DVec2::new(d.z.clamp(0.0, 1.0), phi_to_unit(d.y, d.x))
}

/// Cosine-weighted direction on the hemisphere z ≥ 0 (Malley's method with the polar disk map):
/// r = √u.x, φ = 2π·u.y, z = √(1 − u.x); pdf cos θ/π.
#[must_use]
pub fn cosine_hemisphere(u: DVec2) -> DVec3 {
    let r = u.x.sqrt();
    let phi = 2.0 * PI * u.y;
    DVec3::new(r * phi.cos(), r * phi.sin(), (1.0 - u.x).max(0.0).sqrt())
}

/// pdf of [`cosine_hemisphere`] for a direction with cos θ = `cos_theta` (0 below the horizon).
#[must_use]
pub fn cosine_hemisphere_pdf(cos_theta: f64) -> f64 {
    cos_theta.max(0.0) / PI
}

/// Inverse of [`cosine_hemisphere`] for a unit direction with z ≥ 0: u.x = x² + y² = sin²θ.
#[must_use]
pub fn invert_cosine_hemisphere(d: DVec3) -> DVec2 {
    DVec2::new(
        (d.x * d.x + d.y * d.y).clamp(0.0, 1.0),
        phi_to_unit(d.y, d.x),
    )
}

/// [`cosine_hemisphere`] of the shifted Fibonacci lattice that [`unit_square`]'s
/// `PointSet::Fibonacci` draws, with the lattice's azimuths prepared once for every vertex.
/// Point i is (frac((i + ½)/n + s.x), frac(i/Φ + s.y)), so its azimuth is φ_i = 2π·i/Φ + 2π·s.y
/// (mod 2π) and cos φ, sin φ follow from those of 2π·frac(i/Φ) (here, once) and of 2π·s.y (one
/// sincos per vertex) by the angle-addition formulas, instead of one sincos per ray. The
/// directions agree with the warped points to a few f64 ulps (tested).
///
/// [`unit_square`]: crate::math::sequence::unit_square
#[derive(Debug, Clone)]
pub struct FibonacciCosine {
    /// (cos, sin) of 2π·frac(i/Φ) for i < n.
    azimuth: Vec<DVec2>,
    /// (i + ½)/n, the unshifted first coordinate.
    first: Vec<f64>,
}

impl FibonacciCosine {
    /// The azimuths of the n-point lattice.
    #[must_use]
    pub fn new(n: usize) -> Self {
        use crate::math::sequence::{wrap01, INV_GOLDEN};
        let azimuth = (0..n)
            .map(|i| {
                let (s, c) = (2.0 * PI * wrap01(i as f64 * INV_GOLDEN)).sin_cos();
                DVec2::new(c, s)
            })
            .collect();
        let first = (0..n).map(|i| (i as f64 + 0.5) / n as f64).collect();
        FibonacciCosine { azimuth, first }
    }

    /// The number of points n.
    #[must_use]
    pub fn len(&self) -> usize {
        self.azimuth.len()
    }

    /// True for the empty lattice.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.azimuth.is_empty()
    }

    /// The n local directions (pole +Z) for the lattice shifted by `shift`, in point order.
    pub fn directions(&self, shift: DVec2, mut emit: impl FnMut(DVec3)) {
        use crate::math::sequence::wrap01;
        let (s, c) = (2.0 * PI * shift.y).sin_cos();
        for (a, &x0) in self.azimuth.iter().zip(&self.first) {
            // wrap01 of a sum in [0, 2) without its floor, a libm call on baseline x86-64:
            // x − 1 is exact on [1, 2) (Sterbenz), so the value is the same.
            let x = x0 + shift.x;
            let x = if (0.0..1.0).contains(&x) {
                x
            } else if (1.0..2.0).contains(&x) {
                x - 1.0
            } else {
                wrap01(x)
            };
            let r = x.sqrt();
            let (cos, sin) = (a.x * c - a.y * s, a.y * c + a.x * s);
            emit(DVec3::new(r * cos, r * sin, (1.0 - x).max(0.0).sqrt()));
        }
    }
}

/// Right-handed orthonormal frame (t, b, n), t × b = n, around the unit normal `n`
/// (Duff et al. 2017, "Building an orthonormal basis, revisited"); maps local +Z to n.
#[must_use]
pub fn frame(n: DVec3) -> (DVec3, DVec3, DVec3) {
    let (t, b) = n.any_orthonormal_pair();
    (t, b, n)
}

/// Rotates a local direction (pole +Z) into the frame (t, b, n).
#[must_use]
#[inline]
pub fn to_world(local: DVec3, t: DVec3, b: DVec3, n: DVec3) -> DVec3 {
    t * local.x + b * local.y + n * local.z
}

/// Inverse of [`to_world`]: the local coordinates of world direction `d` in the frame (t, b, n).
#[must_use]
#[inline]
pub fn to_local(d: DVec3, t: DVec3, b: DVec3, n: DVec3) -> DVec3 {
    DVec3::new(d.dot(t), d.dot(b), d.dot(n))
}
