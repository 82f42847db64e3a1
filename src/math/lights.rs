//! Closed-form SH projections of analytic lights, L_i = ∫ L(ω)·y_i(ω) dω, in the style of
//! D3DX's `SHEvalDirectionalLight`, `SHEvalConeLight` and `SHEvalSphericalLight`.
//!
//! A light symmetric about its direction d has zonal coefficients z_l = ∫ L·y_l^0 about the
//! polar axis; rotated to d (the addition theorem) its coefficients are
//!
//! c_lm = sqrt(4π/(2l+1))·z_l·y_lm(d).
//!
//! * Directional (a delta of irradiance E at normal incidence): c_i = E·y_i(d).
//! * Cone (cap of half-angle α, constant radiance): z_l = 2π·K_l·∫_{cos α}^1 P_l(z) dz with
//!   ∫_x^1 P_0 = 1 − x and ∫_x^1 P_l = (P_{l−1}(x) − P_{l+1}(x))/(2l+1) for l ≥ 1,
//!   K_l = sqrt((2l+1)/(4π)).
//! * Spot (soft-edged cone): radiance 1 inside the inner half-angle, smoothstep in cos θ down to
//!   0 at the outer half-angle; the edge's integral ∫ s(z)·P_l(z) dz is a polynomial integral,
//!   done exactly by Gauss–Legendre.
//! * Spherical (a sphere of radius r at distance D with uniform radiance): the cap of half-angle
//!   asin(r/D) (for D ≤ r the whole sphere).
//!
//! All return n² RGB triples in [`super::sh::index`] order, `rgb` being the light's radiance
//! (irradiance for the directional light).

use super::quadrature::gauss_legendre;
use super::sh::{band_order, Basis};
use glam::DVec3;
use std::f64::consts::PI;

/// Legendre polynomials P_0(x) … P_{n}(x) (Bonnet recurrence), n + 1 values.
fn legendre(n: usize, x: f64) -> Vec<f64> {
    let mut p = vec![0.0; n + 1];
    p[0] = 1.0;
    if n >= 1 {
        p[1] = x;
    }
    for k in 2..=n {
        let kf = k as f64;
        p[k] = ((2.0 * kf - 1.0) * x * p[k - 1] - (kf - 1.0) * p[k - 2]) / kf;
    }
    p
}

fn k_l(l: usize) -> f64 {
    ((2 * l + 1) as f64 / (4.0 * PI)).sqrt()
}

/// Zonal coefficients z_0 … z_{bands−1} of unit radiance on the cap θ ≤ `half_angle` (radians,
/// clamped to [0, π]) about the polar axis.
#[must_use]
pub fn cap_zonal(half_angle: f64, bands: usize) -> Vec<f64> {
    let a = half_angle.clamp(0.0, PI);
    let x = a.cos();
    let p = legendre(bands, x);
    (0..bands)
        .map(|l| {
            let integral = if l == 0 {
                2.0 * (0.5 * a).sin().powi(2) // 1 − cos α without cancellation
            } else {
                (p[l - 1] - p[l + 1]) / (2 * l + 1) as f64
            };
            2.0 * PI * k_l(l) * integral
        })
        .collect()
}

/// Zonal coefficients of the soft spot profile: 1 for θ ≤ `inner`, smoothstep(cos outer,
/// cos inner, cos θ) between, 0 beyond `outer` (radians; `inner` ≤ `outer` ≤ π, swapped if
/// given the other way round).
#[must_use]
pub fn spot_zonal(inner: f64, outer: f64, bands: usize) -> Vec<f64> {
    let (inner, outer) = (
        inner.min(outer).clamp(0.0, PI),
        inner.max(outer).clamp(0.0, PI),
    );
    let mut z = cap_zonal(inner, bands);
    let (ci, co) = (inner.cos(), outer.cos());
    if ci - co <= 0.0 {
        return z;
    }
    // Degree ≤ (bands − 1) + 3 polynomial: exact with ⌈(bands + 3)/2⌉ nodes.
    let (xs, ws) = gauss_legendre((bands + 3).div_ceil(2) + 1);
    let (mid, half) = (0.5 * (ci + co), 0.5 * (ci - co));
    for (&x, &w) in xs.iter().zip(&ws) {
        let c = mid + half * x;
        let t = (c - co) / (ci - co);
        let s = t * t * (3.0 - 2.0 * t);
        let p = legendre(bands, c);
        for (l, zl) in z.iter_mut().enumerate() {
            *zl += 2.0 * PI * k_l(l) * w * half * s * p[l];
        }
    }
    z
}

/// Rotates zonal coefficients `zonal` (about the polar axis) to the unit direction `dir` and
/// scales by `rgb`: c_lm = sqrt(4π/(2l+1))·z_l·y_lm(dir)·rgb.
#[must_use]
pub fn zonal_to_direction(zonal: &[f64], dir: DVec3, rgb: [f64; 3]) -> Vec<[f64; 3]> {
    let bands = zonal.len();
    if bands == 0 {
        return Vec::new();
    }
    let y = Basis::new(bands).eval_vec(dir.normalize());
    y.iter()
        .enumerate()
        .map(|(i, yi)| {
            let l = band_order(i).0;
            let s = (4.0 * PI / (2 * l + 1) as f64).sqrt() * zonal[l] * yi;
            [s * rgb[0], s * rgb[1], s * rgb[2]]
        })
        .collect()
}

/// A directional light: irradiance `irradiance` (at normal incidence) arriving from the
/// direction `dir` (towards the light): c_i = E·y_i(dir).
#[must_use]
pub fn directional(dir: DVec3, irradiance: [f64; 3], bands: usize) -> Vec<[f64; 3]> {
    let y = Basis::new(bands).eval_vec(dir.normalize());
    y.iter()
        .map(|&yi| [yi * irradiance[0], yi * irradiance[1], yi * irradiance[2]])
        .collect()
}

/// A cone light: radiance `radiance` on the cap of `half_angle` radians about `dir`.
#[must_use]
pub fn cone(dir: DVec3, half_angle: f64, radiance: [f64; 3], bands: usize) -> Vec<[f64; 3]> {
    zonal_to_direction(&cap_zonal(half_angle, bands), dir, radiance)
}

/// A soft-edged spot: radiance `radiance` within `inner` radians of `dir`, falling off as
/// smoothstep in cos θ to 0 at `outer`.
#[must_use]
pub fn spot(dir: DVec3, inner: f64, outer: f64, radiance: [f64; 3], bands: usize) -> Vec<[f64; 3]> {
    zonal_to_direction(&spot_zonal(inner, outer, bands), dir, radiance)
}

/// A spherical area light of `radius` at `distance` along `dir`, uniform radiance `radiance`:
/// the cap of half-angle asin(radius/distance) (the whole sphere when distance ≤ radius).
#[must_use]
pub fn spherical(
    dir: DVec3,
    distance: f64,
    radius: f64,
    radiance: [f64; 3],
    bands: usize,
) -> Vec<[f64; 3]> {
    let half_angle = if distance <= radius {
        PI
    } else {
        (radius / distance).asin()
    };
    cone(dir, half_angle, radiance, bands)
}
