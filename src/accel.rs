//! Ray queries against the whole scene. The only module of shbake that touches `obvhs`.

use glam::Vec3;

/// A closest hit: triangle index (into the triangle list given to [`Accel::build`]), distance
/// and barycentrics (u, v) of vertices 1 and 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub triangle: u32,
    pub t: f32,
    pub u: f32,
    pub v: f32,
}

/// A BVH over world-space triangles.
pub struct Accel {
    _private: (),
}

impl Accel {
    /// Builds the BVH over `triangles` indexing `positions`.
    #[must_use]
    pub fn build(positions: &[Vec3], triangles: &[[u32; 3]]) -> Self {
        let _ = (positions, triangles);
        todo!("Accel::build")
    }

    /// True when the segment origin + t·dir, t ∈ (0, tmax), hits any triangle.
    #[must_use]
    pub fn occluded(&self, origin: Vec3, dir: Vec3, tmax: f32) -> bool {
        let _ = (origin, dir, tmax);
        todo!("Accel::occluded")
    }

    /// The closest hit along origin + t·dir, t ∈ (0, tmax).
    #[must_use]
    pub fn closest_hit(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Option<Hit> {
        let _ = (origin, dir, tmax);
        todo!("Accel::closest_hit")
    }
}
