//! Decoding of glTF accessors from raw JSON + buffer bytes: every component type, normalized
//! integers (KHR_mesh_quantization), interleaved buffer views and sparse accessors, with every
//! offset and length checked against the buffer before it is read.

use super::asset::SourceAsset;
use crate::error::Result;

/// A decoded accessor: `count` elements of `components` f32 each (normalized integers mapped to
/// [0,1]/[−1,1] per the glTF spec, other integers converted exactly), element-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub count: usize,
    pub components: usize,
    pub data: Vec<f32>,
}

/// Decodes `accessors[index]` of `asset` as f32.
pub fn read_f32(asset: &SourceAsset, index: usize) -> Result<Decoded> {
    let _ = (asset, index);
    todo!("accessor::read_f32")
}

/// Decodes an index accessor (`accessors[index]`, u8/u16/u32 scalars) as u32.
pub fn read_indices(asset: &SourceAsset, index: usize) -> Result<Vec<u32>> {
    let _ = (asset, index);
    todo!("accessor::read_indices")
}
