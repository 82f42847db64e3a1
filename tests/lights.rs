//! Analytic lights (src/math/lights.rs) against numerical projection: a local-frame quadrature
//! of the same light (near exact) and the light drawn into an equirect map and projected.

use glam::DVec3;
use shbake::env::{project, EnvMap};
use shbake::math::lights::{cap_zonal, cone, directional, spherical, spot};
use shbake::math::quadrature::gauss_legendre;
use shbake::math::sh::Basis;
use std::f64::consts::{PI, TAU};

const BANDS: usize = 8;

/// ∫ profile(θ)·y_i(ω) dω for a light symmetric about `dir`, θ the angle to `dir`: Gauss in θ
/// on each of `breaks` pieces (64 nodes), uniform in the local azimuth (64 steps, exact for
/// trig degree < 64).
fn quadrature(dir: DVec3, breaks: &[f64], profile: impl Fn(f64) -> f64) -> Vec<f64> {
    let basis = Basis::new(BANDS);
    let (t, b) = dir.any_orthonormal_pair();
    let (xs, ws) = gauss_legendre(64);
    let mut out = vec![0.0; basis.len()];
    let mut y = vec![0.0; basis.len()];
    for piece in breaks.windows(2) {
        let (a0, a1) = (piece[0], piece[1]);
        for (&x, &w) in xs.iter().zip(&ws) {
            let th = 0.5 * (a0 + a1) + 0.5 * (a1 - a0) * x;
            let wt = 0.5 * (a1 - a0) * w * th.sin() * profile(th);
            for k in 0..64 {
                let ph = (k as f64 + 0.5) * TAU / 64.0;
                let d = dir * th.cos() + (t * ph.cos() + b * ph.sin()) * th.sin();
                basis.eval(d, &mut y);
                for (o, yi) in out.iter_mut().zip(&y) {
                    *o += wt * TAU / 64.0 * yi;
                }
            }
        }
    }
    out
}

fn check(name: &str, got: &[[f64; 3]], want: &[f64], rgb: [f64; 3], tol: f64) {
    let mut worst = 0.0_f64;
    for (g, w) in got.iter().zip(want) {
        for ch in 0..3 {
            worst = worst.max((g[ch] - w * rgb[ch]).abs());
        }
    }
    eprintln!("{name}: max error {worst:.2e}");
    assert!(worst < tol, "{name}: {worst:e}");
}

fn dir() -> DVec3 {
    DVec3::new(0.4, 0.7, -0.59).normalize()
}

#[test]
fn cone_matches_quadrature() {
    let rgb = [1.0, 2.0, 0.5];
    for alpha in [0.05_f64, 0.4, 1.2, 2.5] {
        let got = cone(dir(), alpha, rgb, BANDS);
        let want = quadrature(dir(), &[0.0, alpha], |_| 1.0);
        check(&format!("cone α={alpha}"), &got, &want, rgb, 1e-11);
    }
    // The whole sphere: only DC, √(4π).
    let z = cap_zonal(PI, BANDS);
    assert!((z[0] - (4.0 * PI).sqrt()).abs() < 1e-13);
    assert!(z[1..].iter().all(|v| v.abs() < 1e-13), "{z:?}");
}

#[test]
fn soft_spot_matches_quadrature() {
    let rgb = [3.0, 1.0, 0.25];
    let (inner, outer) = (0.3_f64, 0.7_f64);
    let got = spot(dir(), inner, outer, rgb, BANDS);
    let (ci, co) = (inner.cos(), outer.cos());
    let want = quadrature(dir(), &[0.0, inner, outer], |th| {
        let t = ((th.cos() - co) / (ci - co)).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    });
    check("spot 0.3..0.7", &got, &want, rgb, 1e-11);
}

#[test]
fn spherical_light_is_the_subtended_cap() {
    let rgb = [5.0, 5.0, 5.0];
    let (distance, radius) = (4.0, 1.0);
    let got = spherical(dir(), distance, radius, rgb, BANDS);
    let alpha = (radius / distance).asin();
    let want = quadrature(dir(), &[0.0, alpha], |_| 1.0);
    check("sphere r=1 at d=4", &got, &want, rgb, 1e-11);
    // The first moment in closed form: ∫_cap L cos θ dω = π·L·sin²α (irradiance facing a
    // spherical source), and by the addition theorem Σ_m c_1m y_1m(d) = (3/(4π))·∫ L cos θ dω.
    let basis = Basis::new(2);
    let y = basis.eval_vec(dir());
    let first: f64 = (1..4).map(|i| got[i][0] * y[i]).sum();
    let want_first = 3.0 / (4.0 * PI) * PI * rgb[0] * alpha.sin().powi(2);
    assert!(
        (first - want_first).abs() < 1e-12,
        "{first} vs {want_first}"
    );
}

#[test]
fn directional_is_the_limit_of_small_cones() {
    let e = [2.0, 1.0, 0.5];
    let got = directional(dir(), e, BANDS);
    let y = Basis::new(BANDS).eval_vec(dir());
    for (g, yi) in got.iter().zip(&y) {
        assert!((g[0] - 2.0 * yi).abs() < 1e-15);
    }
    // A cone of half-angle ε with radiance E/Ω(ε) tends to the delta, error O(ε²).
    let mut prev = f64::INFINITY;
    for eps in [0.1_f64, 0.05, 0.025] {
        let omega = TAU * (1.0 - eps.cos());
        let c = cone(dir(), eps, [e[0] / omega, 0.0, 0.0], BANDS);
        let err = c
            .iter()
            .zip(&got)
            .map(|(a, b)| (a[0] - b[0]).abs())
            .fold(0.0, f64::max);
        assert!(err < prev / 3.5, "ε={eps}: {err} (prev {prev})");
        prev = err;
    }
}

/// End to end: the cone drawn into an equirect map (16×16 supersampled coverage per pixel)
/// and projected agrees with the closed form to the drawing's edge error.
#[test]
fn cone_drawn_into_an_equirect_map() {
    let (w, h) = (512, 256);
    let alpha = 0.35_f64;
    let d0 = dir();
    let cos_a = alpha.cos();
    let mut data = vec![[0.0_f32; 3]; w * h];
    for row in 0..h {
        for col in 0..w {
            let c = shbake::env::pixel_dir(col, row, w, h);
            if c.dot(d0) < (alpha + 0.03).cos() {
                continue;
            }
            let mut inside = 0;
            for sy in 0..16 {
                for sx in 0..16 {
                    let u = (col as f64 + (sx as f64 + 0.5) / 16.0) / w as f64;
                    let v = 1.0 - (row as f64 + (sy as f64 + 0.5) / 16.0) / h as f64;
                    if shbake::env::uv_to_dir(u, v).dot(d0) >= cos_a {
                        inside += 1;
                    }
                }
            }
            let f = inside as f32 / 256.0;
            data[row * w + col] = [f, 2.0 * f, 0.5 * f];
        }
    }
    let map = EnvMap {
        width: w,
        height: h,
        data,
    };
    let sh = project(&map, BANDS, 0.0);
    let want = cone(d0, alpha, [1.0, 2.0, 0.5], BANDS);
    let dc = want[0][0];
    let mut worst = 0.0_f64;
    for (a, b) in sh.coeffs.iter().zip(&want) {
        for ch in 0..3 {
            worst = worst.max((a[ch] - b[ch]).abs());
        }
    }
    eprintln!("cone in a {w}x{h} map: max error {worst:.2e} (DC {dc:.4})");
    assert!(worst < 2e-3 * dc, "{worst:e}");
}
