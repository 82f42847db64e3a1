//! The AVX-512 ray stream of [`Accel::occluded_bundle`]: the rays of a group binned 16 at a
//! time ([`GroupRays::prepare_avx512`]) and traced two per 16-lane operation, one ray's 8
//! lanes in each half ([`Accel::stream`], [`PackTerms::hits2`]).

use super::binning::{counting_sort, Group, GroupRays, BIN_BITS, BIN_CHUNK, GROUP, RAY_BIT};
use super::bundle::StreamStack;
use super::lanes::{dot, PackTerms};
use super::{leaf_packs, Accel, BARY_SLACK, SIGN_BIT, SLAB_TINY};
use glam::{Vec3, Vec3A};

impl PackTerms<std::arch::x86_64::__m512> {
    /// [`PackTerms::hits`] for two rays: `d` holds one ray's direction in lanes 0–7 and the
    /// other's in lanes 8–15; the same operations per lane, the comparisons as mask compares.
    ///
    /// # Safety
    /// The CPU must support AVX-512F.
    #[inline(always)]
    pub(super) unsafe fn hits2(&self, d: [std::arch::x86_64::__m512; 3], tmax: f32) -> u16 {
        use std::arch::x86_64::*;
        // SAFETY: AVX-512F is available (caller's contract).
        unsafe {
            let (mul, add) = (_mm512_mul_ps, _mm512_add_ps);
            let det = dot(d, self.b);
            // As the 8-lane test (integer and/xor: the float ones need AVX-512DQ).
            let sign_bit = _mm512_set1_epi32(SIGN_BIT as i32);
            let sign = _mm512_and_si512(_mm512_castps_si512(det), sign_bit);
            let flip =
                |x: __m512| _mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(x), sign));
            let abs = _mm512_abs_ps(det);
            let u = flip(dot(d, self.a));
            let v = flip(dot(d, self.q));
            let t = flip(self.tq);
            let lo = mul(_mm512_set1_ps(-BARY_SLACK), abs);
            let hi = mul(_mm512_set1_ps(1.0 + BARY_SLACK), abs);
            let far = mul(_mm512_set1_ps(tmax), abs);
            // Three chains of two mask compares, and-ed: one chain of six (each compare masked
            // by the last) put 18 cycles of latency on every ray pair; +3% saw, +3% helmet.
            let ku = _mm512_cmp_ps_mask::<_CMP_GE_OQ>(u, lo);
            let ku = _mm512_mask_cmp_ps_mask::<_CMP_LE_OQ>(ku, u, hi);
            let kv = _mm512_cmp_ps_mask::<_CMP_GE_OQ>(v, lo);
            let kv = _mm512_mask_cmp_ps_mask::<_CMP_LE_OQ>(kv, add(u, v), hi);
            let kt = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(t, _mm512_setzero_ps());
            let kt = _mm512_mask_cmp_ps_mask::<_CMP_LT_OQ>(kt, t, far);
            ku & kv & kt
        }
    }
}

/// The next two rays of `m` (lowest set bits; the same ray twice when only one is left,
/// which changes no answer), removed from it.
#[inline(always)]
pub(super) fn next_pair(m: &mut u64) -> (usize, usize) {
    let r = m.trailing_zeros() as usize;
    *m &= *m - 1;
    let r2 = if *m != 0 {
        m.trailing_zeros() as usize
    } else {
        r
    };
    *m &= m.wrapping_sub(1);
    (r, r2)
}

/// `a` in lanes 0–7 and `b` in lanes 8–15: one component of two rays for the 16-lane tests.
///
/// # Safety
/// The CPU must support AVX-512F.
#[inline(always)]
pub(super) unsafe fn pair16(a: f32, b: f32) -> std::arch::x86_64::__m512 {
    use std::arch::x86_64::*;
    // SAFETY: AVX-512F is available (caller's contract).
    unsafe { _mm512_mask_broadcastss_ps(_mm512_set1_ps(a), 0xFF00, _mm_set_ss(b)) }
}

impl GroupRays {
    /// Bins `dirs` (at most [`BIN_CHUNK`]) like [`GroupRays::prepare`], writing the
    /// permutation to `order[..dirs.len()]`, and fills the first `dirs.len()` entries in that
    /// order as it does (same keys, same reciprocals, same octants; a unit test
    /// compares them), 16 rays at a time: keys from the directions in input order, a counting
    /// sort, then the sorted directions gathered and their reciprocals and octants computed.
    ///
    /// # Safety
    /// The CPU must support AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn prepare_avx512(&mut self, dirs: &[Vec3], order: &mut [u16; BIN_CHUNK]) {
        use std::arch::x86_64::*;
        /// Lane i of component c is float 3i + c of 48: from the first two 16-float rows when
        /// 3i + c < 32 (`second` false: index into rows 0 and 1), else from row 2 (`second`
        /// true: lanes already placed keep their index i, the others take 16 + 3i + c − 32).
        const fn perm(c: i32, second: bool) -> [i32; 16] {
            let mut p = [0; 16];
            let mut i = 0;
            while i < 16 {
                let f = 3 * i + c;
                p[i as usize] = match (second, f < 32) {
                    (false, true) => f,
                    (false, false) => 0,
                    (true, true) => i,
                    (true, false) => 16 + f - 32,
                };
                i += 1;
            }
            p
        }
        const PERM: [[[i32; 16]; 2]; 3] = [
            [perm(0, false), perm(0, true)],
            [perm(1, false), perm(1, true)],
            [perm(2, false), perm(2, true)],
        ];
        let n = dirs.len();
        debug_assert!(n <= BIN_CHUNK);
        let f = dirs.as_ptr().cast::<f32>();
        let lanes = |len: usize| {
            if len >= 16 {
                0xffff
            } else {
                (1_u16 << len) - 1
            }
        };
        // SAFETY: AVX-512F is available (caller's contract). `Vec3` is three packed f32
        // (`repr(C)`), so `f` addresses 3·n floats; every load, gather and store is masked to
        // the lanes of existing rays, and masked-off lanes are not accessed.
        unsafe {
            let (zero, inf) = (_mm512_setzero_ps(), _mm512_set1_ps(f32::INFINITY));
            let mut keys = [0_u16; BIN_CHUNK];
            for base in (0..n).step_by(16) {
                let m = lanes(n - base);
                let floats = 3 * (n - base).min(16);
                let row = |k: usize| {
                    let len = floats.saturating_sub(16 * k);
                    let p = f.wrapping_add(3 * base + 16 * k);
                    _mm512_maskz_loadu_ps(lanes(len), p)
                };
                let rows = [row(0), row(1), row(2)];
                let comp = |c: usize| {
                    let [a, b] = PERM[c].map(|p| _mm512_loadu_si512(p.as_ptr().cast()));
                    let lo = _mm512_permutex2var_ps(rows[0], a, rows[1]);
                    _mm512_permutex2var_ps(lo, b, rows[2])
                };
                let d = [comp(0), comp(1), comp(2)];
                let ad = d.map(|x| _mm512_abs_ps(x));
                let l1 = _mm512_add_ps(_mm512_add_ps(ad[0], ad[1]), ad[2]);
                let valid = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(l1, zero)
                    & _mm512_cmp_ps_mask::<_CMP_LT_OQ>(l1, inf);
                let cells = _mm512_set1_ps((1 << BIN_BITS) as f32);
                let top = _mm512_set1_ps(((1 << BIN_BITS) - 1) as f32);
                let q = |x: __m512| {
                    let c = _mm512_mul_ps(_mm512_div_ps(x, l1), cells);
                    let q = _mm512_cvttps_epi32(_mm512_min_ps(_mm512_max_ps(c, zero), top));
                    let bit = |b: i32, sh: u32| {
                        _mm512_sll_epi32(
                            _mm512_and_si512(q, _mm512_set1_epi32(b)),
                            _mm_cvtsi32_si128(sh as i32),
                        )
                    };
                    _mm512_or_si512(_mm512_or_si512(bit(1, 0), bit(2, 1)), bit(4, 2))
                };
                let neg = |c: usize, bit: u32| {
                    let k = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(d[c], zero);
                    _mm512_maskz_mov_epi32(k, _mm512_set1_epi32(1 << (2 * BIN_BITS + bit)))
                };
                let oct = _mm512_or_si512(_mm512_or_si512(neg(0, 0), neg(1, 1)), neg(2, 2));
                let cell = _mm512_or_si512(q(ad[0]), _mm512_slli_epi32::<1>(q(ad[2])));
                let key = _mm512_maskz_mov_epi32(valid, _mm512_or_si512(oct, cell));
                _mm512_mask_cvtepi32_storeu_epi16(keys.as_mut_ptr().add(base).cast(), m, key);
            }
            counting_sort(&keys[..n], &mut order[..n]);

            let sign = _mm512_set1_epi32(i32::MIN);
            let tiny = _mm512_set1_ps(SLAB_TINY);
            let one = _mm512_set1_ps(1.0);
            for base in (0..n).step_by(16) {
                let m = lanes(n - base);
                // base + 16 ≤ BIN_CHUNK: base is a multiple of 16 below n ≤ BIN_CHUNK.
                let k = _mm256_loadu_si256(order.as_ptr().add(base).cast());
                let k = _mm512_cvtepu16_epi32(k);
                let k3 = _mm512_add_epi32(_mm512_add_epi32(k, k), k);
                let mut dead_or_zero = 0xffff_u16;
                let (mut finite, mut oct) = (m, _mm512_setzero_si512());
                for c in 0..3 {
                    let x = _mm512_mask_i32gather_ps::<4>(zero, m, k3, f.add(c).cast());
                    // SlabRay::new: |x| < SLAB_TINY is replaced by ±SLAB_TINY before 1/x.
                    let small = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(_mm512_abs_ps(x), tiny);
                    let signed_tiny = _mm512_castsi512_ps(_mm512_or_si512(
                        _mm512_and_si512(_mm512_castps_si512(x), sign),
                        _mm512_castps_si512(tiny),
                    ));
                    let inv = _mm512_div_ps(one, _mm512_mask_mov_ps(x, small, signed_tiny));
                    _mm512_mask_storeu_ps(self.d[c].as_mut_ptr().add(base), m, x);
                    _mm512_mask_storeu_ps(self.inv[c].as_mut_ptr().add(base), m, inv);
                    finite &= _mm512_cmp_ps_mask::<_CMP_LT_OQ>(_mm512_abs_ps(x), inf);
                    dead_or_zero &= _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(x, zero);
                    // octant_bit: inv < 0 or NaN.
                    let far_first = _mm512_cmp_ps_mask::<_CMP_NGE_UQ>(inv, zero);
                    oct = _mm512_mask_or_epi32(oct, far_first, oct, _mm512_set1_epi32(1 << c));
                }
                let dead = !finite | dead_or_zero;
                let oct = _mm512_mask_mov_epi32(oct, dead, _mm512_set1_epi32(Self::DEAD.into()));
                _mm512_mask_cvtepi32_storeu_epi8(self.octant.as_mut_ptr().add(base).cast(), m, oct);
            }
        }
    }
}

impl Accel {
    /// Any-hit traversal of the group `range` of `rays` (at most [`GROUP`] rays from the
    /// finite origin `o`, all with the octant `rays.octant[range.start]` unless they are not
    /// live). Returns the occluded rays as a bit mask over the range.
    ///
    /// Ray-stream traversal (Fuetterling et al. 2015, as Embree's ray streams): a stack entry is a
    /// node and the mask of the group's rays that entered its box and are not occluded yet. A
    /// popped node costs, once for the group, the planes' offsets from the shared origin (plane −
    /// o, which is what makes one node cheap for many rays) and then, per live ray, one 8-lane slab
    /// test of all its children, two rays per 16-lane AVX-512 operation (+5% saw, +8% helmet over
    /// one ray per 8-lane AVX operation, 1 thread, A/B in one run); the rays that entered each
    /// child form that child's mask. The node's leaves are tested first, then its inner children
    /// that still have live rays are pushed, placed by rank (no branches on the order) so that the
    /// one with the nearest entry (over the rays) would be popped first; it is taken as the next
    /// node at once instead, without the store and reload (nearest-first measured ~13%
    /// faster than child order on the saw and the helmet; leaves first with ranked pushes another
    /// 5–7% on the saw, neutral on the helmet; 1 thread, one-off A/Bs with temporary patches;
    /// docs/performance.md). A leaf's triangles are tested 8 at a time per ray, with the
    /// origin-only terms of [`Accel::intersect`] (tvec, e2 × e1, e2 × tvec, tvec × e1, e2·qvec)
    /// computed once per 8 triangles for the group; what remains per ray is three dot products, a
    /// division and the comparisons, in the scalar test's order. A ray drops out of every mask once
    /// occluded.
    ///
    /// It is one function on purpose: one traversal loop whose state (the occluded mask, the
    /// stack pointer, the next node and its rays) stays in registers across the node test, the
    /// leaf tests and the ranked pushes.
    ///
    /// # Safety
    /// The CPU must support AVX-512F, AVX-512VL, AVX, POPCNT, BMI1 and BMI2.
    #[target_feature(enable = "avx512f,avx512vl,avx,popcnt,bmi1,bmi2")]
    pub(super) unsafe fn stream<const FINITE: bool>(
        &self,
        o: Vec3A,
        rays: &GroupRays,
        range: std::ops::Range<usize>,
        tmax: f32,
        st: &mut StreamStack,
    ) -> u64 {
        use std::arch::x86_64::*;
        let Group {
            d: [dx, dy, dz],
            inv: [ix, iy, iz],
            live,
            near,
            far,
        } = rays.group(range);
        if live == 0 {
            return 0;
        }
        // SAFETY: AVX-512F/VL, AVX, POPCNT and BMI are enabled (caller's contract); node and
        // pack rows are 32-byte aligned rows of 8 f32.
        unsafe {
            // The node test runs two rays at once on 16 lanes: lanes 0–7 one ray's test of the 8
            // children, lanes 8–15 another's; the planes fill both halves.
            let (mul, sub) = (_mm512_mul_ps, _mm512_sub_ps);
            let (min, max) = (_mm512_min_ps, _mm512_max_ps);
            let s1 = _mm256_set1_ps;
            let zero = _mm512_setzero_ps();
            let vtmax = _mm512_set1_ps(tmax);
            let o16 = [
                _mm512_set1_ps(o.x),
                _mm512_set1_ps(o.y),
                _mm512_set1_ps(o.z),
            ];

            let StreamStack { node: stack } = st;
            let mut occ: u64 = 0;
            let mut sp = 0;
            let (mut node, mut mask) = (0_u32, live);
            loop {
                mask &= !occ;
                if let (true, Some(n)) = (mask != 0, self.nodes.get(node as usize)) {
                    let plane = |k: usize| {
                        let row = _mm256_load_pd(n.b[k].as_ptr().cast());
                        sub(_mm512_castpd_ps(_mm512_broadcast_f64x4(row)), o16[k % 3])
                    };
                    let (nx, ny, nz) = (plane(near[0]), plane(near[1]), plane(near[2]));
                    let (fx, fy, fz) = (plane(far[0]), plane(far[1]), plane(far[2]));
                    // Per child, the rays that enter its box, and their nearest entry.
                    let mut entered = _mm512_setzero_si512();
                    let mut entry = _mm512_set1_ps(f32::INFINITY);
                    let mut m = mask;
                    while m != 0 {
                        let (r, r2) = next_pair(&mut m);
                        let pair = |a: &[f32; GROUP]| pair16(a[r], a[r2]);
                        let (jx, jy, jz) = (pair(ix), pair(iy), pair(iz));
                        let tn = max(max(mul(nx, jx), mul(ny, jy)), max(mul(nz, jz), zero));
                        let tf = min(mul(fx, jx), mul(fy, jy));
                        // min(x, +∞) = x: the products are never NaN (finite safe reciprocals).
                        let tf = if FINITE {
                            min(tf, min(mul(fz, jz), vtmax))
                        } else {
                            min(tf, mul(fz, jz))
                        };
                        let k = _mm512_cmp_ps_mask::<_CMP_LE_OQ>(tn, tf);
                        // Loads, so the broadcasts fold into the ors (no GPR → vector moves).
                        let (bit, bit2) = (
                            _mm512_set1_epi64(RAY_BIT[r]),
                            _mm512_set1_epi64(RAY_BIT[r2]),
                        );
                        entered = _mm512_mask_or_epi64(entered, k as u8, entered, bit);
                        entered = _mm512_mask_or_epi64(entered, (k >> 8) as u8, entered, bit2);
                        entry = _mm512_mask_min_ps(entry, k, entry, tn);
                    }
                    let entry = _mm256_min_ps(
                        _mm512_castps512_ps256(entry),
                        _mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(entry))),
                    );
                    let mut child_rays = [0_u64; 8];
                    _mm512_storeu_si512(child_rays.as_mut_ptr().cast(), entered);
                    let mut child_entry = [0.0_f32; 8];
                    _mm256_storeu_ps(child_entry.as_mut_ptr(), entry);
                    let hit_children = u32::from(_mm512_test_epi64_mask(entered, entered));
                    // LEAF is bit 31 (asserted at its definition): the sign bits are the leaf mask.
                    let child = _mm256_load_si256(n.child.as_ptr().cast());
                    let is_leaf = _mm256_movemask_ps(_mm256_castsi256_ps(child)) as u32;
                    // Leaves first, so that the rays they occlude leave the inner children's
                    // masks before those are pushed.
                    let mut leaves = hit_children & is_leaf;
                    while leaves != 0 {
                        let i = leaves.trailing_zeros() as usize;
                        leaves &= leaves - 1;
                        let rs = child_rays[i] & !occ;
                        if rs == 0 {
                            continue;
                        }
                        let (first, count) = leaf_packs(n.count[i]);
                        let packs = self.packs.get(first..first + count.div_ceil(8));
                        for p in packs.unwrap_or_default() {
                            let terms = PackTerms::<__m512>::new(p, o);
                            let mut m = rs & !occ;
                            while m != 0 {
                                let (r, r2) = next_pair(&mut m);
                                let pair = |a: &[f32; GROUP]| pair16(a[r], a[r2]);
                                let hit = terms.hits2([pair(dx), pair(dy), pair(dz)], tmax);
                                occ |= u64::from(hit & 0xFF != 0) << r;
                                occ |= u64::from(hit >> 8 != 0) << r2;
                            }
                        }
                        if occ == live {
                            return occ;
                        }
                    }
                    // Inner children that still have live rays, pushed so that the nearest
                    // entry is on top: child i goes above every child that is entered farther,
                    // or equally far with a lower slot (its rank among them). The top one is
                    // the next node, kept in registers rather than reloaded from the stack.
                    let still = _mm512_test_epi64_mask(entered, _mm512_set1_epi64(!occ as i64));
                    let inner = u32::from(still) & !is_leaf;
                    let count = inner.count_ones() as usize;
                    let mut next = (0, 0);
                    let mut m = inner;
                    while m != 0 {
                        let i = m.trailing_zeros() as usize;
                        m &= m - 1;
                        let e = s1(child_entry[i]);
                        let farther = _mm256_mask_cmp_ps_mask::<_CMP_GT_OQ>(inner as u8, entry, e);
                        let tie = _mm256_mask_cmp_ps_mask::<_CMP_EQ_OQ>(
                            (inner & ((1 << i) - 1)) as u8,
                            entry,
                            e,
                        );
                        let rank = (farther | tie).count_ones() as usize;
                        let c = (n.child[i], child_rays[i] & !occ);
                        stack[sp + rank] = c;
                        if rank + 1 == count {
                            next = c;
                        }
                    }
                    if count != 0 {
                        // The nearest is next, without a trip through the stack.
                        sp += count - 1;
                        (node, mask) = next;
                        continue;
                    }
                }
                if sp == 0 {
                    return occ;
                }
                sp -= 1;
                (node, mask) = stack[sp];
            }
        }
    }
}
