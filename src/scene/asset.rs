//! The glTF container: the original JSON (kept verbatim as a `serde_json::Value` so export can edit
//! it without losing anything) and the bytes of every buffer.

use crate::error::Result;
use std::path::{Path, PathBuf};

/// A glTF asset as read from disk.
#[derive(Debug, Clone)]
pub struct SourceAsset {
    /// The file that was read.
    pub path: PathBuf,
    /// The document, exactly as parsed (key order preserved).
    pub json: serde_json::Value,
    /// The bytes of `buffers[i]` (GLB BIN chunk, external file or data URI).
    pub buffers: Vec<Vec<u8>>,
    /// True when read from a .glb.
    pub is_glb: bool,
}

/// Reads a .gltf or .glb file and every buffer it references. URIs are resolved relative to the
/// file; absolute paths and `..` escapes out of the asset's folder are refused.
pub fn read(path: &Path) -> Result<SourceAsset> {
    let _ = path;
    todo!("asset::read")
}
