//! The shader's math and the error measured on it: shaded radiance r_c = Σ_i L_i,c·g_i
//! (spec eq. 9; eq. 13 for an RGB transfer, g_{3i+c}) and the relative RMS error of it that
//! `--tolerance`, instancing and the automatic choices compare. The one place both are written.

use crate::error::{Error, Result};

/// A stored transfer value: f32 as written to the asset, f64 as accumulated.
pub trait Coefficient: Copy {
    fn value(self) -> f64;
}

impl Coefficient for f32 {
    #[inline]
    fn value(self) -> f64 {
        f64::from(self)
    }
}

impl Coefficient for f64 {
    #[inline]
    fn value(self) -> f64 {
        self
    }
}

/// Channel `c` of Σ_i L_i,c·g_i for a one-value-per-coefficient transfer, summed in index order
/// in f64 over the coefficients both have (a lower-band transfer or environment truncates).
#[inline]
#[must_use]
pub fn shade_channel<T: Coefficient>(g: &[T], env: &[[f64; 3]], c: usize) -> f64 {
    let mut acc = 0.0;
    for (gi, l) in g.iter().zip(env) {
        acc += gi.value() * l[c];
    }
    acc
}

/// Shaded radiance (albedo 1) of one vertex: r_c = Σ_i L_i,c·g_i, or with `channels` = 3
/// r_c = Σ_i L_i,c·g_{3i+c} (eq. 13). One pass over the coefficients; each channel is summed in
/// index order in f64, so it has the bits of [`shade_channel`].
#[must_use]
pub fn shade<T: Coefficient>(g: &[T], channels: usize, env: &[[f64; 3]]) -> [f64; 3] {
    let mut acc = [0.0; 3];
    if channels == 3 {
        for (gi, l) in g.chunks_exact(3).zip(env) {
            for c in 0..3 {
                acc[c] += gi[c].value() * l[c];
            }
        }
    } else {
        for (gi, l) in g.iter().zip(env) {
            let v = gi.value();
            for c in 0..3 {
                acc[c] += v * l[c];
            }
        }
    }
    acc
}

/// Shaded radiance of a vertex whose stored values are `coeffs` transfer coefficients followed
/// by one transfer value t_j per baked light (spec eq. 25): r_c = [`shade`] of the coefficients
/// under `env`, plus Σ_j E_j,c·t_j with `lights` the lights' irradiances E_j. Without lights it
/// has the bits of [`shade`].
#[must_use]
pub fn shade_lit<T: Coefficient>(
    g: &[T],
    channels: usize,
    coeffs: usize,
    env: &[[f64; 3]],
    lights: &[[f64; 3]],
) -> [f64; 3] {
    let (sh, tail) = g.split_at(coeffs.min(g.len()));
    let mut acc = shade(sh, channels, env);
    for (t, e) in tail.iter().zip(lights) {
        let t = t.value();
        for c in 0..3 {
            acc[c] += t * e[c];
        }
    }
    acc
}

/// Squared error and squared reference of the shaded radiance, summed over vertices and colour
/// channels; sums over primitives add. [`ErrorSum::relative_rms`] is the `--tolerance` measure.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ErrorSum {
    /// Σ_v Σ_c (r_c(v) − r̂_c(v))².
    pub error2: f64,
    /// Σ_v Σ_c r_c(v)².
    pub reference2: f64,
}

impl ErrorSum {
    /// Adds another primitive's sums.
    pub fn add(&mut self, other: ErrorSum) {
        self.error2 += other.error2;
        self.reference2 += other.reference2;
    }

    /// Adds one vertex: its shaded RGB under the reference and under the other result.
    pub fn push(&mut self, reference: [f32; 3], other: [f32; 3]) {
        self.push_f64(reference.map(f64::from), other.map(f64::from));
    }

    /// [`ErrorSum::push`] of values kept in f64 (a reference that is not a stored transfer,
    /// such as the ground truth of [`crate::transfer::truth`]).
    pub fn push_f64(&mut self, reference: [f64; 3], other: [f64; 3]) {
        for (r, o) in reference.iter().zip(&other) {
            self.error2 += (r - o) * (r - o);
            self.reference2 += r * r;
        }
    }

    /// The sums over paired vertices of shaded RGB (`reference[v]` against `other[v]`).
    ///
    /// # Panics
    /// If the two lists differ in length.
    #[must_use]
    pub fn between(reference: &[[f32; 3]], other: &[[f32; 3]]) -> Self {
        assert_eq!(reference.len(), other.len(), "vertex counts differ");
        let mut sum = ErrorSum::default();
        for (r, o) in reference.iter().zip(other) {
            sum.push(*r, *o);
        }
        sum
    }

    /// √(error2 / reference2): the relative RMS error of the shaded result (0 when both are 0,
    /// infinite when only the reference is 0).
    #[must_use]
    pub fn relative_rms(&self) -> f64 {
        if self.error2 == 0.0 {
            0.0
        } else if self.reference2 == 0.0 {
            f64::INFINITY
        } else {
            (self.error2 / self.reference2).sqrt()
        }
    }
}

/// What a stored vertex vector is shaded with: the SH coefficients L_i of an environment, and
/// for each stored light value t_j the irradiance E_j it is lit with (zero for a light of
/// another environment, which does not shine in this one).
#[derive(Debug, Clone, Copy)]
pub struct Lighting<'a> {
    pub sh: &'a [[f64; 3]],
    pub lights: &'a [[f64; 3]],
}

impl<'a> Lighting<'a> {
    /// SH coefficients alone, no baked light.
    #[must_use]
    pub fn sh(sh: &'a [[f64; 3]]) -> Self {
        Lighting { sh, lights: &[] }
    }
}

/// The shaded radiance of every vertex, r_c(v) = Σ_i L_i,c g_i(v) (spec eq. 9; eq. 13 for an RGB
/// transfer, g_{3i+c}) plus Σ_j E_j,c·t_j(v) of the baked lights ([`shade_lit`]), of
/// `reference` and `other` (vertex-major, `values_per_vertex` = channels·n² coefficients and
/// one value per light each) under `lighting` (≥ n² RGB coefficients), compared.
pub fn radiance_error(
    reference: &[f32],
    other: &[f32],
    values_per_vertex: usize,
    channels: usize,
    lighting: Lighting,
) -> Result<ErrorSum> {
    let Lighting { sh: env, lights } = lighting;
    let coeffs_per_vertex = values_per_vertex.saturating_sub(lights.len());
    if !(channels == 1 || channels == 3)
        || coeffs_per_vertex == 0
        || coeffs_per_vertex % channels != 0
        || reference.len() != other.len()
        || reference.len() % values_per_vertex != 0
        || env.len() < coeffs_per_vertex / channels
    {
        return Err(Error::Internal(format!(
            "radiance_error: {} and {} values, {values_per_vertex} per vertex, {channels} channels, {} environment coefficients, {} lights",
            reference.len(),
            other.len(),
            env.len(),
            lights.len()
        )));
    }
    let mut sum = ErrorSum::default();
    let shade = |g: &[f32]| shade_lit(g, channels, coeffs_per_vertex, env, lights);
    for (a, b) in reference
        .chunks_exact(values_per_vertex)
        .zip(other.chunks_exact(values_per_vertex))
    {
        let (ra, rb) = (shade(a), shade(b));
        for c in 0..3 {
            sum.error2 += (ra[c] - rb[c]).powi(2);
            sum.reference2 += ra[c].powi(2);
        }
    }
    Ok(sum)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One pass gives each channel the bits of its own sum, and a shorter side truncates.
    #[test]
    fn shade_is_the_per_channel_sum_bit_for_bit() {
        let env: Vec<[f64; 3]> = (0..9)
            .map(|i| {
                [
                    0.1 * i as f64 + 0.3,
                    -0.7 / (i + 1) as f64,
                    1e-3 * (i * i) as f64,
                ]
            })
            .collect();
        let g: Vec<f32> = (0..9).map(|i| (i as f32 * 0.37).sin()).collect();
        let r = shade(&g, 1, &env);
        for (c, rc) in r.iter().enumerate() {
            assert_eq!(
                rc.to_bits(),
                shade_channel(&g, &env, c).to_bits(),
                "channel {c}"
            );
        }
        assert_eq!(shade(&g, 1, &env[..4]), shade(&g[..4], 1, &env));
        // RGB: channel c reads g[3i + c].
        let rgb: Vec<f64> = (0..27).map(|k| f64::from(k as u8) * 0.01).collect();
        let r = shade(&rgb, 3, &env);
        for (c, rc) in r.iter().enumerate() {
            let want: Vec<f64> = rgb.iter().skip(c).step_by(3).copied().collect();
            assert_eq!(
                rc.to_bits(),
                shade_channel(&want, &env, c).to_bits(),
                "rgb {c}"
            );
        }
    }
}
