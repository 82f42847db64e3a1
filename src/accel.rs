//! Ray queries against the whole scene. The only module of shbake that touches `obvhs`.
//!
//! A binary BVH (obvhs PLOC build with reinsertion, `very_slow_build` preset) over padded
//! triangle boxes; leaves are intersected with our own Möller–Trumbore test ("Fast, Minimum
//! Storage Ray/Triangle Intersection", 1997) so that the ray's `tmin` is honoured exactly (BVH2
//! box tests ignore `tmin` and are conservative, so near hits are never lost; obvhs' CWBVH node
//! test would drop hits closer than 1e-4 world units).
//!
//! Robustness:
//! * triangles with a non-finite vertex, an out-of-range index or zero area (cross product of
//!   the edges is zero in f32) are left out of the BVH and never hit;
//! * boxes are padded by a few parts per million of the scene extent so the slab test (which
//!   clamps 1/d for |d| < ε) stays conservative for grazing rays;
//! * [`Accel::offset_origin`] moves a surface point off its surface along the normal with the
//!   integer-ULP method of Wächter & Binder (Ray Tracing Gems, ch. 6), with the absolute epsilon
//!   near the coordinate origin scaled by the scene extent instead of a fixed 1/65536.

use glam::{Vec3, Vec3A};
use obvhs::{aabb::Aabb, bvh2::builder::build_bvh2, bvh2::Bvh2, ray::Ray, BvhBuildParams};
use std::time::Duration;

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

/// Integer ULPs per unit normal component in [`Accel::offset_origin`]. Ray origins here are
/// exact vertex positions, not computed hit points, so far fewer ULPs than Wächter & Binder's
/// 256 suffice: the convex-mesh test passes from 4 ULPs (and 2⁻²² of the extent) and fails at
/// 1 ULP; 16 keeps a 4× margin while losing contact shadows only within ~2·10⁻⁶·|p|.
const OFFSET_ULPS: f32 = 16.0;

/// Absolute origin offset relative to the scene extent, used for coordinates close to 0 where
/// [`OFFSET_ULPS`] ULPs would be too small to clear the rounding error of the triangle test.
const OFFSET_ABS_REL: f32 = 1.0 / (1 << 20) as f32;

/// A BVH over world-space triangles.
pub struct Accel {
    /// `None` when no triangle is valid.
    bvh: Option<Bvh2>,
    /// Triangles in `bvh.primitive_indices` order (the single place the reordering happens).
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
                tris,
                original,
                offset_abs,
                offset_threshold,
            };
        }

        let pad_abs = extent * (1.0 / (1 << 20) as f32);
        let aabbs: Vec<Aabb> = tris
            .iter()
            .map(|t| {
                let (p0, p1, p2) = (t.v0, t.v0 + t.e1, t.v0 + t.e2);
                let (mn, mx) = (p0.min(p1).min(p2), p0.max(p1).max(p2));
                let pad = Vec3A::splat(pad_abs) + mn.abs().max(mx.abs()) * f32::EPSILON * 4.0;
                Aabb::new(mn - pad, mx + pad)
            })
            .collect();
        let bvh = build_bvh2(
            &aabbs,
            BvhBuildParams::very_slow_build(),
            &mut Duration::default(),
        );
        // Reorder once so leaves index `tris` directly. `primitive_indices` may repeat entries
        // (spatial splits), so the reordered arrays take its length.
        let (tris, original) = bvh
            .primitive_indices
            .iter()
            .map(|&k| (tris[k as usize], original[k as usize]))
            .unzip();
        Accel {
            bvh: Some(bvh),
            tris,
            original,
            offset_abs,
            offset_threshold,
        }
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

    /// Möller–Trumbore: (t, u, v) for a hit with t ∈ (0, tmax), else `None`. Zero determinants
    /// and NaN (from degenerate rays) fall through every comparison and miss.
    #[inline(always)]
    fn intersect(tri: &Tri, o: Vec3A, d: Vec3A, tmax: f32) -> Option<(f32, f32, f32)> {
        let pvec = d.cross(tri.e2);
        let det = tri.e1.dot(pvec);
        if det == 0.0 {
            return None;
        }
        let inv = 1.0 / det;
        let tvec = o - tri.v0;
        let u = tvec.dot(pvec) * inv;
        if !(-BARY_SLACK..=1.0 + BARY_SLACK).contains(&u) {
            return None;
        }
        let qvec = tvec.cross(tri.e1);
        let v = d.dot(qvec) * inv;
        if !(v >= -BARY_SLACK && u + v <= 1.0 + BARY_SLACK) {
            return None;
        }
        let t = tri.e2.dot(qvec) * inv;
        (t > 0.0 && t < tmax).then_some((t, u, v))
    }

    /// True when the segment origin + t·dir, t ∈ (0, tmax), hits any triangle. `dir` need not
    /// be unit (t is in units of |dir|); a non-finite origin or direction never hits.
    #[must_use]
    pub fn occluded(&self, origin: Vec3, dir: Vec3, tmax: f32) -> bool {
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

    /// The closest hit along origin + t·dir, t ∈ (0, tmax).
    #[must_use]
    pub fn closest_hit(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Option<Hit> {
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
        best.map(|(id, t, u, v)| Hit {
            triangle: self.original[id],
            t,
            u: u.clamp(0.0, 1.0),
            v: v.clamp(0.0, 1.0 - u.clamp(0.0, 1.0)),
        })
    }
}
