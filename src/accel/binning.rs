//! Ray binning for the bundle streams: the rays of one origin are regrouped by direction
//! ([`bin_by_direction`]: octant, then a Z-order grid of the octahedral map) a chunk at a time
//! and laid out as structure of arrays ([`GroupRays`]), so that the groups the streams trace
//! together are narrow frusta (Garanzha & Loop 2010, "Fast Ray Sorting and Breadth-First
//! Packet Traversal for GPU Ray Tracing").

use super::{octant_bit, slab_planes, SLAB_TINY};
use glam::Vec3;
use std::ops::Range;

/// Rays of a bundle are regrouped by direction in chunks of at most this many (see
/// [`GroupRays::prepare`]).
pub(super) const BIN_CHUNK: usize = 256;

/// 1 << r for each ray slot r of a group.
pub(super) static RAY_BIT: [i64; GROUP] = {
    let mut b = [0; GROUP];
    let mut r = 0;
    while r < GROUP {
        b[r] = 1 << r;
        r += 1;
    }
    b
};

/// Most rays in one group of [`Accel::stream`](super::Accel::stream) (one bit each in a `u64` mask; measured a few
/// per cent faster than 32 on the saw and the helmet).
pub(super) const GROUP: usize = 64;

/// Cells per axis of the direction binning's grid within an octant ([`GroupRays::prepare`]),
/// as a power of two (8×8 cells; 4×4 and 16×16 measured within noise of it on the saw and the
/// helmet).
pub(super) const BIN_BITS: u32 = 3;

/// Writes to `order` a permutation of `0..dirs.len()` (≤ [`BIN_CHUNK`]) that lists the
/// directions octant by octant (sign bits of x, y, z), and within an octant cell by cell along
/// a Z-order curve over (|x|, |z|)/‖d‖₁, the octahedral map's coordinates (Meyer et al. 2010).
/// So consecutive entries share their direction signs and span a small solid angle: a group of
/// them from one origin is a narrow frustum, whose rays mostly enter the same boxes (ray
/// sorting by direction as in Garanzha & Loop 2010; Embree's ray streams also group by
/// octant). A counting sort: stable, O(n + cells), no allocation. Only the grouping changes,
/// never a ray's answer. [`GroupRays::prepare`] uses it; [`GroupRays::prepare_avx512`] computes
/// the same permutation 16 rays at a time.
#[inline(always)]
pub(super) fn bin_by_direction(dirs: &[Vec3], order: &mut [u16]) {
    debug_assert!(dirs.len() <= BIN_CHUNK && order.len() == dirs.len());
    let mut keys = [0_u16; BIN_CHUNK];
    for (k, d) in keys.iter_mut().zip(dirs) {
        *k = direction_key(*d);
    }
    counting_sort(&keys[..dirs.len()], order);
}

/// Number of distinct [`direction_key`]s: 8 octants × 2^(2·BIN_BITS) cells.
const KEYS: usize = 8 << (2 * BIN_BITS);

/// [`bin_by_direction`]'s key of one direction: octant (sign bits, `d < 0`) first, then the
/// cell of a Z-order grid over (|x|, |z|) / ‖d‖₁ within it; 0 for a zero or non-finite
/// direction. [`GroupRays::prepare_avx512`] computes the same keys 16 at a time.
#[inline(always)]
fn direction_key(d: Vec3) -> u16 {
    const CELLS: usize = 1 << BIN_BITS;
    let l1 = d.x.abs() + d.y.abs() + d.z.abs();
    if !(l1 > 0.0 && l1.is_finite()) {
        return 0;
    }
    let oct = u16::from(d.x < 0.0) | u16::from(d.y < 0.0) << 1 | u16::from(d.z < 0.0) << 2;
    let q = |x: f32| ((x / l1) * CELLS as f32).clamp(0.0, (CELLS - 1) as f32) as u16;
    oct << (2 * BIN_BITS) | spread3(q(d.x.abs())) | (spread3(q(d.z.abs())) << 1)
}

/// The 3 low bits of `x` moved to bits 0, 2 and 4 (one axis of a Z-order index).
#[inline(always)]
fn spread3(x: u16) -> u16 {
    (x & 1) | (x & 2) << 1 | (x & 4) << 2
}

/// Stable counting sort: writes to `order` the indices of `keys` (each < [`KEYS`]) by
/// increasing key. O(n + KEYS), no allocation.
#[inline(always)]
pub(super) fn counting_sort(keys: &[u16], order: &mut [u16]) {
    let mut start = [0_u16; KEYS + 1];
    for &k in keys {
        start[k as usize + 1] += 1;
    }
    for c in 1..=KEYS {
        start[c] += start[c - 1];
    }
    for (i, &k) in keys.iter().enumerate() {
        order[start[k as usize] as usize] = i as u16;
        start[k as usize] += 1;
    }
}

/// The rays of one [`BIN_CHUNK`] in direction-binned order ([`GroupRays::prepare`]), as
/// structure of arrays for [`Accel::stream`](super::Accel::stream): direction, the slab test's safe reciprocal
/// ([`SlabRay::new`](super::SlabRay::new)), and the octant (sign bits of the reciprocal: x, y, z) or
/// [`GroupRays::DEAD`] for a ray [`Accel::ray`](super::Accel::ray) would reject.
///
/// `d` and `inv` run [`GROUP`] entries past the chunk, so that every group's rays are one
/// fixed-size window ([`GroupRays::window`]); entries past the rays prepared are never live.
pub(super) struct GroupRays {
    pub(super) d: [[f32; BIN_CHUNK + GROUP]; 3],
    pub(super) inv: [[f32; BIN_CHUNK + GROUP]; 3],
    pub(super) octant: [u8; BIN_CHUNK],
}

impl GroupRays {
    /// Octant of a ray that is never live (zero or non-finite direction).
    pub(super) const DEAD: u8 = 8;

    /// Empty arrays, filled by [`GroupRays::prepare`].
    pub(super) fn new() -> Self {
        GroupRays {
            d: [[0.0; BIN_CHUNK + GROUP]; 3],
            inv: [[0.0; BIN_CHUNK + GROUP]; 3],
            octant: [0; BIN_CHUNK],
        }
    }

    /// The group `range` (at most [`GROUP`] rays with the octant of its first, unless they are
    /// not live) as the streams read it: the windows of its rows, its live rays as a bit mask
    /// over the range, and the near and far slab planes of its direction signs (as
    /// [`SlabRay::new`](super::SlabRay::new)).
    #[inline(always)]
    pub(super) fn group(&self, range: Range<usize>) -> Group<'_> {
        debug_assert!(range.len() <= GROUP);
        // Windows, not copies: six copies per group were six memcpy calls.
        let w = |a| GroupRays::window(a, range.start);
        let mut live: u64 = 0;
        for (lane, &oct) in self.octant[range.clone()].iter().enumerate() {
            live |= u64::from(oct != GroupRays::DEAD) << lane;
        }
        let (near, far) = slab_planes(self.octant[range.start]);
        Group {
            d: [w(&self.d[0]), w(&self.d[1]), w(&self.d[2])],
            inv: [w(&self.inv[0]), w(&self.inv[1]), w(&self.inv[2])],
            live,
            near,
            far,
        }
    }

    /// The [`GROUP`] entries of `a` (a row of `d` or `inv`) from `start` < [`BIN_CHUNK`]: the
    /// group starting there, then whatever follows (not live in that group).
    #[inline(always)]
    fn window(a: &[f32; BIN_CHUNK + GROUP], start: usize) -> &[f32; GROUP] {
        let w = &a[start..start + GROUP];
        w.try_into().expect("a window is GROUP long")
    }

    /// Bins `dirs` (at most [`BIN_CHUNK`]) with [`bin_by_direction`], writing the permutation
    /// to `order[..dirs.len()]`, and fills the first `dirs.len()` entries in that order: the
    /// direction, the slab test's safe reciprocal ([`SlabRay::new`](super::SlabRay::new)) and the octant, or
    /// [`GroupRays::DEAD`] for a zero or non-finite direction.
    #[inline(always)]
    pub(super) fn prepare(&mut self, dirs: &[Vec3], order: &mut [u16; BIN_CHUNK]) {
        let order = &mut order[..dirs.len()];
        bin_by_direction(dirs, order);
        self.fill(dirs, order);
    }

    /// Fills the first `order.len()` entries with `dirs[order[i]]`: a gather, then the
    /// reciprocals and octants in loops over whole rows (the arithmetic of [`SlabRay::new`](super::SlabRay::new)
    /// and [`SlabRay::octant`](super::SlabRay::octant), lane by lane), a shape the compiler can vectorise.
    #[inline(always)]
    pub(super) fn fill(&mut self, dirs: &[Vec3], order: &[u16]) {
        let n = order.len();
        for (i, &k) in order.iter().enumerate() {
            let dir = dirs[k as usize];
            for c in 0..3 {
                self.d[c][i] = dir[c];
            }
        }
        for c in 0..3 {
            for (inv, &x) in self.inv[c][..n].iter_mut().zip(&self.d[c][..n]) {
                let safe = if x.abs() < SLAB_TINY {
                    SLAB_TINY.copysign(x)
                } else {
                    x
                };
                *inv = 1.0 / safe;
            }
        }
        let [dx, dy, dz] = &self.d;
        let [ix, iy, iz] = &self.inv;
        for (i, oct) in self.octant[..n].iter_mut().enumerate() {
            let (x, y, z) = (dx[i], dy[i], dz[i]);
            let finite =
                x.abs() < f32::INFINITY && y.abs() < f32::INFINITY && z.abs() < f32::INFINITY;
            let zero = x == 0.0 && y == 0.0 && z == 0.0;
            let o = u8::from(octant_bit(ix[i]))
                | u8::from(octant_bit(iy[i])) << 1
                | u8::from(octant_bit(iz[i])) << 2;
            *oct = if finite && !zero { o } else { Self::DEAD };
        }
    }
}

/// One group of a [`GroupRays`] chunk ([`GroupRays::group`]).
pub(super) struct Group<'a> {
    /// Direction rows, x, y, z.
    pub(super) d: [&'a [f32; GROUP]; 3],
    /// Safe reciprocal rows, x, y, z.
    pub(super) inv: [&'a [f32; GROUP]; 3],
    /// The live rays, one bit per ray of the group.
    pub(super) live: u64,
    /// Indices into [`Node8::b`](super::Node8::b) of the entry and exit plane per axis.
    pub(super) near: [usize; 3],
    pub(super) far: [usize; 3],
}
