//! Per-vertex diffuse transfer vectors g_i = ∫ g(ω)·y_i(ω) dω (Sloan et al. 2002, eq. 7 and 8),
//! for ρ = 1 (the shader multiplies by the material's base colour). Parallel over vertices; each
//! vertex draws from its own RNG stream so results do not depend on threads.

use crate::scene::Scene;

/// Which transfer to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransferKind {
    /// (1/π)·max(n·ω, 0), computed exactly from the clamped-cosine zonal harmonics.
    Unshadowed,
    /// V(ω)·(1/π)·max(n·ω, 0), V by occlusion rays against every triangle of the scene.
    Shadowed,
}

impl TransferKind {
    /// The name used on the command line and in the extension.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            TransferKind::Unshadowed => "unshadowed",
            TransferKind::Shadowed => "shadowed",
        }
    }
}

/// Options of a transfer bake.
#[derive(Debug, Clone)]
pub struct TransferOptions {
    pub kind: TransferKind,
    pub bands: usize,
    /// Rays per vertex (shadowed).
    pub samples: usize,
    pub seed: u64,
}

/// Transfer of every placement: `coeffs[p]` holds n² f32 per vertex of `scene.placements[p]`,
/// vertex-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Transfer {
    pub bands: usize,
    pub coeffs: Vec<Vec<f32>>,
    /// Occlusion rays traced.
    pub rays: u64,
}

/// Computes the transfer of every vertex of `scene`. `progress` is called with the number of
/// vertices just finished (from any thread).
pub fn bake(scene: &Scene, opts: &TransferOptions, progress: &(dyn Fn(usize) + Sync)) -> Transfer {
    let _ = (scene, opts, progress);
    todo!("transfer::bake")
}
