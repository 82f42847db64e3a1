//! Piecewise-constant distributions over a list and over a grid of non-negative weights, sampled
//! by inverting their cumulative sums (Pharr, Jakob & Humphreys 2023, pbrt-v4 §A.4.1
//! "PiecewiseConstant1D" and §A.4.2 "PiecewiseConstant2D", here over discrete cells): a 2D grid
//! is a marginal distribution over rows and one conditional distribution over the columns of
//! each row, pmf(col, row) = p(row)·p(col | row).
//!
//! Pure: the random numbers are arguments, and every sum runs in a fixed order in f64, so a
//! distribution and its samples depend only on the weights and u.

use glam::DVec2;

/// The largest f64 below 1, where remapped random numbers are clamped (they stay in [0, 1)).
const ONE_MINUS_EPSILON: f64 = 1.0 - f64::EPSILON / 2.0;

/// A distribution over cells 0…n−1 with probability proportional to their weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Distribution1D {
    /// cdf[i] = Σ_{j<i} w_j / Σ w (n + 1 entries, cdf[0] = 0, cdf[n] = 1).
    cdf: Vec<f64>,
    /// Σ w over the cells (after non-finite and negative weights were set to 0).
    total: f64,
}

impl Distribution1D {
    /// The distribution of `weights`; a non-finite or negative weight counts as 0. When every
    /// weight is 0 the distribution is uniform (so it can always be sampled), and
    /// [`Distribution1D::total`] is 0.
    #[must_use]
    pub fn new(weights: &[f64]) -> Self {
        let clean = |w: f64| if w.is_finite() && w > 0.0 { w } else { 0.0 };
        let mut cdf = Vec::with_capacity(weights.len() + 1);
        cdf.push(0.0);
        let mut sum = 0.0;
        for &w in weights {
            sum += clean(w);
            cdf.push(sum);
        }
        let n = weights.len();
        if sum > 0.0 && sum.is_finite() {
            for c in &mut cdf[1..] {
                *c /= sum;
            }
        } else {
            for (i, c) in cdf.iter_mut().enumerate() {
                *c = i as f64 / n.max(1) as f64;
            }
            sum = 0.0;
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        Distribution1D { cdf, total: sum }
    }

    /// Number of cells.
    #[must_use]
    pub fn len(&self) -> usize {
        self.cdf.len() - 1
    }

    /// True without cells.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Σ of the (cleaned) weights; 0 when the distribution fell back to uniform.
    #[must_use]
    pub fn total(&self) -> f64 {
        self.total
    }

    /// Probability of cell `i` (0 outside).
    #[must_use]
    pub fn pmf(&self, i: usize) -> f64 {
        match (self.cdf.get(i), self.cdf.get(i + 1)) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// The cell i with cdf[i] ≤ u < cdf[i + 1] for u ∈ [0, 1) (a cell of probability 0 is never
    /// returned), its probability, and u remapped uniformly into [0, 1) within the cell,
    /// (u − cdf[i]) / pmf(i), for reuse as a fresh random number.
    ///
    /// # Panics
    /// If the distribution has no cells.
    #[must_use]
    pub fn sample(&self, u: f64) -> (usize, f64, f64) {
        let n = self.len();
        assert!(n > 0, "sampling an empty distribution");
        let u = u.clamp(0.0, ONE_MINUS_EPSILON);
        // Largest i with cdf[i] ≤ u: the first cdf entry above u is cdf[i + 1].
        let i = (self.cdf.partition_point(|&c| c <= u) - 1).min(n - 1);
        let p = self.pmf(i);
        let r = if p > 0.0 {
            ((u - self.cdf[i]) / p).clamp(0.0, ONE_MINUS_EPSILON)
        } else {
            0.0
        };
        (i, p, r)
    }
}

/// A distribution over the cells of a `width`×`height` grid (row-major weights), sampled row
/// first: pmf(col, row) = p(row)·p(col | row), p(row) ∝ Σ of the row's weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Distribution2D {
    width: usize,
    /// p(col | row) of each row.
    rows: Vec<Distribution1D>,
    /// p(row).
    marginal: Distribution1D,
}

impl Distribution2D {
    /// The distribution of `weights[row·width + col]` (see [`Distribution1D::new`] for
    /// non-finite, negative and all-zero weights).
    ///
    /// # Panics
    /// If `weights.len()` is not `width·height` or the grid has no cells.
    #[must_use]
    pub fn new(weights: &[f64], width: usize, height: usize) -> Self {
        assert_eq!(
            weights.len(),
            width * height,
            "weights must be width·height"
        );
        assert!(width > 0 && height > 0, "an empty grid has no distribution");
        let rows: Vec<Distribution1D> = weights
            .chunks_exact(width)
            .map(Distribution1D::new)
            .collect();
        let sums: Vec<f64> = rows.iter().map(Distribution1D::total).collect();
        Distribution2D {
            width,
            marginal: Distribution1D::new(&sums),
            rows,
        }
    }

    /// Columns of the grid.
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows of the grid.
    #[must_use]
    pub fn height(&self) -> usize {
        self.rows.len()
    }

    /// Σ of every (cleaned) weight.
    #[must_use]
    pub fn total(&self) -> f64 {
        self.marginal.total()
    }

    /// Probability of cell (`col`, `row`) (0 outside).
    #[must_use]
    pub fn pmf(&self, col: usize, row: usize) -> f64 {
        self.rows
            .get(row)
            .map_or(0.0, |r| self.marginal.pmf(row) * r.pmf(col))
    }

    /// A cell drawn from u ∈ [0, 1)²: u.y picks the row from the marginal, u.x the column
    /// within it. Returns (col, row), the cell's probability and u remapped uniformly into the
    /// cell, [0, 1)² (x across the columns, y across the rows).
    #[must_use]
    pub fn sample(&self, u: DVec2) -> ((usize, usize), f64, DVec2) {
        let (row, p_row, ry) = self.marginal.sample(u.y);
        let (col, p_col, rx) = self.rows[row].sample(u.x);
        ((col, row), p_row * p_col, DVec2::new(rx, ry))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::sequence::Rng;

    #[test]
    fn one_dimension_inverts_the_cdf_and_skips_empty_cells() {
        let d = Distribution1D::new(&[1.0, 0.0, 3.0, f64::NAN, -2.0, 4.0]);
        assert_eq!(d.len(), 6);
        assert_eq!(d.total(), 8.0);
        let pmf: Vec<f64> = (0..7).map(|i| d.pmf(i)).collect();
        assert_eq!(pmf, [0.125, 0.0, 0.375, 0.0, 0.0, 0.5, 0.0]);
        // Boundaries: u = 1/8 starts cell 2 (cell 1 is empty), u = 1/2 starts cell 5.
        assert_eq!(d.sample(0.0), (0, 0.125, 0.0));
        assert_eq!(d.sample(0.125), (2, 0.375, 0.0));
        assert_eq!(d.sample(0.5).0, 5);
        let (i, _, r) = d.sample(0.75);
        assert_eq!(i, 5);
        assert!((r - 0.5).abs() < 1e-15, "{r}");
        let (i, _, r) = d.sample(1.0);
        assert!(i == 5 && r < 1.0);
        // Nothing positive: uniform, total 0.
        let z = Distribution1D::new(&[0.0, 0.0, 0.0, 0.0]);
        assert_eq!((z.total(), z.pmf(3)), (0.0, 0.25));
        assert_eq!(z.sample(0.6).0, 2);
    }

    /// The histogram of 200 000 samples matches the target pmf cell by cell within 5 standard
    /// deviations of a binomial count, and the remapped numbers are uniform within their cell.
    #[test]
    fn two_dimension_histogram_matches_the_weights() {
        let (w, h) = (7, 5);
        let weights: Vec<f64> = (0..w * h)
            .map(|k| {
                if k % 11 == 3 {
                    0.0
                } else {
                    1.0 + (k * k % 13) as f64
                }
            })
            .collect();
        let d = Distribution2D::new(&weights, w, h);
        let total: f64 = weights.iter().sum();
        assert!((d.total() - total).abs() < 1e-12);
        let mut rng = Rng::for_element(7, 0);
        let n = 200_000;
        let mut count = vec![0_u32; w * h];
        let mut remapped = [0.0_f64; 2];
        for _ in 0..n {
            let ((c, r), p, u) = d.sample(rng.next_dvec2());
            assert!((p - weights[r * w + c] / total).abs() < 1e-12);
            assert!((0.0..1.0).contains(&u.x) && (0.0..1.0).contains(&u.y));
            count[r * w + c] += 1;
            remapped[0] += u.x;
            remapped[1] += u.y;
        }
        for (k, &c) in count.iter().enumerate() {
            let p = weights[k] / total;
            assert!((d.pmf(k % w, k / w) - p).abs() < 1e-12);
            let sd = (n as f64 * p * (1.0 - p)).sqrt();
            let diff = (f64::from(c) - n as f64 * p).abs();
            assert!(diff <= 5.0 * sd + 1e-9, "cell {k}: {c} vs {}", n as f64 * p);
        }
        // The mean of a uniform [0, 1) variable is ½ ± 1/√(12n).
        for m in remapped {
            let mean = m / n as f64;
            assert!(
                (mean - 0.5).abs() < 5.0 / (12.0 * n as f64).sqrt(),
                "{mean}"
            );
        }
    }
}
