//! Projection of an equirectangular map onto SH by exact pixel-patch integration
//! (spec/environment.md, "Quadrature"): each pixel is a patch of constant radiance and the basis
//! is integrated exactly over it,
//!
//! L_i = Σ_pixels L(p)·∫_patch(p) y_i(R·ω) dω,
//!
//! with R the rotation about +Y by `rotate_y_deg` (a rotated environment L'(ω) = L(R⁻¹ω)).
//!
//! The basis is separable, y_l^m(θ, φ) = F_l^|m|(cos θ)·{1, cos mφ, sin |m|φ}, and a pixel is a
//! product of a z-interval (z = cos θ, dω = dz dφ) and a φ-interval, so the patch integral is the
//! product of a latitude integral ∫F dz ([`LatitudeRule`]: exact Gauss–Legendre for even m,
//! converged Gauss–Legendre in θ for odd m) and a closed-form azimuth integral. Each row is
//! reduced to 2n−1 azimuthal moments S_j = Σ_col L·∫_col trig_j(φ) dφ (per-column table),
//! rows in parallel; the row results are then accumulated sequentially in row order, so the
//! result is bit-identical at any thread count. A constant map gives exactly zero (to rounding)
//! in every non-DC coefficient.

use super::{EnvMap, ShRgb};
use crate::math::quadrature::gauss_legendre;
use crate::math::sh::{index, num_coeffs, Basis};
use glam::{DQuat, DVec3};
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
/// Each pixel is a constant-radiance patch and the basis is integrated exactly over it (see
/// the module docs). An empty map projects to zero.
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
    // Moments per column: j = 0 → 1, j = 2m−1 → cos(mφ), j = 2m → sin(mφ), m = 1..n−1, each
    // integrated exactly over the column's azimuth interval [φc − Δ/2, φc + Δ/2]:
    // ∫ cos mφ dφ = (2/m)·sin(mΔ/2)·cos mφc, ∫ sin mφ dφ = (2/m)·sin(mΔ/2)·sin mφc, ∫ 1 = Δ.
    let k = 2 * bands - 1;
    let a = rotate_y_deg.to_radians();
    let dphi = TAU / w as f64;
    let azimuth_factor: Vec<f64> = (0..bands)
        .map(|m| {
            if m == 0 {
                dphi
            } else {
                2.0 / m as f64 * (m as f64 * dphi * 0.5).sin()
            }
        })
        .collect();
    let mut trig = vec![0.0_f64; w * k];
    for (col, t) in trig.chunks_exact_mut(k).enumerate() {
        // Equirect azimuth ψ of the pixel centre; rotated ψ' = ψ − a; basis azimuth
        // φ = atan2(X, Z) = π/2 − ψ'. (φ decreases as ψ increases: the column's φ-interval is
        // still centred on φc with width Δ.)
        let psi = ((col as f64 + 0.5) / w as f64 - 0.5) * TAU;
        let phi = FRAC_PI_2 - psi + a;
        t[0] = azimuth_factor[0];
        for m in 1..bands {
            let (s, c) = (m as f64 * phi).sin_cos();
            t[2 * m - 1] = c * azimuth_factor[m];
            t[2 * m] = s * azimuth_factor[m];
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

    let rule = LatitudeRule::new(bands, h);
    let mut f = vec![0.0_f64; basis.len()];
    let mut scratch = vec![0.0_f64; basis.len()];
    for (row, s) in moments.iter().enumerate() {
        rule.row_integrals(&basis, row, &mut f, &mut scratch);
        for l in 0..bands {
            for m in -(l as i64)..=(l as i64) {
                let am = m.unsigned_abs() as usize;
                let fl = f[index(l, am as i64)];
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

/// [`project`] with a general rotation: the coefficients of L'(ω) = L(R⁻¹ω), R the rotation of
/// the unit quaternion `q` in glTF axes. Computed as the exact projection of the unrotated map
/// followed by the SH rotation [`crate::math::rotate::rotate`] (rotation commutes with the
/// exact pixel-patch integration, so nothing is lost). A pure rotation about +Y by a agrees
/// with `project(env, bands, a)` to rounding.
#[must_use]
pub fn project_quat(env: &EnvMap, bands: usize, q: DQuat) -> ShRgb {
    rotate_sh(&project(env, bands, 0.0), q)
}

/// Rotates projected coefficients: the result represents L'(ω) = L(R⁻¹ω) (see
/// [`crate::math::rotate`] for the convention).
#[must_use]
pub fn rotate_sh(sh: &ShRgb, q: DQuat) -> ShRgb {
    ShRgb {
        bands: sh.bands,
        coeffs: crate::math::rotate::rotate(&sh.coeffs, q),
    }
}

/// Per-row latitude integrals of the basis, ∫_row F_l^m(θ) sin θ dθ = ∫_row F_l^m dz, where
/// F_l^m is the latitude factor of y_l^m (K·P_l^m, with √2 for m > 0; the azimuth factor
/// cos mφ / sin mφ is integrated separately in closed form).
///
/// * Even m: F is a polynomial in z = cos θ of degree ≤ l, integrated **exactly** by
///   Gauss–Legendre in z with ⌈n/2⌉ + 1 nodes over the row's z-interval.
/// * Odd m: F = (1 − z²)^{m/2}·poly(z) has a square-root branch at the poles, so it is
///   integrated in θ instead, where F(cos θ)·sin θ is a trigonometric polynomial of degree
///   ≤ l + 1 (entire, no branch): Gauss–Legendre in θ with max(⌈n/2⌉ + 2, 8) + ⌈3.4·ω⌉ nodes,
///   ω = n·Δθ/2, Δθ = π/H, whose error is far below rounding for every row height (checked
///   against many more nodes in tests/env_layouts.rs).
#[derive(Debug, Clone)]
pub struct LatitudeRule {
    height: usize,
    /// Gauss–Legendre nodes and weights on [−1, 1] for the z rule (even m) and θ rule (odd m).
    even: (Vec<f64>, Vec<f64>),
    odd: (Vec<f64>, Vec<f64>),
}

impl LatitudeRule {
    /// The rule for rows of a `height`-row equirect map and a `bands`-band basis.
    #[must_use]
    pub fn new(bands: usize, height: usize) -> Self {
        // Odd m: the n-node Gauss–Legendre error for cos(ωx) on [−1, 1] behaves like
        // (e·ω/(8n))^{2n}; ω ≤ n_bands·Δθ/2 here, so n ≥ 8 and n ≥ 3.4·ω keep it ≲ 1e-22.
        let omega = bands as f64 * PI / (2.0 * height.max(1) as f64);
        Self::with_nodes(
            bands.div_ceil(2) + 1,
            (bands.div_ceil(2) + 2).max(8) + (3.4 * omega).ceil() as usize,
            height,
        )
    }

    /// A rule with explicit node counts (for convergence checks).
    #[must_use]
    pub fn with_nodes(even_nodes: usize, odd_nodes: usize, height: usize) -> Self {
        LatitudeRule {
            height,
            even: gauss_legendre(even_nodes.max(1)),
            odd: gauss_legendre(odd_nodes.max(1)),
        }
    }

    /// Writes ∫_row F_l^m dz into `out[index(l, m)]` for m ≥ 0 (entries for m < 0 are left 0):
    /// row `row` spans θ ∈ [row·π/H, (row+1)·π/H]. `scratch` needs n² entries.
    ///
    /// # Panics
    /// If `out` or `scratch` is shorter than the basis.
    pub fn row_integrals(&self, basis: &Basis, row: usize, out: &mut [f64], scratch: &mut [f64]) {
        let n = basis.bands();
        let out = &mut out[..basis.len()];
        out.fill(0.0);
        let h = self.height as f64;
        let dtheta = PI / h;
        let theta_c = (row as f64 + 0.5) * dtheta;
        let half = 0.5 * dtheta;
        // z-interval [cos θ1, cos θ0]: centre cos θc·cos(Δθ/2), half-width sin θc·sin(Δθ/2).
        let (zc, zh) = (theta_c.cos() * half.cos(), theta_c.sin() * half.sin());
        let (xs, ws) = &self.even;
        for (&x, &wk) in xs.iter().zip(ws) {
            let z = zc + zh * x;
            let s = ((1.0 - z) * (1.0 + z)).max(0.0).sqrt();
            basis.eval(DVec3::new(0.0, z, s), scratch);
            let wz = wk * zh;
            for l in 0..n {
                for m in (0..=l).step_by(2) {
                    let i = index(l, m as i64);
                    out[i] += wz * scratch[i];
                }
            }
        }
        if n < 2 {
            return;
        }
        let (xs, ws) = &self.odd;
        for (&x, &wk) in xs.iter().zip(ws) {
            let (s, z) = (theta_c + half * x).sin_cos();
            basis.eval(DVec3::new(0.0, z, s), scratch);
            let wt = wk * half * s;
            for l in 1..n {
                for m in (1..=l).step_by(2) {
                    let i = index(l, m as i64);
                    out[i] += wt * scratch[i];
                }
            }
        }
    }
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

    /// Independent reference: y_i(R·ω) integrated over every pixel patch by a 12×12
    /// Gauss–Legendre product rule in (θ, ψ) with the sin θ Jacobian.
    fn project_brute(env: &EnvMap, bands: usize, rotate_y_deg: f64) -> Vec<[f64; 3]> {
        let basis = Basis::new(bands);
        let (sa, ca) = rotate_y_deg.to_radians().sin_cos();
        let (xs, ws) = gauss_legendre(12);
        let mut y = vec![0.0; basis.len()];
        let mut out = vec![[0.0; 3]; basis.len()];
        let (w, h) = (env.width as f64, env.height as f64);
        for row in 0..env.height {
            for col in 0..env.width {
                let p = env.data[row * env.width + col];
                for (&xt, &wt) in xs.iter().zip(&ws) {
                    let theta = (row as f64 + 0.5 + 0.5 * xt) * PI / h;
                    for (&xp, &wp) in xs.iter().zip(&ws) {
                        let psi = ((col as f64 + 0.5 + 0.5 * xp) / w - 0.5) * TAU;
                        let (st, ct) = theta.sin_cos();
                        let d = DVec3::new(st * psi.cos(), ct, st * psi.sin());
                        let dw = 0.25 * wt * wp * (PI / h) * (TAU / w) * st;
                        // R about +Y by a: (x cos a + z sin a, y, −x sin a + z cos a).
                        let r = DVec3::new(d.x * ca + d.z * sa, d.y, -d.x * sa + d.z * ca);
                        basis.eval(r, &mut y);
                        for (o, yi) in out.iter_mut().zip(&y) {
                            for ch in 0..3 {
                                o[ch] += f64::from(p[ch]) * yi * dw;
                            }
                        }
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
