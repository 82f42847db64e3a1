//! Real spherical harmonics with the Condon–Shortley phase, in shbake's fixed axis convention.
//!
//! Convention (spec/conventions.md, which the extension spec refers to): the polar axis is
//! glTF +Y and the basis frame's (x, y, z) are glTF's (Z, X, Y). θ is measured from +Y, φ from
//! +Z toward +X.
//!
//! y_l^m = √2·K_l^m·cos(mφ)·P_l^m(cos θ)      m > 0
//! y_l^m = √2·K_l^m·sin(−mφ)·P_l^{−m}(cos θ)  m < 0
//! y_l^0 = K_l^0·P_l^0(cos θ)
//! K_l^m = sqrt((2l+1)/(4π)·(l−|m|)!/(l+|m|)!), index i = l(l+1)+m.
//!
//! Evaluation uses the fully normalised associated-Legendre recurrence (no factorials), with
//! sin^m θ·{cos, sin}(mφ) taken as the real and imaginary parts of (x + iy)^m.

use glam::{DVec3, Vec3};

/// Largest band count the library supports (n² = 400 coefficients).
pub const MAX_BANDS: usize = 20;

/// Number of coefficients of an n-band basis: n².
#[must_use]
pub const fn num_coeffs(bands: usize) -> usize {
    bands * bands
}

/// Whether [`Basis::new`] accepts `bands` (1..=[`MAX_BANDS`]); callers validating user or file
/// input check this first and return their own typed error.
#[must_use]
pub const fn supports_bands(bands: usize) -> bool {
    bands >= 1 && bands <= MAX_BANDS
}

/// Flat index of y_l^m: i = l(l+1)+m. The only place this formula lives.
#[must_use]
pub const fn index(l: usize, m: i64) -> usize {
    ((l * (l + 1)) as i64 + m) as usize
}

/// Band l and order m of flat index i (inverse of [`index`]).
#[must_use]
pub fn band_order(i: usize) -> (usize, i64) {
    // l² ≤ i < (l+1)², exactly (integer square root, no float rounding).
    let l = i.isqrt();
    (l, i as i64 - (l * (l + 1)) as i64)
}

/// Maps a glTF direction (X, Y, Z) to the basis frame (x, y, z) = (Z, X, Y).
#[must_use]
#[inline]
pub fn to_basis_frame(d: DVec3) -> DVec3 {
    DVec3::new(d.z, d.x, d.y)
}

/// Precomputed recurrence factors for evaluating an n-band basis quickly.
#[derive(Debug, Clone)]
pub struct Basis {
    bands: usize,
    /// a_l^m = sqrt((4l²−1)/(l²−m²)), indexed by [`index`](l, m) for m ≥ 0, l ≥ m+2.
    a: Vec<f64>,
    /// b_l^m = sqrt(((l−1)²−m²)/(4(l−1)²−1)).
    b: Vec<f64>,
    /// −√((2m+1)/(2m)) for m ≥ 1 (entry 0 unused): N̄_m^m / N̄_{m−1}^{m−1}, Condon–Shortley phase.
    diag: Vec<f64>,
    /// √(2m+3): N̄_{m+1}^m / (z·N̄_m^m).
    sub: Vec<f64>,
}

impl Basis {
    /// A basis of `bands` bands.
    ///
    /// # Panics
    /// If `bands` is 0 or larger than [`MAX_BANDS`].
    #[must_use]
    pub fn new(bands: usize) -> Self {
        assert!(
            supports_bands(bands),
            "band count {bands} outside 1..={MAX_BANDS}"
        );
        let n = num_coeffs(bands);
        let mut a = vec![0.0; n];
        let mut b = vec![0.0; n];
        for l in 2..bands {
            for m in 0..=(l - 2) {
                let (lf, mf) = (l as f64, m as f64);
                a[index(l, m as i64)] = ((4.0 * lf * lf - 1.0) / (lf * lf - mf * mf)).sqrt();
                let l1 = lf - 1.0;
                b[index(l, m as i64)] = ((l1 * l1 - mf * mf) / (4.0 * l1 * l1 - 1.0)).sqrt();
            }
        }
        let diag: Vec<f64> = (0..bands)
            .map(|m| {
                let mf = m as f64;
                if m == 0 {
                    1.0
                } else {
                    -((2.0 * mf + 1.0) / (2.0 * mf)).sqrt()
                }
            })
            .collect();
        let sub: Vec<f64> = (0..bands).map(|m| (2.0 * m as f64 + 3.0).sqrt()).collect();
        Basis {
            bands,
            a,
            b,
            diag,
            sub,
        }
    }

    /// Band count n.
    #[must_use]
    pub fn bands(&self) -> usize {
        self.bands
    }

    /// Number of coefficients n².
    #[must_use]
    pub fn len(&self) -> usize {
        num_coeffs(self.bands)
    }

    /// Always false: a basis has at least one function.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Evaluates all n² basis functions at the unit glTF direction `dir` into `out`, in
    /// [`index`] order. `dir` must be unit length (it is not renormalised).
    ///
    /// # Panics
    /// If `out.len() < n²`.
    pub fn eval(&self, dir: DVec3, out: &mut [f64]) {
        let out = &mut out[..num_coeffs(self.bands)];
        self.eval_with(dir, |i, v| out[i] = v);
    }

    /// f32 fast path of [`Basis::eval`] for per-ray loops; no allocation. Bands ≤ 4 use the
    /// closed-form polynomials of spec/conventions.md in f32 (≈3× faster than the recurrence,
    /// within ~2e-7 of it); larger bases run the f64 recurrence and round once (≤ 6e-8). An f32
    /// recurrence was tried: no faster here, and its error passes 1e-6 at 12 bands.
    /// `dir` must be unit length.
    ///
    /// # Panics
    /// If `out.len() < n²`.
    pub fn eval_f32(&self, dir: Vec3, out: &mut [f32]) {
        let out = &mut out[..num_coeffs(self.bands)];
        if self.bands <= 4 {
            eval_poly_f32(self.bands, dir, out);
        } else {
            self.eval_with(dir.as_dvec3(), |i, v| out[i] = v as f32);
        }
    }

    /// The recurrence, handing each value y_i to `put(i, y_i)` (every i < n² exactly once).
    ///
    /// Fully normalised associated Legendre functions with sin^m θ factored out,
    /// N̄_l^m = K_l^m·P_l^m(z)/sin^m θ (Condon–Shortley phase included):
    /// N̄_0^0 = 1/√(4π), N̄_m^m = −√((2m+1)/(2m))·N̄_{m−1}^{m−1}, N̄_{m+1}^m = √(2m+3)·z·N̄_m^m,
    /// N̄_l^m = a_l^m·(z·N̄_{l−1}^m − b_l^m·N̄_{l−2}^m). Multiplying by Re/Im (x+iy)^m =
    /// sin^m θ·{cos, sin}(mφ) restores the sin^m θ, so nothing underflows or divides at the poles.
    #[inline]
    fn eval_with(&self, dir: DVec3, mut put: impl FnMut(usize, f64)) {
        use std::f64::consts::SQRT_2;
        let n = self.bands;
        let p = to_basis_frame(dir);
        let (x, y, z) = (p.x, p.y, p.z);
        // N̄_m^m and (x+iy)^m, advanced together over m.
        let mut pmm = 0.5 / std::f64::consts::PI.sqrt(); // N̄_0^0 = 1/√(4π)
        let (mut c, mut s) = (1.0_f64, 0.0_f64); // Re, Im of (x+iy)^m
        for m in 0..n {
            if m > 0 {
                pmm *= self.diag[m]; // includes the Condon–Shortley phase
                let c_next = c * x - s * y;
                s = c * y + s * x;
                c = c_next;
            }
            let mi = m as i64;
            let (cm, sm) = (SQRT_2 * c, SQRT_2 * s);
            let mut emit = |l: usize, val: f64| {
                if m == 0 {
                    put(index(l, 0), val);
                } else {
                    put(index(l, mi), val * cm);
                    put(index(l, -mi), val * sm);
                }
            };
            emit(m, pmm);
            if m + 1 >= n {
                continue;
            }
            let mut p_lm2 = pmm;
            let mut p_lm1 = self.sub[m] * z * pmm;
            emit(m + 1, p_lm1);
            for l in (m + 2)..n {
                let k = index(l, mi);
                let p_l = self.a[k] * (z * p_lm1 - self.b[k] * p_lm2);
                emit(l, p_l);
                p_lm2 = p_lm1;
                p_lm1 = p_l;
            }
        }
    }

    /// Convenience: evaluates into a new vector.
    #[must_use]
    pub fn eval_vec(&self, dir: DVec3) -> Vec<f64> {
        let mut v = vec![0.0; self.len()];
        self.eval(dir, &mut v);
        v
    }
}

/// Bands ≤ 4 as explicit polynomials in the basis frame (x, y, z) = glTF (Z, X, Y), in f32.
/// The constants are the exact K-factors (spec/conventions.md, table of the first 16 functions).
#[allow(clippy::excessive_precision)]
fn eval_poly_f32(bands: usize, dir: Vec3, out: &mut [f32]) {
    let (x, y, z) = (dir.z, dir.x, dir.y);
    out[0] = 0.282_094_791_773_878_14;
    if bands < 2 {
        return;
    }
    const C1: f32 = 0.488_602_511_902_919_9; // √(3/4π)
    out[1] = -C1 * y;
    out[2] = C1 * z;
    out[3] = -C1 * x;
    if bands < 3 {
        return;
    }
    const C2A: f32 = 1.092_548_430_592_079_2; // ½√(15/π)
    const C2B: f32 = 0.315_391_565_252_520_05; // ¼√(5/π)
    const C2C: f32 = 0.546_274_215_296_039_6; // ¼√(15/π)
    let (x2, y2, z2) = (x * x, y * y, z * z);
    out[4] = C2A * x * y;
    out[5] = -C2A * y * z;
    out[6] = C2B * (3.0 * z2 - 1.0);
    out[7] = -C2A * x * z;
    out[8] = C2C * (x2 - y2);
    if bands < 4 {
        return;
    }
    const C3A: f32 = 0.590_043_589_926_643_5; // ¼√(35/2π)
    const C3B: f32 = 2.890_611_442_640_554; // ½√(105/π)
    const C3C: f32 = 0.457_045_799_464_465_8; // ¼√(21/2π)
    const C3D: f32 = 0.373_176_332_590_115_4; // ¼√(7/π)
    const C3E: f32 = 1.445_305_721_320_277; // ¼√(105/π)
    let t = 5.0 * z2 - 1.0;
    out[9] = -C3A * y * (3.0 * x2 - y2);
    out[10] = C3B * x * y * z;
    out[11] = -C3C * y * t;
    out[12] = C3D * z * (5.0 * z2 - 3.0);
    out[13] = -C3C * x * t;
    out[14] = C3E * z * (x2 - y2);
    out[15] = -C3A * x * (x2 - 3.0 * y2);
}

/// Â_l = ∫ max(cos θ, 0)·P_l(cos θ)·2π d(cos θ): the zonal clamped-cosine coefficient such that
/// ∫ max(n·ω, 0)·y_lm(ω) dω = Â_l·y_lm(n) (Ramamoorthi & Hanrahan 2001, eq. 8).
/// Â_0 = π, Â_1 = 2π/3, odd l > 1 vanish, even l: 2π·(−1)^{l/2−1}/((l+2)(l−1))·C(l, l/2)/2^l.
#[must_use]
pub fn clamped_cosine_zh(l: usize) -> f64 {
    use std::f64::consts::PI;
    match l {
        0 => PI,
        1 => 2.0 * PI / 3.0,
        _ if l % 2 == 1 => 0.0,
        _ => {
            // C(l, l/2)/2^l as a running product: Π_{k=1}^{l/2} (2k−1)/(2k).
            let half = l / 2;
            let central = (1..=half).fold(1.0, |acc, k| acc * (2 * k - 1) as f64 / (2 * k) as f64);
            let sign = if half % 2 == 1 { 1.0 } else { -1.0 };
            2.0 * PI * sign / (((l + 2) * (l - 1)) as f64) * central
        }
    }
}

/// Exact unshadowed diffuse transfer for normal `n` (unit, glTF frame), ρ = 1:
/// g_lm = (1/π)·Â_l·y_lm(n).
pub fn unshadowed_transfer(basis: &Basis, n: DVec3, out: &mut [f64]) {
    basis.eval(n, out);
    for (i, g) in out.iter_mut().take(basis.len()).enumerate() {
        let (l, _) = band_order(i);
        *g *= clamped_cosine_zh(l) / std::f64::consts::PI;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_one_matches_the_convention() {
        let b = Basis::new(2);
        let d = DVec3::new(0.3, -0.5, 0.7).normalize();
        let y = b.eval_vec(d);
        let c1 = 0.488_602_511_902_919_9;
        assert!((y[index(1, 0)] - c1 * d.y).abs() < 1e-14);
        assert!((y[index(1, 1)] + c1 * d.z).abs() < 1e-14);
        assert!((y[index(1, -1)] + c1 * d.x).abs() < 1e-14);
    }

    #[test]
    fn clamped_cosine_values() {
        use std::f64::consts::PI;
        let want = [PI, 2.0 * PI / 3.0, PI / 4.0, 0.0, -PI / 24.0];
        for (l, w) in want.iter().enumerate() {
            assert!((clamped_cosine_zh(l) - w).abs() < 1e-15, "l={l}");
        }
    }
}
