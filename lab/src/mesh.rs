//! Meshes and rays of the benchmarks: a scene flattened into a triangle soup, generated torus
//! knots, and the rays a shadowed bake traces from each vertex.

use glam::Vec3;
use rayon::prelude::*;
use shbake::accel::Accel;
use shbake::error::Result;
use shbake::math::sampling::frame;
use shbake::math::sequence::Rng;
use shbake::scene::{asset, import};
use shbake::transfer::{VertexRays, DEFAULT_IMPORTANCE, DEFAULT_SAMPLER};
use std::path::Path;

/// Rays generated and traced per batch (≈ 50 MB of directions).
pub const BATCH_RAYS: usize = 1 << 22;

/// A triangle soup plus the bake vertices (position, normal) of a scene.
#[derive(Debug, Clone)]
pub struct BenchMesh {
    pub name: String,
    pub positions: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub normals: Vec<Vec3>,
}

/// Loads every placement of the default scene of a glTF/GLB file, flattened the way
/// `transfer::bake` flattens it (one bake vertex per placement vertex).
pub fn load(path: &Path) -> Result<BenchMesh> {
    let scene = import::import(&asset::read(path)?, None)?;
    let mut m = BenchMesh {
        name: path
            .file_stem()
            .map_or_else(|| "mesh".into(), |s| s.to_string_lossy().into_owned()),
        positions: Vec::new(),
        triangles: Vec::new(),
        normals: Vec::new(),
    };
    for pl in &scene.placements {
        let base = m.positions.len() as u32;
        let n = pl.positions.len();
        m.positions.extend_from_slice(&pl.positions);
        m.normals
            .extend((0..n).map(|v| pl.normals.get(v).copied().unwrap_or(Vec3::ZERO)));
        m.triangles.extend(
            pl.triangles
                .iter()
                .map(|t| t.map(|i| if (i as usize) < n { base + i } else { u32::MAX })),
        );
    }
    Ok(m)
}

/// 10k, 100k, 1M style counts.
fn human(n: usize) -> String {
    if n >= 1_000_000 && n % 1000 == 0 {
        format!("{:.0}M", n as f64 / 1e6)
    } else if n >= 1000 {
        format!("{:.0}k", n as f64 / 1e3)
    } else {
        n.to_string()
    }
}

/// Writes `mesh` as a minimal GLB (one node, one primitive with POSITION, NORMAL and u32
/// indices) so other tools (the Embree harness) trace the same geometry.
pub fn write_glb(mesh: &BenchMesh, path: &Path) -> Result<()> {
    let data = shbake::samples::MeshData {
        positions: mesh.positions.clone(),
        normals: mesh.normals.clone(),
        indices: mesh.triangles.iter().flatten().copied().collect(),
    };
    shbake::samples::write_glb(path, &[(&mesh.name, data, [1.0; 4])])
}

/// The rays of bake vertices `range`: per vertex an origin and `k` directions (vertices that a
/// bake skips — zero or non-finite normal or position — get an empty direction list).
pub struct RayBatch {
    pub origins: Vec<Vec3>,
    /// `starts[v]..starts[v + 1]` indexes `dirs` for vertex v of the batch.
    pub starts: Vec<usize>,
    pub dirs: Vec<Vec3>,
}

impl RayBatch {
    /// Generates the rays of `transfer::bake` (default sampler, cosine-weighted) for vertices
    /// `range` (global indices).
    #[must_use]
    pub fn generate(
        accel: &Accel,
        mesh: &BenchMesh,
        range: std::ops::Range<usize>,
        k: usize,
        seed: u64,
    ) -> Self {
        let mut b = RayBatch {
            origins: Vec::with_capacity(range.len()),
            starts: Vec::with_capacity(range.len() + 1),
            dirs: Vec::with_capacity(range.len() * k),
        };
        let mut rays = VertexRays::new();
        let mut weights = Vec::with_capacity(k);
        b.starts.push(0);
        for v in range {
            let p = mesh.positions[v];
            let n = mesh.normals[v].as_dvec3();
            let len2 = n.length_squared();
            if len2.is_finite() && len2 > 1e-24 && p.is_finite() {
                let (t, bt, n) = frame(n / len2.sqrt());
                b.origins.push(accel.offset_origin(p, n.as_vec3()));
                let mut rng = Rng::for_element(seed, v as u64);
                weights.clear();
                rays.generate(
                    DEFAULT_SAMPLER,
                    DEFAULT_IMPORTANCE,
                    k,
                    &mut rng,
                    (t, bt, n),
                    &mut b.dirs,
                    &mut weights,
                );
            } else {
                b.origins.push(Vec3::ZERO);
            }
            b.starts.push(b.dirs.len());
        }
        b
    }

    /// Number of vertices.
    #[must_use]
    pub fn len(&self) -> usize {
        self.origins.len()
    }

    /// True when there are no vertices.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.origins.is_empty()
    }
}

/// Which traversal to time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Traversal {
    /// [`Accel::occluded`] ray by ray.
    Fast,
    /// [`Accel::occluded_bundle`] of each vertex's rays (the bake's path).
    Bundle,
    /// [`Accel::occluded_reference`] (stock obvhs BVH2 traversal).
    Reference,
}

/// Traces every ray of `batch` (vertices in parallel chunks of 64 on the current rayon pool) and
/// returns the number occluded.
#[must_use]
pub fn trace(accel: &Accel, batch: &RayBatch, traversal: Traversal) -> u64 {
    (0..batch.len())
        .into_par_iter()
        .with_min_len(64)
        .map_init(Vec::new, |out: &mut Vec<bool>, v| {
            let o = batch.origins[v];
            let dirs = &batch.dirs[batch.starts[v]..batch.starts[v + 1]];
            let occ = |d: &&Vec3| match traversal {
                Traversal::Fast | Traversal::Bundle => accel.occluded(o, **d, f32::INFINITY),
                Traversal::Reference => accel.occluded_reference(o, **d, f32::INFINITY),
            };
            if traversal == Traversal::Bundle {
                out.resize(dirs.len(), false);
                accel.occluded_bundle(o, dirs, f32::INFINITY, out);
                return out.iter().filter(|&&b| b).count() as u64;
            }
            dirs.iter().filter(occ).count() as u64
        })
        .sum()
}

/// [`shbake::samples::torus_knot`] as a bench mesh named by its size ("torusknot-100k").
#[must_use]
pub fn torus_knot(triangles: usize) -> BenchMesh {
    let m = shbake::samples::torus_knot(triangles);
    BenchMesh {
        name: format!("torusknot-{}", human(m.indices.len() / 3)),
        positions: m.positions,
        triangles: m
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect(),
        normals: m.normals,
    }
}
