//! Deterministic sample sequences: a counter-based RNG seeded per element (vertex), and point sets
//! on the unit square / sphere. Results depend on (seed, element, sample index) only, never on
//! thread scheduling.
//!
//! Typical use, per vertex `v` with `n` rays:
//! `let mut rng = Rng::for_element(seed, v); unit_square(PointSet::Stratified, n, &mut rng, &mut buf);`
//! then warp each point with [`crate::math::sampling`].

use crate::math::sampling::uniform_sphere;
use glam::{DQuat, DVec2, DVec3};

/// SplitMix64 finaliser: a strong 64-bit mix (Steele et al. 2014).
#[must_use]
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A small PCG32 generator (O'Neill 2014) with its stream chosen by a hash of (seed, element).
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
    inc: u64,
}

impl Rng {
    /// The generator for `element` (e.g. a vertex index) under `seed`.
    #[must_use]
    pub fn for_element(seed: u64, element: u64) -> Self {
        let h = mix64(seed ^ mix64(element));
        let mut r = Rng {
            state: 0,
            inc: (mix64(h ^ 0xDA3E_39CB_94B9_5BDB) << 1) | 1,
        };
        r.next_u32();
        r.state = r.state.wrapping_add(h);
        r.next_u32();
        r
    }

    /// Next 32 random bits.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform f64 in [0, 1) with 32 bits of resolution.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        f64::from(self.next_u32()) * (1.0 / 4_294_967_296.0)
    }

    /// A uniform point of [0, 1)² (x drawn first).
    #[inline]
    pub fn next_dvec2(&mut self) -> DVec2 {
        let x = self.next_f64();
        DVec2::new(x, self.next_f64())
    }
}

/// Which deterministic point set to draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PointSet {
    /// Independent uniform points.
    Uniform,
    /// One jittered point per cell of the near-square equal-area grid of [`Strata`].
    Stratified,
    /// Fibonacci lattice ((i + ½)/n, frac(i/Φ)) (spherical Fibonacci once warped by
    /// [`uniform_sphere`]), randomised per element (see [`unit_square`], [`sphere`]).
    Fibonacci,
    /// The first two dimensions of Sobol's (0,2)-sequence with hash-based nested uniform (Owen)
    /// scrambling and index shuffling, one scramble per element (Burley 2020, "Practical
    /// Hash-based Owen Scrambling", JCGT 9(4)). Progressive: any prefix of 2^k points is itself
    /// a (0,k,2)-net, so rounds of samples can be added without losing stratification.
    Sobol,
}

impl PointSet {
    /// All variants, in a fixed order.
    pub const ALL: [PointSet; 4] = [
        PointSet::Uniform,
        PointSet::Stratified,
        PointSet::Fibonacci,
        PointSet::Sobol,
    ];

    /// Lower-case name (for the command line).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            PointSet::Uniform => "uniform",
            PointSet::Stratified => "stratified",
            PointSet::Fibonacci => "fibonacci",
            PointSet::Sobol => "sobol",
        }
    }

    /// Inverse of [`PointSet::name`].
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// The equal-area stratification of [0,1)² into n cells used by [`PointSet::Stratified`], for any
/// n ≥ 1: r = ⌊√n⌋ rows along x, the first n mod r rows get ⌊n/r⌋+1 columns and the others ⌊n/r⌋;
/// a row with c columns has height c/n, so every cell has area exactly 1/n (equal weights stay
/// unbiased). Through the warps, x selects cos θ and y selects φ.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Strata {
    n: usize,
    rows: usize,
    base: usize,
    extra: usize,
}

impl Strata {
    /// The stratification of n cells (n = 0 gives no cells).
    #[must_use]
    pub fn new(n: usize) -> Self {
        let rows = n.isqrt().max(1);
        Strata {
            n,
            rows,
            base: n / rows,
            extra: n % rows,
        }
    }

    /// Number of cells n.
    #[must_use]
    pub fn len(&self) -> usize {
        self.n
    }

    /// True when n = 0.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Number of rows (along x).
    #[must_use]
    pub fn rows(&self) -> usize {
        if self.n == 0 {
            0
        } else {
            self.rows
        }
    }

    /// (first cell index, column count) of `row`.
    #[must_use]
    pub fn row(&self, row: usize) -> (usize, usize) {
        let cols = self.base + usize::from(row < self.extra);
        (row * self.base + row.min(self.extra), cols)
    }

    /// Half-open bounds [lo, hi) of cell `k` (row-major; k < n).
    #[must_use]
    pub fn cell(&self, k: usize) -> (DVec2, DVec2) {
        let mut r = 0;
        while r + 1 < self.rows && self.row(r + 1).0 <= k {
            r += 1;
        }
        let (start, cols) = self.row(r);
        let col = k - start;
        let nf = self.n as f64;
        let cf = cols as f64;
        (
            DVec2::new(start as f64 / nf, col as f64 / cf),
            DVec2::new((start + cols) as f64 / nf, (col + 1) as f64 / cf),
        )
    }

    /// Calls `f` with one point per cell, in row-major cell order, jittered by `rng`. The
    /// arithmetic keeps every point strictly inside its cell's half-open bounds from
    /// [`Strata::cell`] (32-bit jitter, exact sums for n < 2²⁰).
    fn for_each_jittered(&self, rng: &mut Rng, mut f: impl FnMut(DVec2)) {
        if self.n == 0 {
            return;
        }
        let nf = self.n as f64;
        for r in 0..self.rows {
            let (start, cols) = self.row(r);
            let cf = cols as f64;
            for col in 0..cols {
                let j = rng.next_dvec2();
                f(DVec2::new(
                    (start as f64 + cf * j.x) / nf,
                    (col as f64 + j.y) / cf,
                ));
            }
        }
    }
}

/// 1/Φ = (√5 − 1)/2, the golden-ratio increment of the Fibonacci lattice.
pub(crate) const INV_GOLDEN: f64 = 0.618_033_988_749_894_8;

/// x mod 1 into [0, 1) (guarding the round-up to exactly 1).
#[inline]
pub(crate) fn wrap01(x: f64) -> f64 {
    let f = x - x.floor();
    if f >= 1.0 {
        0.0
    } else {
        f
    }
}

/// The i-th of n Fibonacci lattice points, toroidally shifted by `shift` (Cranley–Patterson).
#[inline]
fn fibonacci_point(i: usize, n: usize, shift: DVec2) -> DVec2 {
    let i = i as f64;
    DVec2::new(
        wrap01((i + 0.5) / n as f64 + shift.x),
        wrap01(i * INV_GOLDEN + shift.y),
    )
}

/// The unshifted n-point Fibonacci lattice of [0,1)²: ((i + ½)/n, frac(i/Φ)), i < n. Through
/// [`uniform_sphere`] this is the spherical Fibonacci point set (Marques et al. 2013).
pub fn fibonacci_square(n: usize, out: &mut Vec<DVec2>) {
    out.clear();
    out.extend((0..n).map(|i| fibonacci_point(i, n, DVec2::ZERO)));
}

/// n points of [0,1)² from `set`, drawn from `rng`, written into `out` (cleared first; its
/// capacity is reused, so no allocation once it is large enough).
///
/// * `Uniform`: n independent pairs.
/// * `Stratified`: one jittered point per cell of [`Strata::new`]`(n)`.
/// * `Fibonacci`: the lattice of [`fibonacci_square`] with one random toroidal shift
///   (Cranley–Patterson rotation) per call, so elements decorrelate while each keeps the
///   lattice's one-point-per-stratum structure in x.
pub fn unit_square(set: PointSet, n: usize, rng: &mut Rng, out: &mut Vec<DVec2>) {
    out.clear();
    out.reserve(n);
    match set {
        PointSet::Uniform => out.extend((0..n).map(|_| rng.next_dvec2())),
        PointSet::Stratified => Strata::new(n).for_each_jittered(rng, |p| out.push(p)),
        PointSet::Fibonacci => {
            let shift = rng.next_dvec2();
            out.extend((0..n).map(|i| fibonacci_point(i, n, shift)));
        }
        PointSet::Sobol => {
            let sobol = OwenSobol::new(rng);
            out.extend((0..n).map(|i| sobol.point(i as u32)));
        }
    }
}

/// One Owen-scrambled, shuffled 2-D Sobol' sequence (Burley 2020, listing 2): point i is
/// (scramble(sobol₀(j), s₀), scramble(sobol₁(j), s₁)) with j = scramble(i, s_shuffle).
#[derive(Debug, Clone, Copy)]
pub struct OwenSobol {
    shuffle: u32,
    seeds: [u32; 2],
}

impl OwenSobol {
    /// Draws the three scramble seeds from `rng`.
    pub fn new(rng: &mut Rng) -> Self {
        OwenSobol {
            shuffle: rng.next_u32(),
            seeds: [rng.next_u32(), rng.next_u32()],
        }
    }

    /// Point `i` of the sequence, in [0, 1)².
    #[must_use]
    pub fn point(&self, i: u32) -> DVec2 {
        let j = nested_uniform_scramble(i, self.shuffle);
        let x = nested_uniform_scramble(sobol_2d(j, 0), self.seeds[0]);
        let y = nested_uniform_scramble(sobol_2d(j, 1), self.seeds[1]);
        const INV: f64 = 1.0 / 4_294_967_296.0;
        DVec2::new(f64::from(x) * INV, f64::from(y) * INV)
    }
}

/// Dimension `dim` (0 or 1) of the unscrambled Sobol' sequence as a 32-bit fraction. Dimension 0
/// is van der Corput's radical inverse (direction numbers v_k = 2^(31−k)); dimension 1 uses the
/// primitive polynomial x + 1, v_0 = 2^31, v_k = v_(k−1) ⊕ (v_(k−1) >> 1) (Pascal's matrix mod 2).
/// These are Joe & Kuo's (2008) second dimension (s = 1, a = 0, m_1 = 1: m_k = 1, 3, 5, 15, 17,
/// 51, …), and point i is the XOR of v_k over the set bits k of i (natural order, not Gray
/// code), so the first 2^k points, and every aligned block of 2^k, form a (0,k,2)-net
/// (`tests/sampling.rs` checks the table and the net property for every shape).
#[must_use]
pub fn sobol_2d(index: u32, dim: usize) -> u32 {
    if dim == 0 {
        return index.reverse_bits();
    }
    let (mut x, mut v, mut i) = (0_u32, 1_u32 << 31, index);
    while i != 0 {
        if i & 1 == 1 {
            x ^= v;
        }
        i >>= 1;
        v ^= v >> 1;
    }
    x
}

/// Laine–Karras style hash that permutes each bit only by bits below it (Burley 2020, eq. 4's
/// improved constants), so applied to a bit-reversed value it is a nested uniform scramble.
#[inline]
fn laine_karras_permutation(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Owen's nested uniform scramble of a 32-bit fraction (Burley 2020, listing 1).
#[inline]
#[must_use]
pub fn nested_uniform_scramble(x: u32, seed: u32) -> u32 {
    laine_karras_permutation(x.reverse_bits(), seed).reverse_bits()
}

/// A uniformly distributed random rotation (Shoemake 1992, "Uniform random rotations").
pub fn random_rotation(rng: &mut Rng) -> DQuat {
    use std::f64::consts::TAU;
    let (u1, u2, u3) = (rng.next_f64(), rng.next_f64(), rng.next_f64());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let (s2, c2) = (TAU * u2).sin_cos();
    let (s3, c3) = (TAU * u3).sin_cos();
    DQuat::from_xyzw(a * s2, a * c2, b * s3, b * c3).normalize()
}

/// n unit directions on the sphere from `set` (each a sample of the uniform density 1/(4π)),
/// written into `out` (cleared first, capacity reused).
///
/// * `Uniform`, `Stratified`: the [`unit_square`] points warped by [`uniform_sphere`]
///   (stratified in (cos θ, φ) about +Z).
/// * `Fibonacci`: the spherical Fibonacci set, rotated by one [`random_rotation`] per call.
pub fn sphere(set: PointSet, n: usize, rng: &mut Rng, out: &mut Vec<DVec3>) {
    out.clear();
    out.reserve(n);
    match set {
        PointSet::Uniform => out.extend((0..n).map(|_| uniform_sphere(rng.next_dvec2()))),
        PointSet::Stratified => {
            Strata::new(n).for_each_jittered(rng, |p| out.push(uniform_sphere(p)));
        }
        PointSet::Fibonacci => {
            let q = random_rotation(rng);
            out.extend((0..n).map(|i| q * uniform_sphere(fibonacci_point(i, n, DVec2::ZERO))));
        }
        PointSet::Sobol => {
            let sobol = OwenSobol::new(rng);
            out.extend((0..n).map(|i| uniform_sphere(sobol.point(i as u32))));
        }
    }
}
