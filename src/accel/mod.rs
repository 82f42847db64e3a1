//! Ray queries against the whole scene. The only module of shbake that touches `obvhs`.
//!
//! A binary BVH (obvhs: large triangles pre-split into several boxes, PLOC build with
//! reinsertion; `build::build_binary`) over padded boxes; leaves are intersected with
//! our own Möller–Trumbore test ("Fast, Minimum Storage Ray/Triangle Intersection", 1997) so
//! that the ray's `tmin` is honoured exactly (BVH2 box tests ignore `tmin` and are
//! conservative, so near hits are never lost; obvhs' CWBVH node test would drop hits closer
//! than 1e-4 world units).
//!
//! Traversal: the BVH2 is collapsed into the SAH-optimal 8-wide BVH (Wald, Benthin & Boulos 2008,
//! "Getting rid of packets"; the dynamic programme of Ylitie, Karras & Laine 2017, which also picks
//! the leaves, [`collapse`]) whose child boxes are stored as structure-of-arrays, so one node is a
//! single 8-lane slab test. A leaf holds the triangles of a BVH2 subtree (up to [`MAX_LEAF`]); for
//! occlusion they are also packed 8 to a structure-of-arrays block (the leaves of one node share
//! blocks, `build::share_packs`) and tested 8 lanes at once with the operations, in the order, of
//! the scalar Möller–Trumbore (bit-identical per lane, `lanes::PackTerms`). So every vector path
//! and the simple obvhs traversal ([`Accel::occluded_reference`], [`Accel::closest_hit_reference`],
//! kept for tests) answer identically whenever both box tests are conservative, which the
//! padding below ensures. The slab test uses the same sub-then-multiply arithmetic everywhere
//! (no FMA), so results do not depend on the CPU.
//!
//! Bundles ([`Accel::occluded_bundle`], the shadowed bake's query): all rays of a vertex share
//! one origin, so they traverse the wide BVH up to 64 at a time as a ray stream (one node fetch
//! per group, then one 8-lane test per live ray; Fuetterling et al. 2015, "Accelerated Single Ray
//! Tracing for Wide Vector Units", and Embree's ray streams): the origin-only terms are computed
//! once per node (plane − origin) and once per 8 triangles (everything of the triangle test but
//! three dot products with the direction), each ray keeps the scalar test's operations and
//! order, and rays drop out as they are occluded. The stream exists for AVX-512 (`stream512`,
//! two rays per 16-lane operation) and, written once over an 8-lane register (`lanes::Lanes8`),
//! for AVX2 and portable code (`stream8`); [`Simd`] picks the path at run time.
//!
//! Robustness:
//! * triangles with a non-finite vertex, an out-of-range index or zero area (cross product of
//!   the edges is zero in f32) are left out of the BVH and never hit;
//! * boxes are padded by a few parts per million of the scene extent so the slab test (which
//!   clamps 1/d for |d| < ε) stays conservative for grazing rays;
//! * [`Accel::offset_origin`] moves a surface point off its surface along the normal with the
//!   integer-ULP method of Wächter & Binder (Ray Tracing Gems, ch. 6), with the absolute epsilon
//!   near the coordinate origin scaled by the scene extent instead of a fixed 1/65536.

mod binning;
mod build;
mod bundle;
mod hemisphere;
mod lanes;
mod simd;
#[cfg(target_arch = "x86_64")]
mod stream512;
mod stream8;

pub use simd::{Simd, SIMD_ENV};

use crate::error::{Error, Result};
use build::{build_binary, collapse};
use glam::{Vec3, Vec3A};
use obvhs::bvh2::Bvh2;
use obvhs::ray::Ray;

/// A closest hit: triangle index (into the triangle list given to [`Accel::build`]), distance
/// and barycentrics (u, v) of vertices 1 and 2: the hit point is (1−u−v)·p0 + u·p1 + v·p2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub triangle: u32,
    pub t: f32,
    pub u: f32,
    pub v: f32,
}

/// A triangle prepared for Möller–Trumbore: a vertex and the two edges leaving it.
#[derive(Debug, Clone, Copy)]
struct Tri {
    v0: Vec3A,
    e1: Vec3A,
    e2: Vec3A,
}

/// Slack on the barycentric bounds (relative): makes triangles a hair larger than exact so that
/// rays through a shared edge cannot slip between the two triangles by rounding.
const BARY_SLACK: f32 = 1.0 / (1 << 20) as f32;

/// The sign bit of an f32.
const SIGN_BIT: u32 = 0x8000_0000;

/// Integer ULPs per unit normal component in [`Accel::offset_origin`]. Ray origins here are
/// exact vertex positions, not computed hit points, so far fewer ULPs than Wächter & Binder's
/// 256 suffice: the convex-mesh test passes from 4 ULPs (and 2⁻²² of the extent) and fails at
/// 1 ULP; 16 keeps a 4× margin while losing contact shadows only within ~2·10⁻⁶·|p|.
const OFFSET_ULPS: f32 = 16.0;

/// Absolute origin offset relative to the scene extent, used for coordinates close to 0 where
/// [`OFFSET_ULPS`] ULPs would be too small to clear the rounding error of the triangle test.
const OFFSET_ABS_REL: f32 = 1.0 / (1 << 20) as f32;

/// Cost of one ray's test against one 8-lane [`TriPack`] relative to one 8-wide node test, in
/// the SAH cost of [`collapse`]. The profile of the stream puts the per-ray loops at about 13
/// and 7 cycles; measured (A/B in one run, best of alternated rounds, 1 thread, K = 256):
/// 1.0, 1.5, 2.0 and 3.0 within noise of each other on the saw.
const PACK_COST: f32 = 1.5;

/// Most triangles [`collapse`] merges into one wide leaf (two packs): +1% over one pack (8) on
/// the saw, within noise on the helmet, in the same A/B.
const MAX_LEAF: u32 = 16;

/// Rays per triangle from which [`Accel::build_for`] runs obvhs' reinsertion over every node
/// (`very_slow_build`); below it over [`LIGHT_REINSERTION`] of them. A cost model measured on
/// the saw (198k triangles; AMD EPYC, AVX2, 2 threads): the light pass builds in 0.33 s instead
/// of 0.90 s, saving 2.9 µs per triangle, and its tree traces 4–11% slower (medians and bests of
/// 12 alternated rounds), 2.5–6.9 ns per ray at 16 Mrays/s; so it wins below 420–1160 rays per
/// triangle. 600 keeps the default bakes (256–512 rays per vertex, about one vertex per
/// triangle) on the light tree.
const FULL_REINSERTION_RAYS: f64 = 600.0;

/// Share of the nodes obvhs' reinsertion pass moves for a light build ([`FULL_REINSERTION_RAYS`]):
/// its `slow_build` preset's ratio.
const LIGHT_REINSERTION: f32 = 0.2;

/// Tag of a leaf in [`Node8::child`]; the low bits are the first triangle in `Accel::tris`.
const LEAF: u32 = 1 << 31;
// `Accel::stream` reads the leaf tags of a node as the sign bits of its 8 child entries.
const _: () = assert!(LEAF == 1 << 31);

/// Traversal stack depth of the wide BVH. Each node pushes at most 7 more entries than it pops,
/// so trees deeper than (STACK − 1)/7 levels fall back to the reference traversal (never seen:
/// a balanced 8-wide tree over 2³¹ triangles is 11 levels deep).
const STACK: usize = 256;

/// One node of the 8-wide BVH: child boxes as structure of arrays (`b[0..3]` the x, y, z minima,
/// `b[3..6]` the maxima; unused slots are the empty box +∞..−∞, which no ray hits), and per
/// child either an inner node index or `LEAF | first triangle` with `count` triangles.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Node8 {
    b: [[f32; 8]; 6],
    child: [u32; 8],
    count: [u32; 8],
}

impl Node8 {
    const EMPTY: Node8 = Node8 {
        b: [
            [f32::INFINITY; 8],
            [f32::INFINITY; 8],
            [f32::INFINITY; 8],
            [f32::NEG_INFINITY; 8],
            [f32::NEG_INFINITY; 8],
            [f32::NEG_INFINITY; 8],
        ],
        child: [0; 8],
        count: [0; 8],
    };
}

/// Up to 8 triangles of one leaf as structure of arrays for an 8-lane Möller–Trumbore test:
/// `c[0..3]` v0, `c[3..6]` e1, `c[6..9]` e2 (x, y, z each). Unused lanes are all zero: their
/// determinant is 0, so they never hit.
#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct TriPack {
    c: [[f32; 8]; 9],
}

impl TriPack {
    /// Up to 8 triangles in lanes 0, 1, …; the remaining lanes stay zero.
    fn new<'a>(tris: impl IntoIterator<Item = &'a Tri>) -> Self {
        let mut p = TriPack { c: [[0.0; 8]; 9] };
        for (lane, t) in tris.into_iter().take(8).enumerate() {
            for (k, v) in [t.v0, t.e1, t.e2].iter().enumerate() {
                for c in 0..3 {
                    p.c[3 * k + c][lane] = v[c];
                }
            }
        }
        p
    }
}

/// Bits of [`Node8::count`] holding a leaf's triangle count; the bits above hold its first
/// [`TriPack`].
const COUNT_BITS: u32 = 8;

/// A leaf's [`Node8::count`] entry for `tris` triangles from pack `first_pack` on.
fn leaf_count(first_pack: usize, tris: usize) -> u32 {
    ((first_pack as u32) << COUNT_BITS) | tris as u32
}

/// The first pack and the triangle count of a leaf's [`Node8::count`] entry: the leaf's
/// triangles are lanes of the ⌈count/8⌉ packs from the first (whose other lanes may hold other
/// leaves' triangles, `build::share_packs`).
#[inline(always)]
fn leaf_packs(count: u32) -> (usize, usize) {
    (
        (count >> COUNT_BITS) as usize,
        (count & ((1 << COUNT_BITS) - 1)) as usize,
    )
}

/// A ray prepared for slab tests: origin, a safe reciprocal direction, and for each axis the
/// index into [`Node8::b`] of the near (entry) and far (exit) plane.
#[derive(Clone, Copy)]
struct SlabRay {
    o: [f32; 3],
    inv: [f32; 3],
    near: [usize; 3],
    far: [usize; 3],
}

/// Direction components with |d_c| below this (2⁻⁶⁴) are treated as ±2⁻⁶⁴ (sign kept) before
/// 1/d, so the reciprocal stays finite: then (plane − o)·(1/d) is never NaN, and the ray moves
/// by at most 2⁻⁶⁴·t sideways, far inside the box padding. [`SlabRay::new`] and
/// [`GroupRays::prepare`](binning::GroupRays::prepare) both apply it.
const SLAB_TINY: f32 = 1.0 / (1u64 << 63) as f32 / 2.0;

/// Octant bit c of a ray whose reciprocal direction component is `inv_c`: set unless
/// inv_c ≥ 0, i.e. when the ray enters a box through its maximum plane on axis c.
#[inline(always)]
fn octant_bit(inv_c: f32) -> bool {
    inv_c < 0.0 || inv_c.is_nan()
}

/// Indices into [`Node8::b`] of the near (entry) and far (exit) plane per axis for a ray of
/// octant `oct` ([`octant_bit`]s x, y, z): the minimum plane is entered first on an axis whose
/// bit is clear, the maximum plane on one whose bit is set.
#[inline(always)]
fn slab_planes(oct: u8) -> ([usize; 3], [usize; 3]) {
    let near = [0, 1, 2].map(|c| if oct >> c & 1 == 0 { c } else { c + 3 });
    (near, near.map(|k| if k < 3 { k + 3 } else { k - 3 }))
}

impl SlabRay {
    /// A ray from `o` along `d`, its reciprocal safe by [`SLAB_TINY`].
    #[inline(always)]
    fn new(o: Vec3A, d: Vec3A) -> Self {
        let inv = |x: f32| {
            if x.abs() < SLAB_TINY {
                1.0 / SLAB_TINY.copysign(x)
            } else {
                1.0 / x
            }
        };
        let inv = [inv(d.x), inv(d.y), inv(d.z)];
        let (near, far) = slab_planes(SlabRay::octant(inv));
        SlabRay {
            o: [o.x, o.y, o.z],
            inv,
            near,
            far,
        }
    }

    /// The octant of reciprocal direction `inv` ([`octant_bit`] of x, y, z).
    #[inline(always)]
    fn octant(inv: [f32; 3]) -> u8 {
        (0..3).map(|c| u8::from(octant_bit(inv[c])) << c).sum()
    }
}

/// The slab test of one ray against the 8 boxes of a node, lane by lane: entry distance
/// tn = max(0, max_c (near_c − o_c)/d_c), exit tf = min(tmax, min_c (far_c − o_c)/d_c), hit when
/// tn ≤ tf. Returns the hit mask and tn.
#[inline(always)]
fn slab8_scalar(n: &Node8, r: &SlabRay, tmax: f32) -> (u32, [f32; 8]) {
    let mut mask = 0;
    let mut tn = [0.0_f32; 8];
    for (i, tn) in tn.iter_mut().enumerate() {
        let t = |k: usize, c: usize| (n.b[k][i] - r.o[c]) * r.inv[c];
        let near = t(r.near[0], 0)
            .max(t(r.near[1], 1))
            .max(t(r.near[2], 2).max(0.0));
        let far = t(r.far[0], 0)
            .min(t(r.far[1], 1))
            .min(t(r.far[2], 2).min(tmax));
        *tn = near;
        mask |= u32::from(near <= far) << i;
    }
    (mask, tn)
}

/// [`slab8_scalar`] with AVX2 (identical arithmetic: sub, mul, min, max, no FMA).
///
/// # Safety
/// The CPU must support AVX (checked by the caller with `is_x86_feature_detected!`).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn slab8_avx(n: &Node8, r: &SlabRay, tmax: f32) -> (u32, [f32; 8]) {
    use std::arch::x86_64::*;
    // SAFETY: AVX is available (caller's contract); the loads read 8 f32 of 32-byte aligned rows
    // (`Node8` is 64-byte aligned and every row is 32 bytes).
    unsafe {
        let t = |k: usize, c: usize| {
            let plane = _mm256_load_ps(n.b[k].as_ptr());
            _mm256_mul_ps(
                _mm256_sub_ps(plane, _mm256_set1_ps(r.o[c])),
                _mm256_set1_ps(r.inv[c]),
            )
        };
        let near = _mm256_max_ps(
            _mm256_max_ps(t(r.near[0], 0), t(r.near[1], 1)),
            _mm256_max_ps(t(r.near[2], 2), _mm256_setzero_ps()),
        );
        let far = _mm256_min_ps(
            _mm256_min_ps(t(r.far[0], 0), t(r.far[1], 1)),
            _mm256_min_ps(t(r.far[2], 2), _mm256_set1_ps(tmax)),
        );
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32;
        let mut tn = [0.0_f32; 8];
        _mm256_storeu_ps(tn.as_mut_ptr(), near);
        (mask, tn)
    }
}

/// A BVH over world-space triangles.
pub struct Accel {
    /// `None` when no triangle is valid.
    bvh: Option<Bvh2>,
    /// The 8-wide BVH collapsed from `bvh` (root at 0); empty when `bvh` is `None` or when the
    /// tree is too deep for [`STACK`] (then queries use the reference traversal).
    nodes: Vec<Node8>,
    /// Leaf triangles of the wide BVH packed 8 at a time (for the AVX any-hit test).
    packs: Vec<TriPack>,
    /// The traversal path ([`Simd::selected`] at build, or [`Accel::set_simd`]); AVX for single
    /// rays from [`Simd::Avx2`] up.
    simd: Simd,
    /// Triangles in leaf order: each wide leaf and each BVH2 leaf is a contiguous run (split
    /// triangles appear once per leaf they are in).
    tris: Vec<Tri>,
    /// Input index of each entry of `tris`.
    original: Vec<u32>,
    /// Absolute offset used by [`Accel::offset_origin`] for coordinates near 0.
    offset_abs: f32,
    /// Below this magnitude a coordinate is offset by `offset_abs` instead of by ULPs.
    offset_threshold: f32,
}

impl std::fmt::Debug for Accel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Accel")
            .field("triangles", &self.tris.len())
            .field("offset_abs", &self.offset_abs)
            .finish_non_exhaustive()
    }
}

impl Accel {
    /// Builds the BVH over `triangles` indexing `positions`. Triangles with an out-of-range
    /// index, a non-finite vertex or zero area are skipped (they can never be hit).
    #[must_use]
    pub fn build(positions: &[Vec3], triangles: &[[u32; 3]]) -> Self {
        Self::build_for(positions, triangles, u64::MAX)
    }

    /// [`Accel::build`] for a caller that will trace about `rays` rays: below
    /// [`FULL_REINSERTION_RAYS`] rays per triangle the BVH gets the lighter reinsertion pass
    /// (`build::build_binary`), whose saved build time outweighs its slower rays. The answers are
    /// the same either way; only speed differs.
    #[must_use]
    pub fn build_for(positions: &[Vec3], triangles: &[[u32; 3]], rays: u64) -> Self {
        let mut tris = Vec::with_capacity(triangles.len());
        let mut original = Vec::with_capacity(triangles.len());
        let mut lo = Vec3A::splat(f32::INFINITY);
        let mut hi = Vec3A::splat(f32::NEG_INFINITY);
        for (i, tri) in triangles.iter().enumerate() {
            let fetch = |k: u32| positions.get(k as usize).copied().filter(|p| p.is_finite());
            let (Some(p0), Some(p1), Some(p2)) = (fetch(tri[0]), fetch(tri[1]), fetch(tri[2]))
            else {
                continue;
            };
            let (p0, p1, p2) = (Vec3A::from(p0), Vec3A::from(p1), Vec3A::from(p2));
            let (e1, e2) = (p1 - p0, p2 - p0);
            let n = e1.cross(e2);
            if !n.is_finite() || n == Vec3A::ZERO {
                continue;
            }
            lo = lo.min(p0.min(p1).min(p2));
            hi = hi.max(p0.max(p1).max(p2));
            tris.push(Tri { v0: p0, e1, e2 });
            original.push(i as u32);
        }

        let extent = if tris.is_empty() {
            1.0
        } else {
            (hi - lo).max_element().max(f32::MIN_POSITIVE)
        };
        // Keep the absolute epsilon a normal float well clear of the denormal range.
        let offset_abs = (extent * OFFSET_ABS_REL).max(f32::MIN_POSITIVE * 65536.0);
        let offset_threshold = offset_abs / (OFFSET_ULPS * f32::EPSILON);

        if tris.is_empty() {
            return Accel {
                bvh: None,
                nodes: Vec::new(),
                packs: Vec::new(),
                simd: Simd::selected(),
                tris,
                original,
                offset_abs,
                offset_threshold,
            };
        }

        let full = rays as f64 >= FULL_REINSERTION_RAYS * tris.len() as f64;
        let mut bvh = build_binary(&tris, extent * (1.0 / (1 << 20) as f32), full);
        // `collapse` lays out each wide leaf's triangles as one run (split triangles once per
        // leaf they are in) and re-points the BVH2 leaves to match.
        let (nodes, packs, order) = collapse(&mut bvh, &tris);
        let (tris, original): (Vec<Tri>, Vec<u32>) = order
            .iter()
            .map(|&k| (tris[k as usize], original[k as usize]))
            .unzip();
        Accel {
            bvh: Some(bvh),
            nodes,
            packs,
            simd: Simd::selected(),
            tris,
            original,
            offset_abs,
            offset_threshold,
        }
    }

    /// Selects the traversal path (every path gives the same answers). An error names a path
    /// this CPU cannot run, and leaves the path as it was.
    pub fn set_simd(&mut self, simd: Simd) -> Result<()> {
        if !simd.is_available() {
            return Err(Error::Usage(format!(
                "the {simd} traversal needs CPU features this machine lacks"
            )));
        }
        self.simd = simd;
        Ok(())
    }

    /// The traversal path in use.
    #[must_use]
    pub fn simd(&self) -> Simd {
        self.simd
    }

    /// The path [`Accel::occluded_bundle`] runs: [`Accel::simd`], except that bundles are
    /// traced ray by ray ([`Simd::Scalar`]) when the wide BVH is absent.
    #[must_use]
    pub fn bundle_path(&self) -> Simd {
        if self.nodes.is_empty() {
            Simd::Scalar
        } else {
            self.simd
        }
    }

    /// True when single rays use the AVX box and triangle tests.
    fn single_avx(&self) -> bool {
        cfg!(target_arch = "x86_64") && self.simd >= Simd::Avx2
    }

    /// True when queries use the 8-wide BVH (false only for an empty scene or a tree too deep
    /// for the fixed stack, which then use the reference traversal).
    #[must_use]
    pub fn is_wide(&self) -> bool {
        !self.nodes.is_empty()
    }

    /// Number of triangles that can be hit (after dropping degenerate ones; counts repeats of
    /// split triangles).
    #[must_use]
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// True when no triangle can be hit.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// The absolute offset applied near the coordinate origin by [`Accel::offset_origin`]
    /// (2⁻¹⁸ × the scene's largest bounding-box side).
    #[must_use]
    pub fn offset_abs(&self) -> f32 {
        self.offset_abs
    }

    /// A ray origin for leaving the surface at `p` on the side of unit normal `n` without
    /// hitting the surface itself (Wächter & Binder 2019, "A Fast and Robust Method for
    /// Avoiding Self-Intersection", Ray Tracing Gems ch. 6): each coordinate moves by
    /// 64·n_c integer ULPs away from p_c, or by `offset_abs`·n_c when |p_c| is small. The
    /// offset is thus relative to the coordinate's magnitude (≈ 8·10⁻⁶) and never below a
    /// fixed fraction (2⁻¹⁸) of the scene extent, at any scene scale or translation.
    #[must_use]
    pub fn offset_origin(&self, p: Vec3, n: Vec3) -> Vec3 {
        let comp = |p: f32, n: f32| -> f32 {
            if p.abs() < self.offset_threshold {
                p + self.offset_abs * n
            } else {
                // |p| ≥ threshold ≫ 64 ULPs, so the bit arithmetic never crosses zero.
                let of = (OFFSET_ULPS * n) as i32;
                let of = if p < 0.0 { -of } else { of };
                f32::from_bits((p.to_bits() as i32).wrapping_add(of) as u32)
            }
        };
        Vec3::new(comp(p.x, n.x), comp(p.y, n.y), comp(p.z, n.z))
    }

    /// A ray, or `None` when its origin or direction is not finite (those never hit anything).
    fn ray(origin: Vec3, dir: Vec3, tmax: f32) -> Option<Ray> {
        if !origin.is_finite() || !dir.is_finite() || dir == Vec3::ZERO || tmax.is_nan() {
            return None;
        }
        Some(Ray::new(origin.into(), dir.into(), 0.0, tmax))
    }

    /// Möller–Trumbore: (t, u, v) for a hit with t ∈ (0, tmax), else `None`.
    ///
    /// The triple products are grouped by what they depend on (scalar triple product identity
    /// a·(b×c) = b·(c×a)): det = d·(e2×e1), u·det = d·(e2×tvec), v·det = d·(tvec×e1),
    /// t·det = e2·(tvec×e1). Every vector left of d depends only on the origin and the
    /// triangle, so [`Accel::stream`] computes them once for a group of rays from one origin
    /// and each ray pays three dot products.
    ///
    /// Division-free (as Embree's Möller test): the scaled u·det, v·det, t·det take det's sign
    /// off (a sign-bit xor, exact), and are compared with |det| times the bounds, so no
    /// reciprocal sits on the path from the ray to the answer; t, u and v are divided out only
    /// for a hit (so the t returned may round up to tmax itself). |det| = 0 fails
    /// `t < tmax·|det|` (0 or NaN) and NaN fails every comparison, so degenerate triangles and
    /// rays miss. All the vector versions of this test keep these
    /// operations in this order, so they answer bit for bit like it.
    #[inline(always)]
    fn intersect(tri: &Tri, o: Vec3A, d: Vec3A, tmax: f32) -> Option<(f32, f32, f32)> {
        let det = d.dot(tri.e2.cross(tri.e1));
        let sign = det.to_bits() & SIGN_BIT;
        let flip = |x: f32| f32::from_bits(x.to_bits() ^ sign);
        let abs = det.abs();
        let tvec = o - tri.v0;
        let u = flip(d.dot(tri.e2.cross(tvec)));
        let (lo, hi) = (-BARY_SLACK * abs, (1.0 + BARY_SLACK) * abs);
        if !(u >= lo && u <= hi) {
            return None;
        }
        let qvec = tvec.cross(tri.e1);
        let v = flip(d.dot(qvec));
        if !(v >= lo && u + v <= hi) {
            return None;
        }
        let t = flip(tri.e2.dot(qvec));
        if !(t > 0.0 && t < tmax * abs) {
            return None;
        }
        let inv = 1.0 / abs;
        Some((t * inv, u * inv, v * inv))
    }

    /// True when the segment origin + t·dir, t ∈ (0, tmax), hits any triangle. `dir` need not
    /// be unit (t is in units of |dir|); a non-finite origin or direction never hits.
    #[must_use]
    pub fn occluded(&self, origin: Vec3, dir: Vec3, tmax: f32) -> bool {
        if self.nodes.is_empty() {
            return self.occluded_reference(origin, dir, tmax);
        }
        let Some(ray) = Self::ray(origin, dir, tmax) else {
            return false;
        };
        let (o, d) = (ray.origin, ray.direction);
        #[cfg(target_arch = "x86_64")]
        if self.single_avx() {
            // SAFETY: the AVX2 and AVX-512 paths are only selected on CPUs with AVX.
            return unsafe { self.occluded_avx(o, d, tmax) };
        }
        self.occluded_wide(0, o, d, tmax, slab8_scalar, |first, count| {
            let (_, n) = leaf_packs(count);
            self.tris[first..first + n]
                .iter()
                .any(|tri| Self::intersect(tri, o, d, tmax).is_some())
        })
    }

    /// [`Accel::occluded_wide`] compiled with AVX enabled.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn occluded_avx(&self, o: Vec3A, d: Vec3A, tmax: f32) -> bool {
        // SAFETY: AVX is enabled in this function (caller's contract).
        unsafe { self.occluded_avx_from(0, o, d, tmax) }
    }

    /// [`Accel::occluded_avx`] of the subtree rooted at wide node `start`.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn occluded_avx_from(&self, start: u32, o: Vec3A, d: Vec3A, tmax: f32) -> bool {
        // SAFETY: AVX is enabled in this function (caller's contract).
        self.occluded_wide(
            start,
            o,
            d,
            tmax,
            |n, r, t| unsafe { slab8_avx(n, r, t) },
            |_, count| {
                let (first, n) = leaf_packs(count);
                self.packs[first..first + n.div_ceil(8)]
                    .iter()
                    .any(|p| unsafe {
                        lanes::PackTerms::<std::arch::x86_64::__m256>::new(p, o)
                            .hits(d.into(), tmax)
                            != 0
                    })
            },
        )
    }

    /// Any-hit traversal of the wide BVH; `slab` tests one node's 8 boxes, `leaf(first, count)`
    /// a leaf's triangles (`first` into `tris`, `count` as in [`Node8::count`]).
    #[inline(always)]
    fn occluded_wide(
        &self,
        start: u32,
        o: Vec3A,
        d: Vec3A,
        tmax: f32,
        slab: impl Fn(&Node8, &SlabRay, f32) -> (u32, [f32; 8]),
        leaf: impl Fn(usize, u32) -> bool,
    ) -> bool {
        let r = SlabRay::new(o, d);
        let mut stack = [0_u32; STACK];
        let mut sp = 0;
        let mut node = start;
        loop {
            let n = &self.nodes[node as usize];
            let (mut mask, _) = slab(n, &r, tmax);
            while mask != 0 {
                let i = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let c = n.child[i];
                if c & LEAF != 0 {
                    if leaf((c & !LEAF) as usize, n.count[i]) {
                        return true;
                    }
                } else {
                    stack[sp] = c;
                    sp += 1;
                }
            }
            if sp == 0 {
                return false;
            }
            sp -= 1;
            node = stack[sp];
        }
    }

    /// The simple traversal [`Accel::occluded`] is checked against: obvhs' BVH2 `ray_traverse_miss`
    /// with the same leaf test. Slower; kept for tests and benchmarks.
    #[must_use]
    pub fn occluded_reference(&self, origin: Vec3, dir: Vec3, tmax: f32) -> bool {
        let (Some(bvh), Some(ray)) = (&self.bvh, Self::ray(origin, dir, tmax)) else {
            return false;
        };
        let (o, d) = (ray.origin, ray.direction);
        let tris = &self.tris;
        !bvh.ray_traverse_miss(ray, |_, id| match Self::intersect(&tris[id], o, d, tmax) {
            Some((t, _, _)) => t,
            None => f32::INFINITY,
        })
    }

    /// The closest hit along origin + t·dir, t ∈ (0, tmax). When two triangles are hit at the
    /// same t (a shared edge), either may be reported.
    #[must_use]
    pub fn closest_hit(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Option<Hit> {
        if self.nodes.is_empty() {
            return self.closest_hit_reference(origin, dir, tmax);
        }
        let ray = Self::ray(origin, dir, tmax)?;
        let (o, d) = (ray.origin, ray.direction);
        #[cfg(target_arch = "x86_64")]
        let best = if self.single_avx() {
            // SAFETY: the AVX2 and AVX-512 paths are only selected on CPUs with AVX.
            unsafe { self.closest_avx(o, d, tmax) }
        } else {
            self.closest_wide(o, d, tmax, slab8_scalar)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let best = self.closest_wide(o, d, tmax, slab8_scalar);
        best.map(|(id, t, u, v)| self.hit(id, t, u, v))
    }

    /// [`Accel::closest_wide`] compiled with AVX enabled.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn closest_avx(&self, o: Vec3A, d: Vec3A, tmax: f32) -> Option<(usize, f32, f32, f32)> {
        // SAFETY: AVX is enabled in this function (caller's contract).
        self.closest_wide(o, d, tmax, |n, r, t| unsafe { slab8_avx(n, r, t) })
    }

    /// Closest-hit traversal of the wide BVH: children are visited nearest entry first and a
    /// popped node is skipped when its entry distance is beyond the closest hit so far.
    #[inline(always)]
    fn closest_wide(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmax: f32,
        slab: impl Fn(&Node8, &SlabRay, f32) -> (u32, [f32; 8]),
    ) -> Option<(usize, f32, f32, f32)> {
        let r = SlabRay::new(o, d);
        let mut stack = [(0_u32, 0.0_f32); STACK];
        let mut sp = 1;
        let mut tmax = tmax;
        let mut best = None;
        while sp > 0 {
            sp -= 1;
            let (node, tn) = stack[sp];
            if tn > tmax {
                continue;
            }
            let n = &self.nodes[node as usize];
            let (mut mask, tnear) = slab(n, &r, tmax);
            let base = sp;
            while mask != 0 {
                let i = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let c = n.child[i];
                if c & LEAF != 0 {
                    let first = (c & !LEAF) as usize;
                    let (_, count) = leaf_packs(n.count[i]);
                    for id in first..first + count {
                        if let Some((t, u, v)) = Self::intersect(&self.tris[id], o, d, tmax) {
                            tmax = t;
                            best = Some((id, t, u, v));
                        }
                    }
                } else {
                    // Insert keeping [base, sp) sorted by decreasing entry distance, so the
                    // nearest child is popped first.
                    let e = (c, tnear[i]);
                    let mut j = sp;
                    while j > base && stack[j - 1].1 < e.1 {
                        stack[j] = stack[j - 1];
                        j -= 1;
                    }
                    stack[j] = e;
                    sp += 1;
                }
            }
        }
        best
    }

    /// The input-indexed [`Hit`] of entry `id` of `tris`.
    fn hit(&self, id: usize, t: f32, u: f32, v: f32) -> Hit {
        Hit {
            triangle: self.original[id],
            t,
            u: u.clamp(0.0, 1.0),
            v: v.clamp(0.0, 1.0 - u.clamp(0.0, 1.0)),
        }
    }

    /// The simple traversal [`Accel::closest_hit`] is checked against: obvhs' BVH2 `ray_traverse`
    /// with the same leaf test. Slower; kept for tests and benchmarks.
    #[must_use]
    pub fn closest_hit_reference(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Option<Hit> {
        let (Some(bvh), Some(ray)) = (&self.bvh, Self::ray(origin, dir, tmax)) else {
            return None;
        };
        let (o, d) = (ray.origin, ray.direction);
        let tris = &self.tris;
        let mut best: Option<(usize, f32, f32, f32)> = None;
        let mut hit = obvhs::ray::RayHit::none();
        bvh.ray_traverse(ray, &mut hit, |r, id| {
            match Self::intersect(&tris[id], o, d, r.tmax) {
                Some((t, u, v)) => {
                    best = Some((id, t, u, v));
                    t
                }
                None => f32::INFINITY,
            }
        });
        best.map(|(id, t, u, v)| self.hit(id, t, u, v))
    }
}

#[cfg(test)]
mod tests;
