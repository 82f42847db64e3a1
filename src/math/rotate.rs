//! Rotation of real SH coefficients by the Ivanic–Ruedenberg recurrences (J. Ivanic and
//! K. Ruedenberg, "Rotation Matrices for Real Spherical Harmonics. Direct Determination by
//! Recursion", J. Phys. Chem. 100 (1996) 6342, with the additions and corrections of
//! J. Phys. Chem. A 102 (1998) 9099).
//!
//! Convention (spec/environment.md, "Rotation"): for the rotation R of a unit quaternion q in
//! glTF axes, the band-l block M^l satisfies
//!
//! Σ_n M^l_{mn}·y_l^n(ω) = y_l^m(R·ω)   for every unit ω,
//!
//! so the coefficients of the rotated function f'(ω) = f(R⁻¹ω) are c' = M·c
//! (c'_i = ∫ f(R⁻¹ω) y_i(ω) dω = ∫ f(ω) y_i(Rω) dω = Σ_j M_ij c_j), and M(q1 q2) = M(q1)·M(q2).
//!
//! Band 1 is derived from the basis convention: with y_1^{−1}, y_1^0, y_1^1 = C·(−X, Y, −Z) in
//! glTF axes (basis frame (x, y, z) = glTF (Z, X, Y), Condon–Shortley phase),
//! y_1(Rω) = S·R·S·y_1(ω), S = diag(−1, 1, −1) on the glTF rows (X, Y, Z) ↔ m = (−1, 0, 1), so
//! M^1_{ab} = s_a·s_b·R_{g(a) g(b)}. The recurrence builds every higher band from M^1 and M^{l−1};
//! it is covariant under the sign change y_l^m → (−1)^m y_l^m (every term of M^l_{mn} carries
//! the parity of m + n), so it holds in the Condon–Shortley basis as well as in Ivanic's.

use glam::{DMat3, DQuat};

/// One band's rotation block, (2l+1)×(2l+1), row-major with centred indices m, n ∈ [−l, l].
#[derive(Debug, Clone, PartialEq)]
pub struct BandMatrix {
    l: usize,
    data: Vec<f64>,
}

impl BandMatrix {
    /// Band index l.
    #[must_use]
    pub fn band(&self) -> usize {
        self.l
    }

    /// Side 2l + 1.
    #[must_use]
    pub fn size(&self) -> usize {
        2 * self.l + 1
    }

    /// Element M_{mn} with centred indices (|m|, |n| ≤ l).
    ///
    /// # Panics
    /// If |m| or |n| exceeds l.
    #[must_use]
    pub fn get(&self, m: i64, n: i64) -> f64 {
        let l = self.l as i64;
        assert!(
            m.abs() <= l && n.abs() <= l,
            "index ({m}, {n}) outside band {l}"
        );
        self.data[((m + l) * (2 * l + 1) + (n + l)) as usize]
    }

    /// The row-major entries, row m + l, column n + l.
    #[must_use]
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    fn set(&mut self, m: i64, n: i64, v: f64) {
        let l = self.l as i64;
        self.data[((m + l) * (2 * l + 1) + (n + l)) as usize] = v;
    }
}

/// The band blocks M^0 … M^{bands−1} of the rotation `q` (glTF axes; normalised here), in the
/// convention of the module docs. `bands = 0` gives an empty list.
#[must_use]
pub fn rotation_matrices(q: DQuat, bands: usize) -> Vec<BandMatrix> {
    let mut out: Vec<BandMatrix> = Vec::with_capacity(bands);
    if bands == 0 {
        return out;
    }
    out.push(BandMatrix {
        l: 0,
        data: vec![1.0],
    });
    if bands == 1 {
        return out;
    }
    let r = DMat3::from_quat(q.normalize());
    // m = −1, 0, 1 ↔ glTF X, Y, Z with signs s = (−1, 1, −1).
    let axis = [0usize, 1, 2];
    let sign = [-1.0, 1.0, -1.0];
    let mut m1 = BandMatrix {
        l: 1,
        data: vec![0.0; 9],
    };
    for a in 0..3 {
        for b in 0..3 {
            // glam is column-major: R_ij = col(j)[i].
            let rij = r.col(axis[b])[axis[a]];
            m1.set(a as i64 - 1, b as i64 - 1, sign[a] * sign[b] * rij);
        }
    }
    out.push(m1);
    for l in 2..bands {
        let next = band_from_recurrence(l, &out[1], &out[l - 1]);
        out.push(next);
    }
    out
}

/// Ivanic–Ruedenberg (1996, Table 2 with the 1998 corrections): M^l_{mn} = u·U + v·V + w·W.
fn band_from_recurrence(l: usize, r1: &BandMatrix, prev: &BandMatrix) -> BandMatrix {
    let li = l as i64;
    let mut m = BandMatrix {
        l,
        data: vec![0.0; (2 * l + 1) * (2 * l + 1)],
    };
    // P(i, a, b) = R1_{i,0}·Rprev_{a,b} for |b| < l, and the two-term edges for b = ±l.
    let p = |i: i64, a: i64, b: i64| -> f64 {
        if b == li {
            r1.get(i, 1) * prev.get(a, li - 1) - r1.get(i, -1) * prev.get(a, -li + 1)
        } else if b == -li {
            r1.get(i, 1) * prev.get(a, -li + 1) + r1.get(i, -1) * prev.get(a, li - 1)
        } else {
            r1.get(i, 0) * prev.get(a, b)
        }
    };
    for mm in -li..=li {
        for n in -li..=li {
            let d = i64::from(mm == 0);
            let denom = if n.abs() == li {
                (2 * li) * (2 * li - 1)
            } else {
                (li + n) * (li - n)
            } as f64;
            let am = mm.abs();
            // Integer products under the square roots: exactly zero when the term vanishes.
            let u_num = (li + mm) * (li - mm);
            let v_num = (1 + d) * (li + am - 1) * (li + am);
            let w_num = (li - am - 1) * (li - am);
            let mut val = 0.0;
            if u_num != 0 {
                val += (u_num as f64 / denom).sqrt() * p(0, mm, n);
            }
            if v_num != 0 {
                let v = 0.5 * (v_num as f64 / denom).sqrt() * (1 - 2 * d) as f64;
                let vv = if mm == 0 {
                    p(1, 1, n) + p(-1, -1, n)
                } else if mm > 0 {
                    let d1 = f64::from(u8::from(mm == 1));
                    p(1, mm - 1, n) * (1.0 + d1).sqrt() - p(-1, -mm + 1, n) * (1.0 - d1)
                } else {
                    let d1 = f64::from(u8::from(mm == -1));
                    p(1, mm + 1, n) * (1.0 - d1) + p(-1, -mm - 1, n) * (1.0 + d1).sqrt()
                };
                val += v * vv;
            }
            if w_num != 0 && mm != 0 {
                let w = -0.5 * (w_num as f64 / denom).sqrt();
                let ww = if mm > 0 {
                    p(1, mm + 1, n) + p(-1, -mm - 1, n)
                } else {
                    p(1, mm - 1, n) - p(-1, -mm + 1, n)
                };
                val += w * ww;
            }
            m.set(mm, n, val);
        }
    }
    m
}

/// Applies band blocks to coefficients with `C` channels in [`crate::math::sh::index`] order:
/// out_i = Σ_j M_ij·c_j within each band. Bands beyond `blocks` are copied unchanged.
#[must_use]
pub fn apply<const C: usize>(blocks: &[BandMatrix], coeffs: &[[f64; C]]) -> Vec<[f64; C]> {
    let mut out = coeffs.to_vec();
    for b in blocks {
        let l = b.l;
        let (start, size) = (l * l, 2 * l + 1);
        let Some(src) = coeffs.get(start..start + size) else {
            break;
        };
        for (row, o) in out[start..start + size].iter_mut().enumerate() {
            let mut acc = [0.0; C];
            for (col, c) in src.iter().enumerate() {
                let mij = b.data[row * size + col];
                for ch in 0..C {
                    acc[ch] += mij * c[ch];
                }
            }
            *o = acc;
        }
    }
    out
}

/// Coefficients of f'(ω) = f(R⁻¹ω) from those of f (`coeffs.len()` = n² for some n; a
/// trailing partial band is copied unchanged), R the rotation of `q` in glTF axes.
#[must_use]
pub fn rotate<const C: usize>(coeffs: &[[f64; C]], q: DQuat) -> Vec<[f64; C]> {
    let bands = coeffs.len().isqrt();
    apply(&rotation_matrices(q, bands), coeffs)
}

/// The rotation of `--env-rotate RX,RY,RZ`: degrees about the glTF X, Y and Z axes
/// (right-handed), applied X first, then Y, then Z: q = q_Z·q_Y·q_X.
#[must_use]
pub fn quat_from_euler_xyz_deg(rx: f64, ry: f64, rz: f64) -> DQuat {
    DQuat::from_rotation_z(rz.to_radians())
        * DQuat::from_rotation_y(ry.to_radians())
        * DQuat::from_rotation_x(rx.to_radians())
}
