//! The clear-hemisphere test that lets a vertex skip its rays.

use super::{Accel, OFFSET_ULPS};
use glam::{Vec3, Vec3A};

/// Conservative "nothing above the tangent plane" test for skipping a vertex's rays.
/// Self-contained: it walks obvhs' BVH2 node boxes and the prepared triangles, independent of
/// the wide traversal above.
impl Accel {
    /// True only when no triangle of the scene has a point more than ε above the plane through
    /// `p` with normal `n` (the vertex's tangent plane), ε = max(`offset_abs`, 16 ULPs of
    /// p's largest coordinate) — the scale of [`Accel::offset_origin`]'s offset. Then a ray from
    /// the offset origin into the open upper hemisphere (ω·n > 0) climbs away from every
    /// triangle and can hit none (up to rays within ~ε/size radians of grazing), so the
    /// vertex's visibility is 1 and its shadowed transfer is exactly the unshadowed one.
    /// Triangles touching the plane (the vertex's own fan on a convex mesh) are allowed.
    ///
    /// The height of a triangle above a plane is largest at one of its vertices (it is linear),
    /// and of a box at the corner picked by the signs of n, so the BVH2 walk prunes every
    /// subtree whose box lies below the plane. Heights are computed in f64. A non-finite `p`
    /// or a zero / non-finite `n` is never clear.
    #[must_use]
    pub fn hemisphere_clear(&self, p: Vec3, n: Vec3) -> bool {
        let n = n.as_dvec3();
        let len = n.length();
        if !p.is_finite() || !len.is_finite() || len < 1e-12 {
            return false;
        }
        let n = n / len;
        let Some(bvh) = &self.bvh else {
            return true;
        };
        let pd = p.as_dvec3();
        let eps = f64::from(self.offset_abs)
            .max(f64::from(OFFSET_ULPS * f32::EPSILON) * f64::from(p.abs().max_element()));
        let limit = n.dot(pd) + eps;
        let height = |q: Vec3A| n.dot(Vec3::from(q).as_dvec3());
        let box_top = |mn: Vec3A, mx: Vec3A| {
            let (mn, mx) = (Vec3::from(mn).as_dvec3(), Vec3::from(mx).as_dvec3());
            let pick = |c: usize| if n[c] >= 0.0 { mx[c] } else { mn[c] };
            n.x * pick(0) + n.y * pick(1) + n.z * pick(2)
        };
        let mut stack: Vec<u32> = Vec::with_capacity(64);
        stack.push(0);
        while let Some(k) = stack.pop() {
            let Some(node) = bvh.nodes.get(k as usize) else {
                continue;
            };
            if box_top(node.aabb.min, node.aabb.max) <= limit {
                continue;
            }
            let first = node.first_index as usize;
            if node.prim_count > 0 {
                let leaf = self
                    .tris
                    .get(first..first + node.prim_count as usize)
                    .unwrap_or_default();
                for t in leaf {
                    let top = height(t.v0)
                        .max(height(t.v0 + t.e1))
                        .max(height(t.v0 + t.e2));
                    if top > limit {
                        return false;
                    }
                }
            } else {
                stack.push(node.first_index);
                stack.push(node.first_index + 1);
            }
        }
        true
    }
}
