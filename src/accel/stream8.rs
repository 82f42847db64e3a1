//! The 8-lane ray stream of [`Accel::occluded_bundle`]: the traversal of the AVX-512 stream
//! ([`Accel::stream`]) with one ray per 8-lane operation, written once over [`Lanes8`] and
//! compiled twice: with AVX2 (`__m256`) and portably ([`super::lanes::F8`], any target).

use super::binning::{Group, GroupRays, GROUP};
use super::bundle::StreamStack;
use super::lanes::{Lanes8, PackTerms};
use super::{leaf_packs, Accel, LEAF};
use glam::Vec3A;

impl Accel {
    /// [`Accel::stream8`] with the variant for `tmax`: the node test skips its min(·, tmax)
    /// when tmax is +∞ (every bake query).
    ///
    /// # Safety
    /// As [`Accel::stream8`].
    #[inline(always)]
    pub(super) unsafe fn stream8_any<V: Lanes8>(
        &self,
        o: Vec3A,
        rays: &GroupRays,
        range: std::ops::Range<usize>,
        tmax: f32,
        st: &mut StreamStack,
    ) -> u64 {
        // SAFETY: the caller's contract.
        unsafe {
            if tmax == f32::INFINITY {
                self.stream8::<V, false>(o, rays, range, tmax, st)
            } else {
                self.stream8::<V, true>(o, rays, range, tmax, st)
            }
        }
    }

    /// Any-hit traversal of the group `range` of `rays` (at most [`GROUP`] rays from the finite
    /// origin `o`, all with the octant `rays.octant[range.start]` unless they are not live).
    /// Returns the occluded rays as a bit mask over the range.
    ///
    /// As [`Accel::stream`] (Fuetterling et al. 2015): a stack entry is a node and the mask of
    /// the group's rays that entered its box and are not occluded yet. A popped node costs,
    /// once for the group, the planes' offsets from the shared origin, then per live ray one
    /// 8-lane slab test of all its children; the rays' child masks are transposed into the
    /// children's ray masks ([`Lanes8::transpose`]). Leaves are tested first, 8 triangles per
    /// ray and operation with the group's origin-only terms ([`PackTerms`]), then the inner
    /// children that still have live rays are pushed by rank of their nearest entry, the
    /// nearest taken as the next node at once. A ray drops out of every mask once occluded.
    ///
    /// It is one function on purpose: one traversal loop whose state (the occluded mask, the
    /// stack pointer, the next node and its rays) stays in registers across the node test, the
    /// leaf tests and the ranked pushes.
    ///
    /// # Safety
    /// The CPU must support `V`'s instructions (AVX2, POPCNT, BMI1 and BMI2 for `__m256`,
    /// which [`Accel::transpose`](Lanes8::transpose) and the mask arithmetic use; none for
    /// [`super::lanes::F8`]).
    #[inline(always)]
    pub(super) unsafe fn stream8<V: Lanes8, const FINITE: bool>(
        &self,
        o: Vec3A,
        rays: &GroupRays,
        range: std::ops::Range<usize>,
        tmax: f32,
        st: &mut StreamStack,
    ) -> u64 {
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
        // SAFETY: `V`'s instructions are available (caller's contract).
        unsafe {
            let zero = V::splat(0.0);
            let inf = V::splat(f32::INFINITY);
            let vtmax = V::splat(tmax);
            let o3 = [V::splat(o.x), V::splat(o.y), V::splat(o.z)];
            let StreamStack { node: stack } = st;
            let mut occ: u64 = 0;
            let mut sp = 0;
            let (mut node, mut mask) = (0_u32, live);
            loop {
                mask &= !occ;
                if let (true, Some(n)) = (mask != 0, self.nodes.get(node as usize)) {
                    // No closures around the register operations: see `Lanes8::transpose`.
                    let nx = V::row(&n.b[near[0]]).sub(o3[0]);
                    let ny = V::row(&n.b[near[1]]).sub(o3[1]);
                    let nz = V::row(&n.b[near[2]]).sub(o3[2]);
                    let fx = V::row(&n.b[far[0]]).sub(o3[0]);
                    let fy = V::row(&n.b[far[1]]).sub(o3[1]);
                    let fz = V::row(&n.b[far[2]]).sub(o3[2]);
                    // Per ray, the children it enters; per child, the nearest entry.
                    let mut entered = [0_u8; GROUP];
                    let mut entry = inf;
                    let mut m = mask;
                    while m != 0 {
                        let r = m.trailing_zeros() as usize;
                        m &= m - 1;
                        let (jx, jy, jz) = (V::splat(ix[r]), V::splat(iy[r]), V::splat(iz[r]));
                        let tn = nx.mul(jx).max(ny.mul(jy)).max(nz.mul(jz).max(zero));
                        let tf = fx.mul(jx).min(fy.mul(jy));
                        // min(x, +∞) = x: the products are never NaN (finite safe reciprocals).
                        let tf = if FINITE {
                            tf.min(fz.mul(jz).min(vtmax))
                        } else {
                            tf.min(fz.mul(jz))
                        };
                        let k = tn.le(tf);
                        entered[r] = V::bits(k) as u8;
                        entry = entry.min_where(k, tn);
                    }
                    let child_rays = V::transpose(&entered);
                    let child_entry = entry.store();
                    let mut hit_children = 0_u32;
                    let mut is_leaf = 0_u32;
                    for (i, (&rs, &c)) in child_rays.iter().zip(&n.child).enumerate() {
                        hit_children |= u32::from(rs != 0) << i;
                        is_leaf |= (c >> 31) << i;
                    }
                    // LEAF is bit 31 (asserted at its definition).
                    debug_assert_eq!(LEAF, 1 << 31);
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
                            let terms = PackTerms::<V>::new(p, o);
                            let mut m = rs & !occ;
                            while m != 0 {
                                let r = m.trailing_zeros() as usize;
                                m &= m - 1;
                                let hit = terms.hits([dx[r], dy[r], dz[r]], tmax);
                                occ |= u64::from(hit != 0) << r;
                            }
                        }
                        if occ == live {
                            return occ;
                        }
                    }
                    // Inner children that still have live rays, pushed so that the nearest
                    // entry is on top (rank: the children entered farther, or equally far with
                    // a lower slot); the top one is the next node, kept out of the stack.
                    let mut inner = 0_u32;
                    for (i, &rs) in child_rays.iter().enumerate() {
                        inner |= u32::from(rs & !occ != 0) << i;
                    }
                    inner &= !is_leaf;
                    let count = inner.count_ones() as usize;
                    let mut next = (0, 0);
                    let mut m = inner;
                    while m != 0 {
                        let i = m.trailing_zeros() as usize;
                        m &= m - 1;
                        let e = V::splat(child_entry[i]);
                        let farther = V::bits(entry.gt(e)) & inner;
                        let tie = V::bits(entry.eq(e)) & inner & ((1 << i) - 1);
                        let rank = (farther | tie).count_ones() as usize;
                        let c = (n.child[i], child_rays[i] & !occ);
                        stack[sp + rank] = c;
                        if rank + 1 == count {
                            next = c;
                        }
                    }
                    if count != 0 {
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
