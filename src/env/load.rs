//! Reading (and, for samples/, writing) .hdr and .exr environment maps. The only user of `image`
//! and `exr` in shbake.

use super::EnvMap;
use crate::error::Result;
use std::path::Path;

/// Loads an equirectangular .hdr or .exr file (chosen by extension, then by magic bytes).
pub fn load(path: &Path) -> Result<EnvMap> {
    let _ = path;
    todo!("env::load")
}

/// Writes `env` as Radiance RGBE .hdr.
pub fn write_hdr(path: &Path, env: &EnvMap) -> Result<()> {
    let _ = (path, env);
    todo!("env::write_hdr")
}

/// Writes `env` as OpenEXR (float RGB, ZIP compression).
pub fn write_exr(path: &Path, env: &EnvMap) -> Result<()> {
    let _ = (path, env);
    todo!("env::write_exr")
}
