//! Deterministic sample sequences: a counter-based RNG seeded per element (vertex), and point sets
//! on the unit square / sphere. Results depend on (seed, element, sample index) only, never on
//! thread scheduling.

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
}
