//! glTF → [`Scene`]: world transforms, triangle assembly, accessor decoding, normals.

use super::asset::SourceAsset;
use super::Scene;
use crate::error::Result;

/// Builds the world-space scene of `scene_index` (default scene when `None`).
pub fn import(asset: &SourceAsset, scene_index: Option<usize>) -> Result<Scene> {
    let _ = (asset, scene_index);
    todo!("import")
}
