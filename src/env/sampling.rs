//! Importance sampling of an equirectangular map (Pharr, Jakob & Humphreys 2023, pbrt-v4
//! §12.5.2 "Image Infinite Lights", with exact pixel solid angles instead of the sin θ
//! Jacobian): a pixel is drawn with probability proportional to its luminance times its solid
//! angle ΔΩ ([`super::row_solid_angle`]), then a direction uniformly within the pixel's patch,
//!
//! ```text
//!   latitude λ_top = π/2 − row·π/H ──┬──────────┐   y = sin λ uniform in [sin λ_bot, sin λ_top]
//!                                    │  pixel   │   ψ uniform in the column's azimuth interval
//!   latitude λ_bot ──────────────────┴──────────┘   (dω = dy dψ, so uniform in solid angle)
//! ```
//!
//! so pdf(ω) = pmf(pixel) / ΔΩ(pixel) per steradian. This is the same piecewise-constant map
//! that [`super::project`] integrates exactly: the radiance in direction ω is the value of the
//! pixel whose patch contains ω ([`EnvSampler::radiance`]). A constant map gives the uniform
//! sphere, pdf 1/(4π), exactly.
//!
//! Pure: the random numbers are arguments.

use super::{row_solid_angle, EnvMap};
use crate::math::distribution::Distribution2D;
use glam::{DVec2, DVec3};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Rec. 709 / sRGB luminance weights of linear R, G, B.
pub const LUMINANCE: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// Luminance of a linear RGB pixel; negative and non-finite results count as 0.
#[must_use]
pub fn luminance(px: [f32; 3]) -> f64 {
    let y: f64 = px
        .iter()
        .zip(LUMINANCE)
        .map(|(&c, w)| f64::from(c) * w)
        .sum();
    if y.is_finite() && y > 0.0 {
        y
    } else {
        0.0
    }
}

/// One direction drawn by [`EnvSampler::sample`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvSample {
    /// Unit glTF direction.
    pub dir: DVec3,
    /// Its density per steradian, pmf(pixel)/ΔΩ(pixel).
    pub pdf: f64,
    /// The pixel it lies in, (col, row).
    pub pixel: (usize, usize),
}

/// The sampling distribution of one map (luminance × pixel solid angle).
#[derive(Debug, Clone)]
pub struct EnvSampler<'a> {
    map: &'a EnvMap,
    dist: Distribution2D,
    /// ΔΩ of a pixel of each row.
    solid_angle: Vec<f64>,
}

impl<'a> EnvSampler<'a> {
    /// The distribution of `map`. A map without any positive luminance samples the sphere
    /// uniformly (every pixel in proportion to its solid angle).
    ///
    /// # Panics
    /// If the map is empty or `map.data.len()` is not `width·height`.
    #[must_use]
    pub fn new(map: &'a EnvMap) -> Self {
        let (w, h) = (map.width, map.height);
        assert!(w > 0 && h > 0, "an empty map cannot be sampled");
        assert_eq!(
            map.data.len(),
            w * h,
            "EnvMap data length must be width·height"
        );
        let solid_angle: Vec<f64> = (0..h).map(|row| row_solid_angle(row, w, h)).collect();
        let mut weights: Vec<f64> = map
            .data
            .iter()
            .enumerate()
            .map(|(k, &px)| luminance(px) * solid_angle[k / w])
            .collect();
        if !weights.iter().any(|&x| x > 0.0) {
            for (k, x) in weights.iter_mut().enumerate() {
                *x = solid_angle[k / w];
            }
        }
        EnvSampler {
            map,
            dist: Distribution2D::new(&weights, w, h),
            solid_angle,
        }
    }

    /// The map sampled.
    #[must_use]
    pub fn map(&self) -> &EnvMap {
        self.map
    }

    /// A direction from u ∈ [0, 1)²: u picks the pixel, and its remainder (re-used, see
    /// [`Distribution2D::sample`]) places the direction uniformly in solid angle within it.
    #[must_use]
    pub fn sample(&self, u: DVec2) -> EnvSample {
        let ((col, row), pmf, r) = self.dist.sample(u);
        let (w, h) = (self.map.width as f64, self.map.height as f64);
        let lat_top = FRAC_PI_2 - row as f64 * PI / h;
        let lat_bot = FRAC_PI_2 - (row as f64 + 1.0) * PI / h;
        let (s_top, s_bot) = (lat_top.sin(), lat_bot.sin());
        let y = (s_top + (s_bot - s_top) * r.y).clamp(-1.0, 1.0);
        let psi = ((col as f64 + r.x) / w - 0.5) * TAU;
        let c = (1.0 - y * y).max(0.0).sqrt();
        let (sp, cp) = psi.sin_cos();
        EnvSample {
            dir: DVec3::new(c * cp, y, c * sp),
            pdf: pmf / self.solid_angle[row],
            pixel: (col, row),
        }
    }

    /// The pixel (col, row) whose patch contains the unit direction `dir` (three.js
    /// `equirectUv`, [`super::dir_to_uv`]; the poles and the seam go to the last row / column
    /// they touch).
    #[must_use]
    pub fn pixel(&self, dir: DVec3) -> (usize, usize) {
        let (w, h) = (self.map.width, self.map.height);
        let (u, v) = super::dir_to_uv(dir);
        let col = ((u * w as f64) as usize).min(w - 1);
        let row = (((1.0 - v) * h as f64).max(0.0) as usize).min(h - 1);
        (col, row)
    }

    /// Density per steradian of [`EnvSampler::sample`] at the unit direction `dir`.
    #[must_use]
    pub fn pdf(&self, dir: DVec3) -> f64 {
        self.pdf_of_pixel(self.pixel(dir))
    }

    /// Density per steradian of any direction within pixel (col, row).
    #[must_use]
    pub fn pdf_of_pixel(&self, (col, row): (usize, usize)) -> f64 {
        self.solid_angle
            .get(row)
            .map_or(0.0, |&o| self.dist.pmf(col, row) / o)
    }

    /// The map's radiance in pixel (col, row) as f64 (0 outside).
    #[must_use]
    pub fn radiance(&self, (col, row): (usize, usize)) -> [f64; 3] {
        self.map
            .get(col, row)
            .map_or([0.0; 3], |p| p.map(f64::from))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::sequence::Rng;

    fn sunny() -> EnvMap {
        crate::env::default_env(64, 32)
    }

    /// ∫ pdf dω = Σ_pixels pdf·ΔΩ = 1, and the sampled directions lie in the pixel they report
    /// with the density [`EnvSampler::pdf`] gives them.
    #[test]
    fn pdf_integrates_to_one_and_samples_stay_in_their_pixel() {
        let map = sunny();
        let s = EnvSampler::new(&map);
        let mut integral = 0.0;
        for row in 0..map.height {
            for col in 0..map.width {
                integral +=
                    s.pdf_of_pixel((col, row)) * row_solid_angle(row, map.width, map.height);
            }
        }
        assert!((integral - 1.0).abs() < 1e-12, "{integral}");
        let mut rng = Rng::for_element(3, 1);
        for _ in 0..20_000 {
            let e = s.sample(rng.next_dvec2());
            assert!((e.dir.length() - 1.0).abs() < 1e-12);
            assert_eq!(s.pixel(e.dir), e.pixel, "{:?}", e.dir);
            assert!((s.pdf(e.dir) - e.pdf).abs() <= 1e-12 * e.pdf);
        }
    }

    /// A constant map is the uniform sphere, pdf 1/(4π), in every pixel; the samples' mean
    /// direction is 0 and their mean y² is 1/3, as for uniform directions.
    #[test]
    fn a_constant_map_samples_the_sphere_uniformly() {
        let map = EnvMap::constant(48, 24, [0.5, 2.0, 1.0]);
        let s = EnvSampler::new(&map);
        let u = 1.0 / (4.0 * PI);
        for row in 0..24 {
            for col in [0, 17, 47] {
                let p = s.pdf_of_pixel((col, row));
                assert!((p - u).abs() < 1e-13 * u, "{col},{row}: {p}");
            }
        }
        let n = 100_000;
        let mut rng = Rng::for_element(9, 0);
        let (mut mean, mut y2) = (DVec3::ZERO, 0.0);
        for _ in 0..n {
            let e = s.sample(rng.next_dvec2());
            mean += e.dir;
            y2 += e.dir.y * e.dir.y;
        }
        let sd = (1.0 / (3.0 * n as f64)).sqrt();
        assert!((mean / n as f64).abs().max_element() < 5.0 * sd, "{mean}");
        // Var(y²) for uniform y is 4/45.
        let y2 = y2 / n as f64;
        assert!(
            (y2 - 1.0 / 3.0).abs() < 5.0 * (4.0 / 45.0 / n as f64).sqrt(),
            "{y2}"
        );
    }

    /// The histogram of sampled pixels matches luminance × ΔΩ: the sun's pixels receive their
    /// share of samples (binomial, 5 standard deviations), and a pixel of the ground its.
    #[test]
    fn the_histogram_follows_luminance_times_solid_angle() {
        let map = sunny();
        let s = EnvSampler::new(&map);
        let (w, h) = (map.width, map.height);
        let weight = |col: usize, row: usize| {
            luminance(map.data[row * w + col]) * row_solid_angle(row, w, h)
        };
        let total: f64 = (0..h)
            .flat_map(|r| (0..w).map(move |c| (c, r)))
            .map(|(c, r)| weight(c, r))
            .sum();
        let n = 200_000;
        let mut count = vec![0_u32; w * h];
        let mut rng = Rng::for_element(5, 2);
        for _ in 0..n {
            let (c, r) = s.sample(rng.next_dvec2()).pixel;
            count[r * w + c] += 1;
        }
        let sun = s.pixel(crate::env::default::SUN_DIR);
        let ground = (10, h - 3);
        for (c, r) in [sun, ground, (0, 0), (w / 2, h / 2)] {
            let p = weight(c, r) / total;
            let sd = (n as f64 * p * (1.0 - p)).sqrt();
            let got = f64::from(count[r * w + c]);
            assert!(
                (got - n as f64 * p).abs() <= 5.0 * sd + 1e-9,
                "{c},{r}: {got} vs {}",
                n as f64 * p
            );
        }
        assert!(weight(sun.0, sun.1) / total > 0.05, "the sun dominates");
    }
}
