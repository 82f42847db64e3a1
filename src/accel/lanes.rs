//! The lane abstraction of the vectorised traversals: a register of 8 (or, on AVX-512, 16)
//! f32 lanes ([`Lanes`]), the 8-lane comparisons and reductions the 8-lane ray stream needs
//! ([`Lanes8`]), and the triangle test written once over it ([`PackTerms`]).
//!
//! Three registers implement it: `__m256` (AVX/AVX2), `__m512` (AVX-512F, holding the 8 lanes
//! twice) and [`F8`], plain Rust arrays that the compiler vectorises for whatever the target
//! has (SSE2, NEON, …). Every implementation does IEEE single-precision operations lane by lane
//! with no fused multiply-add, so all of them answer bit for bit like the scalar Möller–Trumbore
//! test ([`super::Accel::intersect`]).

use super::binning::GROUP;
use super::{TriPack, BARY_SLACK, SIGN_BIT};
use glam::Vec3A;

/// A register of [`PackTerms`]: the lane-wise operations its set-up needs, and a load of one
/// 8-float [`TriPack`] row (into both halves of a 16-lane register: `vbroadcastf64x4`, a pure
/// load, so the 16-lane terms cost no more operations than the 8-lane ones).
pub(super) trait Lanes: Copy {
    /// # Safety
    /// The CPU must support the register's instructions (AVX for `__m256`, AVX-512F for
    /// `__m512`; none for [`F8`]).
    unsafe fn row(r: &[f32; 8]) -> Self;
    /// # Safety
    /// As [`Lanes::row`].
    unsafe fn splat(x: f32) -> Self;
    /// # Safety
    /// As [`Lanes::row`].
    unsafe fn add(self, b: Self) -> Self;
    /// # Safety
    /// As [`Lanes::row`].
    unsafe fn sub(self, b: Self) -> Self;
    /// # Safety
    /// As [`Lanes::row`].
    unsafe fn mul(self, b: Self) -> Self;
}

/// An 8-lane register with the comparisons, reductions and the lane-to-ray transpose of the
/// 8-lane ray stream ([`super::Accel::stream8`]) and the 8-lane triangle test
/// ([`PackTerms::hits`]). Comparisons are ordered (false when either side is NaN), as Rust's
/// `<`, `<=`, `>=`, `>` and `==` on f32.
pub(super) trait Lanes8: Lanes {
    /// A lane mask, the result of a comparison.
    type Mask: Copy;
    /// # Safety
    /// As [`Lanes::row`] (all methods of this trait).
    unsafe fn min(self, b: Self) -> Self;
    /// # Safety
    unsafe fn max(self, b: Self) -> Self;
    /// |x| (sign bit cleared).
    /// # Safety
    unsafe fn abs(self) -> Self;
    /// The sign bit of each lane of `s` xor-ed into `self` (exact: x or −x).
    /// # Safety
    unsafe fn flip_by(self, s: Self) -> Self;
    /// # Safety
    unsafe fn lt(self, b: Self) -> Self::Mask;
    /// # Safety
    unsafe fn le(self, b: Self) -> Self::Mask;
    /// # Safety
    unsafe fn gt(self, b: Self) -> Self::Mask;
    /// # Safety
    unsafe fn ge(self, b: Self) -> Self::Mask;
    /// # Safety
    unsafe fn eq(self, b: Self) -> Self::Mask;
    /// # Safety
    unsafe fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// The mask as bits: bit i set when lane i is.
    /// # Safety
    unsafe fn bits(m: Self::Mask) -> u32;
    /// min(self, b) in the lanes of `m`, self elsewhere.
    /// # Safety
    unsafe fn min_where(self, m: Self::Mask, b: Self) -> Self;
    /// The lanes as an array.
    /// # Safety
    unsafe fn store(self) -> [f32; 8];
    /// The child masks of a node from the rays' ones: bit r of entry i is bit i of `k[r]`
    /// (a 64 × 8 bit-matrix transpose).
    /// # Safety
    unsafe fn transpose(k: &[u8; GROUP]) -> [u64; 8] {
        transpose_bytes(k)
    }
}

/// [`Lanes8::transpose`] in plain integer arithmetic: eight 8 × 8 bit-matrix transposes
/// (Warren, "Hacker's Delight", 2nd ed., §7-3), skipping blocks of 8 rays with no entry.
#[inline(always)]
pub(super) fn transpose_bytes(k: &[u8; GROUP]) -> [u64; 8] {
    let mut out = [0_u64; 8];
    for (blk, b) in k.chunks_exact(8).enumerate() {
        let mut x = u64::from_le_bytes(b.try_into().expect("8 bytes"));
        if x == 0 {
            continue;
        }
        // Bit 8j + i (ray j, child i) moves to 8i + j.
        let t = (x ^ (x >> 7)) & 0x00AA_00AA_00AA_00AA;
        x ^= t ^ (t << 7);
        let t = (x ^ (x >> 14)) & 0x0000_CCCC_0000_CCCC;
        x ^= t ^ (t << 14);
        let t = (x ^ (x >> 28)) & 0x0000_0000_F0F0_F0F0;
        x ^= t ^ (t << 28);
        for (i, o) in out.iter_mut().enumerate() {
            *o |= ((x >> (8 * i)) & 0xFF) << (8 * blk);
        }
    }
    out
}

/// Eight f32 lanes in plain Rust: the portable register. Each operation is a loop over the
/// lanes, which the compiler turns into the target's vector instructions where it has them.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub(super) struct F8(pub(super) [f32; 8]);

impl F8 {
    #[inline(always)]
    fn zip(self, b: F8, f: impl Fn(f32, f32) -> f32) -> F8 {
        F8(std::array::from_fn(|i| f(self.0[i], b.0[i])))
    }

    #[inline(always)]
    fn cmp(self, b: F8, f: impl Fn(f32, f32) -> bool) -> [u32; 8] {
        std::array::from_fn(|i| if f(self.0[i], b.0[i]) { u32::MAX } else { 0 })
    }
}

impl Lanes for F8 {
    #[inline(always)]
    unsafe fn row(r: &[f32; 8]) -> Self {
        F8(*r)
    }
    #[inline(always)]
    unsafe fn splat(x: f32) -> Self {
        F8([x; 8])
    }
    #[inline(always)]
    unsafe fn add(self, b: Self) -> Self {
        self.zip(b, |x, y| x + y)
    }
    #[inline(always)]
    unsafe fn sub(self, b: Self) -> Self {
        self.zip(b, |x, y| x - y)
    }
    #[inline(always)]
    unsafe fn mul(self, b: Self) -> Self {
        self.zip(b, |x, y| x * y)
    }
}

impl Lanes8 for F8 {
    /// All ones or all zeros per lane, so masks combine with plain ands.
    type Mask = [u32; 8];
    #[inline(always)]
    unsafe fn min(self, b: Self) -> Self {
        // The x86 rule (b unless x < b): the products compared here are never NaN.
        self.zip(b, |x, y| if x < y { x } else { y })
    }
    #[inline(always)]
    unsafe fn max(self, b: Self) -> Self {
        self.zip(b, |x, y| if x > y { x } else { y })
    }
    #[inline(always)]
    unsafe fn abs(self) -> Self {
        F8(self.0.map(|x| f32::from_bits(x.to_bits() & !SIGN_BIT)))
    }
    #[inline(always)]
    unsafe fn flip_by(self, s: Self) -> Self {
        self.zip(s, |x, s| {
            f32::from_bits(x.to_bits() ^ (s.to_bits() & SIGN_BIT))
        })
    }
    #[inline(always)]
    unsafe fn lt(self, b: Self) -> Self::Mask {
        self.cmp(b, |x, y| x < y)
    }
    #[inline(always)]
    unsafe fn le(self, b: Self) -> Self::Mask {
        self.cmp(b, |x, y| x <= y)
    }
    #[inline(always)]
    unsafe fn gt(self, b: Self) -> Self::Mask {
        self.cmp(b, |x, y| x > y)
    }
    #[inline(always)]
    unsafe fn ge(self, b: Self) -> Self::Mask {
        self.cmp(b, |x, y| x >= y)
    }
    #[inline(always)]
    unsafe fn eq(self, b: Self) -> Self::Mask {
        self.cmp(b, |x, y| x == y)
    }
    #[inline(always)]
    unsafe fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        std::array::from_fn(|i| a[i] & b[i])
    }
    #[inline(always)]
    unsafe fn bits(m: Self::Mask) -> u32 {
        (0..8).fold(0, |acc, i| acc | (m[i] >> 31) << i)
    }
    #[inline(always)]
    unsafe fn min_where(self, m: Self::Mask, b: Self) -> Self {
        F8(std::array::from_fn(|i| {
            let (x, y) = (self.0[i], b.0[i]);
            if m[i] != 0 && y < x {
                y
            } else {
                x
            }
        }))
    }
    #[inline(always)]
    unsafe fn store(self) -> [f32; 8] {
        self.0
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Lanes, Lanes8, GROUP};
    use std::arch::x86_64::*;

    impl Lanes for __m256 {
        #[inline(always)]
        unsafe fn row(r: &[f32; 8]) -> Self {
            // SAFETY: AVX is available (caller's contract); the row is 8 floats.
            unsafe { _mm256_loadu_ps(r.as_ptr()) }
        }
        #[inline(always)]
        unsafe fn splat(x: f32) -> Self {
            // SAFETY: AVX is available (caller's contract).
            unsafe { _mm256_set1_ps(x) }
        }
        #[inline(always)]
        unsafe fn add(self, b: Self) -> Self {
            // SAFETY: AVX is available (caller's contract).
            unsafe { _mm256_add_ps(self, b) }
        }
        #[inline(always)]
        unsafe fn sub(self, b: Self) -> Self {
            // SAFETY: AVX is available (caller's contract).
            unsafe { _mm256_sub_ps(self, b) }
        }
        #[inline(always)]
        unsafe fn mul(self, b: Self) -> Self {
            // SAFETY: AVX is available (caller's contract).
            unsafe { _mm256_mul_ps(self, b) }
        }
    }

    // SAFETY (every method): AVX is available (caller's contract); `transpose` needs AVX2,
    // which only the AVX2 stream calls it with.
    impl Lanes8 for __m256 {
        type Mask = __m256;
        #[inline(always)]
        unsafe fn min(self, b: Self) -> Self {
            unsafe { _mm256_min_ps(self, b) }
        }
        #[inline(always)]
        unsafe fn max(self, b: Self) -> Self {
            unsafe { _mm256_max_ps(self, b) }
        }
        #[inline(always)]
        unsafe fn abs(self) -> Self {
            unsafe { _mm256_andnot_ps(_mm256_set1_ps(-0.0), self) }
        }
        #[inline(always)]
        unsafe fn flip_by(self, s: Self) -> Self {
            unsafe { _mm256_xor_ps(self, _mm256_and_ps(s, _mm256_set1_ps(-0.0))) }
        }
        #[inline(always)]
        unsafe fn lt(self, b: Self) -> Self::Mask {
            unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self, b) }
        }
        #[inline(always)]
        unsafe fn le(self, b: Self) -> Self::Mask {
            unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(self, b) }
        }
        #[inline(always)]
        unsafe fn gt(self, b: Self) -> Self::Mask {
            unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(self, b) }
        }
        #[inline(always)]
        unsafe fn ge(self, b: Self) -> Self::Mask {
            unsafe { _mm256_cmp_ps::<_CMP_GE_OQ>(self, b) }
        }
        #[inline(always)]
        unsafe fn eq(self, b: Self) -> Self::Mask {
            unsafe { _mm256_cmp_ps::<_CMP_EQ_OQ>(self, b) }
        }
        #[inline(always)]
        unsafe fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
            unsafe { _mm256_and_ps(a, b) }
        }
        #[inline(always)]
        unsafe fn bits(m: Self::Mask) -> u32 {
            unsafe { _mm256_movemask_ps(m) as u32 }
        }
        #[inline(always)]
        unsafe fn min_where(self, m: Self::Mask, b: Self) -> Self {
            unsafe { _mm256_min_ps(self, _mm256_blendv_ps(self, b, m)) }
        }
        #[inline(always)]
        unsafe fn store(self) -> [f32; 8] {
            let mut a = [0.0; 8];
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self) };
            a
        }
        /// Bit i of every byte gathered by one byte-wise shift and `vpmovmskb` per half:
        /// shifting 16-bit lanes left by 7 − i brings bit i of both bytes to their top bits.
        /// A plain loop: a closure handed to `array::from_fn` is a function of its own, compiled
        /// without AVX2 when it is not inlined, and then calls each intrinsic out of line.
        #[inline(always)]
        unsafe fn transpose(k: &[u8; GROUP]) -> [u64; 8] {
            unsafe {
                let lo = _mm256_loadu_si256(k.as_ptr().cast());
                let hi = _mm256_loadu_si256(k.as_ptr().add(32).cast());
                let mut out = [0_u64; 8];
                for (i, o) in out.iter_mut().enumerate() {
                    let s = _mm_cvtsi32_si128(7 - i as i32);
                    let a = _mm256_movemask_epi8(_mm256_sll_epi16(lo, s)) as u32;
                    let b = _mm256_movemask_epi8(_mm256_sll_epi16(hi, s)) as u32;
                    *o = u64::from(a) | u64::from(b) << 32;
                }
                out
            }
        }
    }

    impl Lanes for __m512 {
        #[inline(always)]
        unsafe fn row(r: &[f32; 8]) -> Self {
            // The row in both halves. `_mm512_broadcast_f32x8` would do the same but needs
            // AVX-512DQ, which the traversals do not enable: it was called out of line (2.3% of
            // the saw's time in the call alone) and would fault on a CPU without DQ.
            // SAFETY: AVX-512F is available (caller's contract); the row is 8 floats.
            unsafe {
                _mm512_castpd_ps(_mm512_broadcast_f64x4(_mm256_castps_pd(
                    <__m256 as Lanes>::row(r),
                )))
            }
        }
        #[inline(always)]
        unsafe fn splat(x: f32) -> Self {
            // SAFETY: AVX-512F is available (caller's contract).
            unsafe { _mm512_set1_ps(x) }
        }
        #[inline(always)]
        unsafe fn add(self, b: Self) -> Self {
            // SAFETY: AVX-512F is available (caller's contract).
            unsafe { _mm512_add_ps(self, b) }
        }
        #[inline(always)]
        unsafe fn sub(self, b: Self) -> Self {
            // SAFETY: AVX-512F is available (caller's contract).
            unsafe { _mm512_sub_ps(self, b) }
        }
        #[inline(always)]
        unsafe fn mul(self, b: Self) -> Self {
            // SAFETY: AVX-512F is available (caller's contract).
            unsafe { _mm512_mul_ps(self, b) }
        }
    }
}

/// The origin-only terms of [`super::Accel::intersect`] for the 8 triangles of one [`TriPack`]
/// and one ray origin: e2 × e1, e2 × tvec, tvec × e1 and e2·(tvec × e1), 8 lanes each. What is
/// left per ray is [`PackTerms::hits`]: three dot products with the direction and the
/// comparisons, with exactly the operations and operation order of the scalar test (glam's
/// `cross` and `dot` on `Vec3A`, no FMA), so each lane answers bit for bit like the scalar test
/// of the same triangle. The single-ray traversal builds one per ray and pack; the streams
/// build one per group and pack and reuse it for every ray of the group.
/// `V` is the register ([`Lanes`]): 8 lanes (one ray at a time) or 16 lanes holding the 8
/// lanes twice (`__m512`, two rays at a time with AVX-512).
#[derive(Clone, Copy)]
pub(super) struct PackTerms<V> {
    pub(super) b: [V; 3],
    pub(super) a: [V; 3],
    pub(super) q: [V; 3],
    pub(super) tq: V,
}

impl<V: Lanes> PackTerms<V> {
    /// The terms of pack `p` for origin `o`.
    ///
    /// # Safety
    /// The CPU must support `V`'s instructions.
    #[inline(always)]
    pub(super) unsafe fn new(p: &TriPack, o: Vec3A) -> Self {
        // SAFETY: `V`'s instructions are available (caller's contract).
        unsafe {
            let c = &p.c;
            let e1 = [V::row(&c[3]), V::row(&c[4]), V::row(&c[5])];
            let e2 = [V::row(&c[6]), V::row(&c[7]), V::row(&c[8])];
            let tv = [
                V::splat(o.x).sub(V::row(&c[0])),
                V::splat(o.y).sub(V::row(&c[1])),
                V::splat(o.z).sub(V::row(&c[2])),
            ];
            let q = cross(tv, e1);
            PackTerms {
                b: cross(e2, e1),
                a: cross(e2, tv),
                q,
                tq: dot(e2, q),
            }
        }
    }
}

impl<V: Lanes8> PackTerms<V> {
    /// The lanes (triangles) hit by the ray with direction `d` at t ∈ (0, tmax), as a bit mask:
    /// [`super::Accel::intersect`] without the division (det's sign off, bounds times |det|).
    /// Unused lanes are all zero, so their determinant is 0 and they never hit.
    ///
    /// # Safety
    /// The CPU must support `V`'s instructions.
    #[inline(always)]
    pub(super) unsafe fn hits(&self, d: [f32; 3], tmax: f32) -> u32 {
        // SAFETY: `V`'s instructions are available (caller's contract).
        unsafe {
            // Not `d.map(..)`: see `transpose` on closures and intrinsics.
            let d = [V::splat(d[0]), V::splat(d[1]), V::splat(d[2])];
            let det = dot(d, self.b);
            let abs = det.abs();
            let u = dot(d, self.a).flip_by(det);
            let v = dot(d, self.q).flip_by(det);
            let t = self.tq.flip_by(det);
            let lo = V::splat(-BARY_SLACK).mul(abs);
            let hi = V::splat(1.0 + BARY_SLACK).mul(abs);
            let far = V::splat(tmax).mul(abs);
            let m = V::and(
                V::and(u.ge(lo), u.le(hi)),
                V::and(
                    V::and(v.ge(lo), u.add(v).le(hi)),
                    V::and(t.gt(V::splat(0.0)), t.lt(far)),
                ),
            );
            V::bits(m)
        }
    }
}

/// a × b lane-wise in glam's order: (a.y·b.z − a.z·b.y, a.z·b.x − a.x·b.z, a.x·b.y − a.y·b.x).
///
/// # Safety
/// The CPU must support `V`'s instructions.
#[inline(always)]
pub(super) unsafe fn cross<V: Lanes>(a: [V; 3], b: [V; 3]) -> [V; 3] {
    // SAFETY: `V`'s instructions are available (caller's contract).
    unsafe {
        [
            a[1].mul(b[2]).sub(a[2].mul(b[1])),
            a[2].mul(b[0]).sub(a[0].mul(b[2])),
            a[0].mul(b[1]).sub(a[1].mul(b[0])),
        ]
    }
}

/// a·b lane-wise in glam's order: (x·x + y·y) + z·z.
///
/// # Safety
/// The CPU must support `V`'s instructions.
#[inline(always)]
pub(super) unsafe fn dot<V: Lanes>(a: [V; 3], b: [V; 3]) -> V {
    // SAFETY: `V`'s instructions are available (caller's contract).
    unsafe { a[0].mul(b[0]).add(a[1].mul(b[1])).add(a[2].mul(b[2])) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(k: &[u8; GROUP]) -> [u64; 8] {
        let mut out = [0_u64; 8];
        for (r, &b) in k.iter().enumerate() {
            for (i, o) in out.iter_mut().enumerate() {
                *o |= u64::from(b >> i & 1) << r;
            }
        }
        out
    }

    fn patterns() -> Vec<[u8; GROUP]> {
        let mut x = 0x9E37_79B9_7F4A_7C15_u64;
        let mut v = vec![[0; GROUP], [0xFF; GROUP]];
        for _ in 0..64 {
            v.push(std::array::from_fn(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 32) as u8
            }));
        }
        v
    }

    #[test]
    fn transposes_match_the_bit_by_bit_definition() {
        for k in patterns() {
            assert_eq!(transpose_bytes(&k), naive(&k));
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 was just detected.
                let t = unsafe { avx2_transpose(&k) };
                assert_eq!(t, naive(&k));
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn avx2_transpose(k: &[u8; GROUP]) -> [u64; 8] {
        // SAFETY: AVX2 is enabled here.
        unsafe { <std::arch::x86_64::__m256 as Lanes8>::transpose(k) }
    }

    /// Every 8-lane register answers each comparison and operation as scalar f32 does,
    /// including on NaN, ±0 and ±∞.
    #[test]
    fn portable_and_avx_lanes_agree_with_scalar_f32() {
        let vals = [
            0.0,
            -0.0,
            1.0,
            -2.5,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            1e-30,
        ];
        let a = F8(vals);
        let b = F8([1.0, 0.0, 1.0, f32::NAN, 3.0, -3.0, 0.0, -1e-30]);
        // SAFETY: F8 needs no CPU feature.
        unsafe {
            let bits = |m| <F8 as Lanes8>::bits(m);
            for (i, (x, y)) in a.0.iter().zip(b.0).enumerate() {
                let x = *x;
                assert_eq!(bits(a.lt(b)) >> i & 1 == 1, x < y);
                assert_eq!(bits(a.le(b)) >> i & 1 == 1, x <= y);
                assert_eq!(bits(a.gt(b)) >> i & 1 == 1, x > y);
                assert_eq!(bits(a.ge(b)) >> i & 1 == 1, x >= y);
                assert_eq!(bits(a.eq(b)) >> i & 1 == 1, x == y);
                assert_eq!(a.abs().0[i].to_bits(), x.abs().to_bits());
                let flipped = a.flip_by(b).0[i];
                let want = if y.is_sign_negative() { -x } else { x };
                assert_eq!(flipped.to_bits(), want.to_bits());
            }
        }
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx") {
            // SAFETY: AVX was just detected.
            unsafe { avx_matches(a, b) };
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn avx_matches(a: F8, b: F8) {
        use std::arch::x86_64::__m256;
        // SAFETY: AVX is enabled here.
        unsafe {
            let (va, vb) = (__m256::row(&a.0), __m256::row(&b.0));
            let same = |p: [u32; 8], v: __m256| {
                assert_eq!(<F8 as Lanes8>::bits(p), <__m256 as Lanes8>::bits(v));
            };
            same(a.lt(b), va.lt(vb));
            same(a.le(b), va.le(vb));
            same(a.gt(b), va.gt(vb));
            same(a.ge(b), va.ge(vb));
            same(a.eq(b), va.eq(vb));
            let bits = |x: [f32; 8]| x.map(f32::to_bits);
            assert_eq!(bits(a.abs().0), bits(va.abs().store()));
            assert_eq!(bits(a.flip_by(b).0), bits(va.flip_by(vb).store()));
            assert_eq!(bits(a.mul(b).0), bits(va.mul(vb).store()));
            assert_eq!(bits(a.sub(b).0), bits(va.sub(vb).store()));
        }
    }
}
