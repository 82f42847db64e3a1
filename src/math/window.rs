//! Windowing of SH coefficients against ringing (Gibbs oscillation) of truncated expansions.
//!
//! A window scales band l by σ_l ∈ [0, 1]: c'_lm = σ_l·c_lm (a zonal convolution, so it commutes
//! with rotation). Kinds and their parameter p (spec/environment.md, "Windowing"):
//!
//! | kind      | σ_l                                       | parameter            |
//! |-----------|-------------------------------------------|----------------------|
//! | `none`    | 1                                         | unused (0)           |
//! | `hann`    | ½(1 + cos(π l / W)) for l < W, else 0     | width W > 0, bands   |
//! | `lanczos` | sinc(l / W) = sin(πl/W)/(πl/W), l < W     | width W > 0, bands   |
//! | `gauss`   | exp(−λ·l(l+1))                            | λ ≥ 0 (heat kernel)  |
//! | `sloan`   | 1 / (1 + λ·l²(l+1)²)                      | λ ≥ 0                |
//!
//! `sloan` is the window of P.-P. Sloan, "Deringing Spherical Harmonics" (SIGGRAPH Asia 2017
//! Technical Briefs): the minimiser of ∫(f − g)² + λ∫(Δg)², Δ's eigenvalue being −l(l+1).
//! [`dering`] finds the weakest window of a kind (largest W, smallest λ) whose reconstruction
//! Σ σ_l c_lm y_lm is non-negative in every channel, checked on a dense spherical-Fibonacci
//! direction set refined by a local search around the lowest points.

use super::sh::{band_order, clamped_cosine_zh, Basis};
use glam::DVec3;
use std::f64::consts::PI;

/// Window family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WindowKind {
    None,
    Hann,
    Lanczos,
    Gauss,
    Sloan,
}

impl WindowKind {
    /// All kinds, in table order.
    pub const ALL: [WindowKind; 5] = [
        WindowKind::None,
        WindowKind::Hann,
        WindowKind::Lanczos,
        WindowKind::Gauss,
        WindowKind::Sloan,
    ];

    /// The CLI / extension name: `none`, `hann`, `lanczos`, `gauss`, `sloan`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            WindowKind::None => "none",
            WindowKind::Hann => "hann",
            WindowKind::Lanczos => "lanczos",
            WindowKind::Gauss => "gauss",
            WindowKind::Sloan => "sloan",
        }
    }

    /// Inverse of [`WindowKind::name`].
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// A window: kind and parameter (see the module table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub kind: WindowKind,
    pub parameter: f64,
}

impl Window {
    /// No windowing.
    pub const NONE: Window = Window {
        kind: WindowKind::None,
        parameter: 0.0,
    };

    /// Attenuation σ_l of band l.
    #[must_use]
    pub fn attenuation(&self, l: usize) -> f64 {
        let lf = l as f64;
        let p = self.parameter;
        match self.kind {
            WindowKind::None => 1.0,
            WindowKind::Hann => {
                if lf < p {
                    0.5 * (1.0 + (PI * lf / p).cos())
                } else {
                    0.0
                }
            }
            WindowKind::Lanczos => {
                if l == 0 {
                    1.0
                } else if lf < p {
                    let x = PI * lf / p;
                    x.sin() / x
                } else {
                    0.0
                }
            }
            WindowKind::Gauss => (-p * lf * (lf + 1.0)).exp(),
            WindowKind::Sloan => 1.0 / (1.0 + p * (lf * (lf + 1.0)).powi(2)),
        }
    }

    /// σ_0 … σ_{bands−1}.
    #[must_use]
    pub fn factors(&self, bands: usize) -> Vec<f64> {
        (0..bands).map(|l| self.attenuation(l)).collect()
    }

    /// Scales every coefficient (index order) by its band's attenuation, in place.
    pub fn apply<const C: usize>(&self, coeffs: &mut [[f64; C]]) {
        for (i, c) in coeffs.iter_mut().enumerate() {
            let s = self.attenuation(band_order(i).0);
            for v in c.iter_mut() {
                *v *= s;
            }
        }
    }

    /// The window of `kind` at search strength t > 0 (t → 0: no windowing; t → ∞: DC only):
    /// λ = t for gauss/sloan, W = 1 + 1/t for hann/lanczos.
    fn at_strength(kind: WindowKind, t: f64) -> Window {
        let parameter = match kind {
            WindowKind::None => 0.0,
            WindowKind::Hann | WindowKind::Lanczos => 1.0 + 1.0 / t,
            WindowKind::Gauss | WindowKind::Sloan => t,
        };
        Window { kind, parameter }
    }
}

/// Per-direction, per-band partial sums B_l(ω) = Σ_m c_lm·y_lm(ω) on a direction set, so that
/// any window's reconstruction is Σ_l σ_l·B_l(ω) (radiance) or Σ_l σ_l·Â_l·B_l(ω) (irradiance,
/// Â_l the clamped-cosine zonal coefficients) without re-evaluating the basis.
struct Probe {
    bands: usize,
    coeffs: Vec<[f64; 3]>,
    basis: Basis,
    dirs: Vec<DVec3>,
    partial: Vec<[f64; 3]>,
}

impl Probe {
    fn new(coeffs: &[[f64; 3]]) -> Self {
        let bands = coeffs.len().isqrt().max(1);
        let coeffs = coeffs[..bands * bands].to_vec();
        let n = (256 * bands * bands).max(4096);
        let mut p = Probe {
            bands,
            coeffs,
            basis: Basis::new(bands),
            dirs: Vec::new(),
            partial: Vec::new(),
        };
        for d in fibonacci_sphere(n) {
            p.push(d);
        }
        p
    }

    fn partial_sums(&self, d: DVec3, y: &mut [f64], out: &mut [[f64; 3]]) {
        self.basis.eval(d, y);
        for (l, o) in out.iter_mut().enumerate().take(self.bands) {
            let band = l * l..(l + 1) * (l + 1);
            let mut acc = [0.0; 3];
            for (c, yi) in self.coeffs[band.clone()].iter().zip(&y[band]) {
                acc[0] += c[0] * yi;
                acc[1] += c[1] * yi;
                acc[2] += c[2] * yi;
            }
            *o = acc;
        }
    }

    fn push(&mut self, d: DVec3) {
        let mut y = vec![0.0; self.bands * self.bands];
        let mut b = vec![[0.0; 3]; self.bands];
        self.partial_sums(d, &mut y, &mut b);
        self.dirs.push(d);
        self.partial.extend_from_slice(&b);
    }

    /// Band weights for radiance (σ_l) or irradiance (σ_l·Â_l).
    fn weights(&self, w: &Window, irradiance: bool) -> Vec<f64> {
        (0..self.bands)
            .map(|l| {
                let s = w.attenuation(l);
                if irradiance {
                    s * clamped_cosine_zh(l)
                } else {
                    s
                }
            })
            .collect()
    }

    /// Minimum over channels at every set direction, as (value, direction index) sorted
    /// ascending, the `k` lowest.
    fn lowest(&self, weights: &[f64], k: usize) -> Vec<(f64, usize)> {
        let mut v: Vec<(f64, usize)> = self
            .partial
            .chunks_exact(self.bands)
            .enumerate()
            .map(|(i, b)| (eval_weighted(b, weights), i))
            .collect();
        let k = k.min(v.len());
        if k == 0 {
            return Vec::new();
        }
        v.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
        v.truncate(k);
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    }

    fn min_on_set(&self, weights: &[f64]) -> f64 {
        self.partial
            .chunks_exact(self.bands)
            .map(|b| eval_weighted(b, weights))
            .fold(f64::INFINITY, f64::min)
    }

    /// Local pattern search (compass search on the tangent plane) from direction `d0`,
    /// returning the refined (minimum, direction).
    fn refine(&self, weights: &[f64], d0: DVec3) -> (f64, DVec3) {
        let mut y = vec![0.0; self.bands * self.bands];
        let mut b = vec![[0.0; 3]; self.bands];
        let mut f = |d: DVec3| {
            self.partial_sums(d, &mut y, &mut b);
            eval_weighted(&b, weights)
        };
        let mut d = d0;
        let mut best = f(d);
        let mut step = (4.0 * PI / self.dirs.len() as f64).sqrt();
        while step > 1e-9 {
            let (t, s, _) = super::sampling::frame(d);
            let mut moved = false;
            for dir in [t, -t, s, -s] {
                let cand = (d + dir * step).normalize();
                let v = f(cand);
                if v < best {
                    best = v;
                    d = cand;
                    moved = true;
                    break;
                }
            }
            if !moved {
                step *= 0.5;
            }
        }
        (best, d)
    }

    /// Minimum of the weighted reconstruction: the set minimum, refined around the 8 lowest
    /// points; refined directions that went lower are added to the set (so later searches
    /// see them). Returns the minimum over channels.
    fn min_refined(&mut self, weights: &[f64]) -> f64 {
        let start = self.lowest(weights, 8);
        let mut best = f64::INFINITY;
        let mut found = Vec::new();
        for (v, i) in start {
            let (r, d) = self.refine(weights, self.dirs[i]);
            if r < v {
                found.push(d);
            }
            best = best.min(r).min(v);
        }
        for d in found {
            self.push(d);
        }
        best
    }
}

fn eval_weighted(b: &[[f64; 3]], weights: &[f64]) -> f64 {
    let mut acc = [0.0; 3];
    for (bl, &w) in b.iter().zip(weights) {
        for ch in 0..3 {
            acc[ch] += w * bl[ch];
        }
    }
    acc[0].min(acc[1]).min(acc[2])
}

/// The `n`-point spherical Fibonacci set (glTF axes, polar axis +Y): z_k = 1 − (2k+1)/n,
/// φ_k = k·π(3 − √5).
#[must_use]
pub fn fibonacci_sphere(n: usize) -> Vec<DVec3> {
    let golden = PI * (3.0 - 5.0_f64.sqrt());
    (0..n)
        .map(|k| {
            let z = 1.0 - (2 * k + 1) as f64 / n as f64;
            let r = ((1.0 - z) * (1.0 + z)).max(0.0).sqrt();
            let (s, c) = (k as f64 * golden).sin_cos();
            DVec3::new(r * s, z, r * c)
        })
        .collect()
}

/// (minimum radiance, minimum irradiance) of the reconstruction of `coeffs` (RGB, index order,
/// n² entries), over all channels and a dense direction set (max(4096, 256·n²) spherical
/// Fibonacci points, refined by local search). Irradiance E(n) = Σ Â_l·c_lm·y_lm(n).
#[must_use]
pub fn min_reconstruction(coeffs: &[[f64; 3]]) -> (f64, f64) {
    let mut p = Probe::new(coeffs);
    let wr = p.weights(&Window::NONE, false);
    let we = p.weights(&Window::NONE, true);
    (p.min_refined(&wr), p.min_refined(&we))
}

/// [`min_reconstruction`] after applying `window`.
#[must_use]
pub fn min_reconstruction_windowed(coeffs: &[[f64; 3]], window: &Window) -> (f64, f64) {
    let mut c = coeffs.to_vec();
    window.apply(&mut c);
    min_reconstruction(&c)
}

/// The weakest window of `kind` (largest width W for hann/lanczos, smallest λ for gauss/sloan)
/// whose radiance reconstruction of `coeffs` is non-negative in every channel (Sloan 2017's
/// criterion), found by a ×1.5 geometric scan of the strength from 1e-7 and bisection to a
/// relative 1e-6 (the first feasible strength of the scan: feasibility need not be monotonic), checked on a
/// dense direction set with local refinement (see [`min_reconstruction`]). Returns
/// [`Window::NONE`] when the unwindowed reconstruction is already non-negative or `kind` is
/// `None`, and the strongest window tried (≈ DC only) when no window helps (negative DC).
#[must_use]
pub fn dering(kind: WindowKind, coeffs: &[[f64; 3]]) -> Window {
    if kind == WindowKind::None || coeffs.is_empty() {
        return Window::NONE;
    }
    let mut p = Probe::new(coeffs);
    let feasible_set = |p: &Probe, t: f64| {
        let w = p.weights(&Window::at_strength(kind, t), false);
        p.min_on_set(&w) >= 0.0
    };
    let none = p.weights(&Window::NONE, false);
    if p.min_on_set(&none) >= 0.0 && p.min_refined(&none) >= 0.0 {
        return Window::NONE;
    }
    let mut hi = 1e-9;
    for _round in 0..6 {
        // Bracket: grow the strength on a fine geometric grid (×1.5: non-negativity need not
        // be monotonic in the strength, so the first feasible grid point is taken) until the
        // set minimum is non-negative.
        let mut lo = 0.0;
        hi = 1e-7;
        while !feasible_set(&p, hi) && hi < 1e15 {
            lo = hi;
            hi *= 1.5;
        }
        if lo == 0.0 {
            lo = hi * 1e-3;
        }
        while hi / lo > 1.0 + 1e-6 {
            let mid = (lo * hi).sqrt();
            if feasible_set(&p, mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        // Verify off the set; refinement adds any lower directions it finds, then re-search.
        let w = p.weights(&Window::at_strength(kind, hi), false);
        if p.min_refined(&w) >= 0.0 || hi >= 1e15 {
            break;
        }
    }
    Window::at_strength(kind, hi)
}
