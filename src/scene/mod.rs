//! The transfer branch's input: a glTF asset read into a neutral, world-space form.
//!
//! `asset` reads the container (.gltf + external/data-URI buffers, or .glb) into raw JSON and buffer
//! bytes; `import` turns that into [`Scene`]. Together with `export` they are the only users of the
//! `gltf` crates.

pub mod accessor;
pub mod albedo;
pub mod asset;
pub mod import;
pub mod json;
pub mod uri;

use glam::Vec3;

/// One placement of one triangle primitive in the world: a (node, mesh, primitive) triple, and
/// the GPU instance of the node when its mesh is instanced, whose vertices are transformed by
/// the node's world matrix (times the instance's).
#[derive(Debug, Clone)]
pub struct Placement {
    /// Index of the node in the glTF `nodes` array.
    pub node: usize,
    /// Index of the mesh in `meshes`.
    pub mesh: usize,
    /// Index of the primitive within the mesh.
    pub primitive: usize,
    /// The node's `EXT_mesh_gpu_instancing` instance this placement is, if the node's mesh is
    /// instanced.
    pub instance: Option<usize>,
    /// World-space vertex positions (one per output vertex).
    pub positions: Vec<Vec3>,
    /// World-space unit normals; face normals when the primitive has no NORMAL (see `unweld`).
    pub normals: Vec<Vec3>,
    /// Triangles as indices into `positions`, counter-clockwise seen from the front in world
    /// space (winding already flipped for negative-determinant transforms).
    pub triangles: Vec<[u32; 3]>,
    /// `Some(map)` when the primitive had no NORMAL and shared vertices between faces: it was
    /// unwelded, output vertex i is source vertex `map[i]`, and export must de-index every
    /// attribute of the primitive. `None`: output vertex i is source vertex i.
    pub unweld: Option<Vec<u32>>,
    /// Material index, if any.
    pub material: Option<usize>,
}

/// A primitive that is passed through untouched (POINTS, LINES, LINE_LOOP, LINE_STRIP).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Skipped {
    pub mesh: usize,
    pub primitive: usize,
    /// The glTF mode name, e.g. "POINTS".
    pub mode: &'static str,
}

/// A scene in world space: every triangle placement of the chosen glTF scene.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    pub placements: Vec<Placement>,
    pub skipped: Vec<Skipped>,
}

impl Scene {
    /// Vertices of every placement together: the length of the world mesh a bake traces.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.placements.iter().map(|p| p.positions.len()).sum()
    }
}
