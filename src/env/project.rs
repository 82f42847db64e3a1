//! Projection of an equirectangular map onto SH by exact per-pixel solid angle
//! (spec/environment.md, "Quadrature"):
//!
//! L_i = Σ_pixels L(p)·y_i(R·ω_p)·ΔΩ_p,  ΔΩ_p = Δφ·(sin lat1 − sin lat0),  Δφ = 2π/width,
//!
//! with ω_p the pixel-centre direction and R the rotation about +Y by `rotate_y_deg`
//! (a rotated environment L'(ω) = L(R⁻¹ω)).
//!
//! The basis is separable, y_l^m(θ, φ) = F_l^|m|(θ)·{1, cos mφ, sin |m|φ}, so each row is
//! reduced to 2n−1 azimuthal moments S_j = Σ_col L·trig_j(φ_col) (per-column trig precomputed),
//! and the Legendre factor F is evaluated once per row with [`Basis::eval`] at azimuth φ = 0.
//! Rows are reduced in parallel; the row results are then accumulated sequentially in row
//! order, so the result is bit-identical at any thread count.

use super::{EnvMap, ShRgb};
use crate::math::sh::{index, num_coeffs, Basis};
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Unit glTF direction of equirectangular coordinates (u, v), the inverse of [`dir_to_uv`]:
/// azimuth ψ = 2π(u − ½) measured from +X toward +Z, latitude λ = π(v − ½),
/// d = (cos λ·cos ψ, sin λ, cos λ·sin ψ).
#[must_use]
pub fn uv_to_dir(u: f64, v: f64) -> DVec3 {
    let (sp, cp) = ((u - 0.5) * TAU).sin_cos();
    let (sl, cl) = ((v - 0.5) * PI).sin_cos();
    DVec3::new(cl * cp, sl, cl * sp)
}

/// three.js `equirectUv`: u = atan2(d.z, d.x)/(2π) + 0.5, v = asin(d.y)/π + 0.5.
/// `d` should be unit length (d.y is clamped to [−1, 1]).
#[must_use]
pub fn dir_to_uv(d: DVec3) -> (f64, f64) {
    let u = d.z.atan2(d.x) / TAU + 0.5;
    let v = d.y.clamp(-1.0, 1.0).asin() / PI + 0.5;
    (u, v)
}

/// Direction of the centre of pixel (`col`, `row`) of a `width`×`height` map:
/// u = (col + ½)/width, v = 1 − (row + ½)/height (row 0 is the top).
#[must_use]
pub fn pixel_dir(col: usize, row: usize, width: usize, height: usize) -> DVec3 {
    let u = (col as f64 + 0.5) / width as f64;
    let v = 1.0 - (row as f64 + 0.5) / height as f64;
    uv_to_dir(u, v)
}

/// Exact solid angle of every pixel of row `row` of a `width`×`height` map:
/// ΔΩ = (2π/width)·(sin lat_top − sin lat_bottom), written as
/// (2π/width)·2·sin((row + ½)π/height)·sin(π/(2·height)) to avoid cancellation.
/// Summed over all pixels it telescopes to 4π.
#[must_use]
pub fn row_solid_angle(row: usize, width: usize, height: usize) -> f64 {
    let h = height as f64;
    TAU / width as f64 * 2.0 * ((row as f64 + 0.5) * PI / h).sin() * (FRAC_PI_2 / h).sin()
}

/// Projects `env` onto `bands` bands after rotating it by `rotate_y_deg` about +Y
/// (counter-clockwise seen from above: +X turns toward −Z, R·(1,0,0) = (cos a, 0, −sin a)).
/// An empty map projects to zero.
///
/// # Panics
/// If `bands` is outside `1..=MAX_BANDS` (see [`Basis::new`]) or `env.data.len()` is not
/// `width·height`.
#[must_use]
pub fn project(env: &EnvMap, bands: usize, rotate_y_deg: f64) -> ShRgb {
    let basis = Basis::new(bands);
    let (w, h) = (env.width, env.height);
    assert_eq!(
        env.data.len(),
        w * h,
        "EnvMap data length must be width·height"
    );
    let mut coeffs = vec![[0.0_f64; 3]; num_coeffs(bands)];
    if w == 0 || h == 0 {
        return ShRgb { bands, coeffs };
    }
    // Moments per column: j = 0 → 1, j = 2m−1 → cos(mφ), j = 2m → sin(mφ), m = 1..n−1.
    let k = 2 * bands - 1;
    let a = rotate_y_deg.to_radians();
    let mut trig = vec![0.0_f64; w * k];
    for (col, t) in trig.chunks_exact_mut(k).enumerate() {
        // Equirect azimuth ψ of the pixel centre; rotated ψ' = ψ − a; basis azimuth
        // φ = atan2(X, Z) = π/2 − ψ'.
        let psi = ((col as f64 + 0.5) / w as f64 - 0.5) * TAU;
        let phi = FRAC_PI_2 - psi + a;
        t[0] = 1.0;
        for m in 1..bands {
            let (s, c) = (m as f64 * phi).sin_cos();
            t[2 * m - 1] = c;
            t[2 * m] = s;
        }
    }

    let moments: Vec<Vec<f64>> = env
        .data
        .par_chunks_exact(w)
        .map(|row_px| match k {
            1 => row_moments_fixed::<1>(row_px, &trig),
            3 => row_moments_fixed::<3>(row_px, &trig),
            5 => row_moments_fixed::<5>(row_px, &trig),
            7 => row_moments_fixed::<7>(row_px, &trig),
            _ => row_moments(row_px, &trig, k),
        })
        .collect();

    let mut f = vec![0.0_f64; basis.len()];
    for (row, s) in moments.iter().enumerate() {
        // Legendre factor at the row's centre latitude, azimuth φ = 0 (glTF X = 0, Z > 0).
        let lat = FRAC_PI_2 - (row as f64 + 0.5) * PI / h as f64;
        basis.eval(DVec3::new(0.0, lat.sin(), lat.cos()), &mut f);
        let d_omega = row_solid_angle(row, w, h);
        for l in 0..bands {
            for m in -(l as i64)..=(l as i64) {
                let am = m.unsigned_abs() as usize;
                let fl = f[index(l, am as i64)] * d_omega;
                let j = match m {
                    0 => 0,
                    m if m > 0 => 2 * am - 1,
                    _ => 2 * am,
                };
                let c = &mut coeffs[index(l, m)];
                c[0] += fl * s[3 * j];
                c[1] += fl * s[3 * j + 1];
                c[2] += fl * s[3 * j + 2];
            }
        }
    }
    ShRgb { bands, coeffs }
}

/// Azimuthal moments of one row, S[3j + ch] = Σ_col L_ch(col)·trig_j(col), summed in column
/// order (the same order as [`row_moments_fixed`], so both give identical bits).
fn row_moments(row_px: &[[f32; 3]], trig: &[f64], k: usize) -> Vec<f64> {
    let mut s = vec![0.0_f64; 3 * k];
    for (px, t) in row_px.iter().zip(trig.chunks_exact(k)) {
        let p = [f64::from(px[0]), f64::from(px[1]), f64::from(px[2])];
        for (sj, &tj) in s.chunks_exact_mut(3).zip(t) {
            sj[0] += p[0] * tj;
            sj[1] += p[1] * tj;
            sj[2] += p[2] * tj;
        }
    }
    s
}

/// [`row_moments`] for a compile-time moment count, keeping the accumulators in registers.
fn row_moments_fixed<const K: usize>(row_px: &[[f32; 3]], trig: &[f64]) -> Vec<f64> {
    let mut s = [[0.0_f64; 3]; K];
    for (px, t) in row_px.iter().zip(trig.chunks_exact(K)) {
        let p = [f64::from(px[0]), f64::from(px[1]), f64::from(px[2])];
        for (sj, &tj) in s.iter_mut().zip(t) {
            sj[0] += p[0] * tj;
            sj[1] += p[1] * tj;
            sj[2] += p[2] * tj;
        }
    }
    s.iter().flatten().copied().collect()
}

/// Radiance reconstructed from SH at the unit glTF direction `dir`: Σ_i L_i·y_i(dir).
#[must_use]
pub fn reconstruct(sh: &ShRgb, dir: DVec3) -> [f64; 3] {
    let basis = Basis::new(sh.bands);
    let mut y = vec![0.0; basis.len()];
    reconstruct_into(&basis, sh, dir, &mut y)
}

/// [`reconstruct`] without allocation: `basis` must have `sh.bands` bands and `scratch` at
/// least n² entries.
///
/// # Panics
/// If `scratch` is shorter than the basis.
#[must_use]
pub fn reconstruct_into(basis: &Basis, sh: &ShRgb, dir: DVec3, scratch: &mut [f64]) -> [f64; 3] {
    basis.eval(dir, scratch);
    let mut out = [0.0; 3];
    for (c, y) in sh.coeffs.iter().zip(scratch.iter().take(basis.len())) {
        out[0] += c[0] * y;
        out[1] += c[1] * y;
        out[2] += c[2] * y;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Straightforward reference: y_i evaluated at every rotated pixel-centre direction.
    fn project_brute(env: &EnvMap, bands: usize, rotate_y_deg: f64) -> Vec<[f64; 3]> {
        let basis = Basis::new(bands);
        let (sa, ca) = rotate_y_deg.to_radians().sin_cos();
        let mut y = vec![0.0; basis.len()];
        let mut out = vec![[0.0; 3]; basis.len()];
        for row in 0..env.height {
            let dw = row_solid_angle(row, env.width, env.height);
            for col in 0..env.width {
                let d = pixel_dir(col, row, env.width, env.height);
                // R about +Y by a: (x cos a + z sin a, y, −x sin a + z cos a).
                let r = DVec3::new(d.x * ca + d.z * sa, d.y, -d.x * sa + d.z * ca);
                basis.eval(r, &mut y);
                let p = env.data[row * env.width + col];
                for (o, yi) in out.iter_mut().zip(&y) {
                    for ch in 0..3 {
                        o[ch] += f64::from(p[ch]) * yi * dw;
                    }
                }
            }
        }
        out
    }

    #[test]
    fn separable_projection_matches_brute_force() {
        let env = EnvMap::from_fn(37, 19, |d| {
            [
                (1.0 + d.x + 0.3 * d.y * d.z) as f32,
                (d.z * d.z + 0.2) as f32,
                ((3.0 * d.x).sin().abs() + d.y.max(0.0)) as f32,
            ]
        });
        for rot in [0.0, 33.0, -90.0] {
            let fast = project(&env, 5, rot);
            let slow = project_brute(&env, 5, rot);
            for (i, (a, b)) in fast.coeffs.iter().zip(&slow).enumerate() {
                for ch in 0..3 {
                    assert!(
                        (a[ch] - b[ch]).abs() < 1e-12,
                        "rot {rot} coeff {i} ch {ch}: {} vs {}",
                        a[ch],
                        b[ch]
                    );
                }
            }
        }
    }

    #[test]
    fn fixed_and_generic_row_kernels_agree_bitwise() {
        let px: Vec<[f32; 3]> = (0..50)
            .map(|i| [i as f32 * 0.37, (i as f32).sin(), 1.0 / (1.0 + i as f32)])
            .collect();
        let trig: Vec<f64> = (0..50 * 5).map(|i| (i as f64 * 0.11).cos()).collect();
        let a = row_moments(&px, &trig, 5);
        let b = row_moments_fixed::<5>(&px, &trig);
        assert_eq!(a.len(), 15);
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }

    #[test]
    fn uv_round_trip_and_landmarks() {
        // Centre column looks along +X, u = 0.75 along +Z, u = 0.25 along −Z, top row up.
        let close = |a: DVec3, b: DVec3| (a - b).length() < 1e-12;
        assert!(close(uv_to_dir(0.5, 0.5), DVec3::X));
        assert!(close(uv_to_dir(0.75, 0.5), DVec3::Z));
        assert!(close(uv_to_dir(0.25, 0.5), -DVec3::Z));
        assert!(close(uv_to_dir(0.0, 0.5), -DVec3::X));
        assert!(close(uv_to_dir(0.3, 1.0), DVec3::Y));
        assert!(pixel_dir(5, 0, 16, 8).y > 0.9);
        for &(u, v) in &[(0.1, 0.2), (0.6, 0.9), (0.99, 0.5), (0.5, 0.01)] {
            let (u2, v2) = dir_to_uv(uv_to_dir(u, v));
            assert!((u - u2).abs() < 1e-12 && (v - v2).abs() < 1e-12, "{u},{v}");
        }
    }

    #[test]
    fn reconstruct_inverts_a_single_coefficient() {
        let mut sh = ShRgb {
            bands: 2,
            coeffs: vec![[0.0; 3]; 4],
        };
        sh.coeffs[index(1, 0)] = [1.0, 2.0, 3.0];
        let r = reconstruct(&sh, DVec3::Y);
        let c1 = 0.488_602_511_902_919_9;
        assert!((r[0] - c1).abs() < 1e-14 && (r[2] - 3.0 * c1).abs() < 1e-14);
    }
}
