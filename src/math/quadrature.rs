//! Gauss–Legendre quadrature on [−1, 1] and the product rule on the sphere built from it
//! (Gauss–Legendre in cos θ × uniform φ). Used to verify the SH basis and by tests that need
//! near-exact integrals of band-limited functions.

use glam::DVec3;
use std::f64::consts::PI;

/// Nodes and weights of the `n`-point Gauss–Legendre rule on [−1, 1], exact for polynomials of
/// degree ≤ 2n−1. Nodes are the roots of P_n, found by Newton's method on the Bonnet recurrence
/// (n P_n = (2n−1) x P_{n−1} − (n−1) P_{n−2}) from the Tricomi initial guess; weights
/// w_i = 2 / ((1 − x_i²) P_n'(x_i)²). Nodes ascend.
#[must_use]
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    let nf = n as f64;
    for i in 0..n.div_ceil(2) {
        // Initial guess for the i-th largest root (Tricomi).
        let mut r = (PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (p, d) = legendre_and_derivative(n, r);
            dp = d;
            let dx = p / d;
            r -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let (_, d) = legendre_and_derivative(n, r);
        if d.is_finite() {
            dp = d;
        }
        let wi = 2.0 / ((1.0 - r * r) * dp * dp);
        x[n - 1 - i] = r;
        x[i] = -r;
        w[n - 1 - i] = wi;
        w[i] = wi;
    }
    if n % 2 == 1 {
        x[n / 2] = 0.0; // exact by symmetry
    }
    (x, w)
}

/// (P_n(x), P_n'(x)) by the Bonnet recurrence; P_n' = n (x P_n − P_{n−1}) / (x² − 1).
fn legendre_and_derivative(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    if n == 0 {
        return (1.0, 0.0);
    }
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    let nf = n as f64;
    (p1, nf * (x * p1 - p0) / (x * x - 1.0))
}

/// Product quadrature on the unit sphere: `n_theta` Gauss–Legendre nodes in cos θ about the polar
/// axis glTF +Y times `n_phi` equally spaced φ. Exact for spherical polynomials of degree
/// ≤ min(2·n_theta − 1, n_phi − 1), i.e. for products of SH up to that total band. Weights sum
/// to 4π. Returns (direction, weight) pairs.
#[must_use]
pub fn sphere_product(n_theta: usize, n_phi: usize) -> Vec<(DVec3, f64)> {
    let (zs, ws) = gauss_legendre(n_theta);
    let mut out = Vec::with_capacity(n_theta * n_phi);
    let dphi = 2.0 * PI / n_phi as f64;
    for (&z, &w) in zs.iter().zip(&ws) {
        let r = (1.0 - z * z).max(0.0).sqrt();
        for k in 0..n_phi {
            let phi = (k as f64 + 0.5) * dphi;
            // θ from +Y, φ from +Z toward +X (the SH convention).
            out.push((DVec3::new(r * phi.sin(), z, r * phi.cos()), w * dphi));
        }
    }
    out
}

/// A sphere rule exact for the product of any two functions of an `bands`-band basis
/// (degree 2·bands − 2), with a small margin.
#[must_use]
pub fn sphere_for_bands(bands: usize) -> Vec<(DVec3, f64)> {
    sphere_product(bands + 1, 2 * bands + 1)
}
