//! Output path policy: the container from the output's extension, never writing over a file
//! of the input (`--in-place` aside), image copies beside a `.gltf` written elsewhere, and the
//! atomic commit of every file (step 4 of [`super::write`]).

use super::doc::items;
use crate::error::{Error, Result};
use crate::scene::asset::SourceAsset;
use crate::scene::uri::{self, Target};
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};

/// Output container, from the output file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Format {
    Gltf,
    Glb,
}

/// Where and how the output is written.
pub(super) struct Plan {
    pub(super) format: Format,
    pub(super) out: PathBuf,
    pub(super) out_dir: PathBuf,
    pub(super) in_dir: PathBuf,
    /// `.gltf`: the `<stem>.bin` beside the output.
    pub(super) bin_path: Option<PathBuf>,
}

impl Plan {
    /// Checks the output path of `asset`: a `.gltf` or `.glb` in an existing folder that is
    /// not a file of the input. With `in_place` (`--in-place`) the asset file and its buffers
    /// may be replaced (they are in memory); images never are.
    pub(super) fn new(asset: &SourceAsset, in_place: bool, out: &Path) -> Result<Plan> {
        let format = match out
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("gltf") => Format::Gltf,
            Some("glb") => Format::Glb,
            _ => {
                return Err(Error::Usage(format!(
                    "{}: the output must end in .gltf or .glb",
                    out.display()
                )))
            }
        };
        let out_name = out
            .file_name()
            .ok_or_else(|| Error::output(out, "not a file name"))?;
        let out_dir = uri::folder(out).to_path_buf();
        let in_dir = uri::folder(&asset.path).to_path_buf();
        if !out_dir.is_dir() {
            return Err(Error::output(out, "the output folder does not exist"));
        }
        let bin_path = (format == Format::Gltf).then(|| {
            let mut stem = out.file_stem().unwrap_or(out_name).to_os_string();
            stem.push(".bin");
            out_dir.join(stem)
        });
        let inputs = input_files(asset, &in_dir);
        for target in std::iter::once(out).chain(bin_path.as_deref()) {
            let replaceable = |i: &(PathBuf, &str)| in_place && i.1 != "images";
            if inputs
                .iter()
                .any(|i| same_file(&i.0, target) && !replaceable(i))
            {
                return Err(Error::output(
                    target,
                    format!(
                        "refusing to overwrite a file of the input {}",
                        asset.path.display()
                    ),
                ));
            }
        }
        Ok(Plan {
            format,
            out: out.to_path_buf(),
            out_dir,
            in_dir,
            bin_path,
        })
    }

    /// True when the output goes into the input's folder (no image copies needed).
    pub(super) fn same_folder(&self) -> bool {
        same_file(&self.in_dir, &self.out_dir)
    }

    /// The URI of the `.bin` as the output refers to it.
    pub(super) fn bin_uri(&self) -> Option<String> {
        self.bin_path
            .as_ref()
            .and_then(|p| p.file_name())
            .map(|n| uri::encode(&n.to_string_lossy()))
    }

    /// Every file to write, in write order: image copies (skipping those already in place),
    /// the `.bin` (when not empty) and the `.gltf`, or the `.glb`.
    pub(super) fn files(
        &self,
        copies: &[(PathBuf, PathBuf)],
        mut json: Vec<u8>,
        buffer: Vec<u8>,
    ) -> Result<Vec<(PathBuf, Vec<u8>)>> {
        let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
        for (src, dst) in copies {
            let bytes = fs::read(src).map_err(|e| Error::io(src, e))?;
            if let Ok(existing) = fs::read(dst) {
                if existing == bytes {
                    continue;
                }
                return Err(Error::output(
                    dst,
                    format!(
                        "an unrelated file with different content is in the way of {}",
                        src.display()
                    ),
                ));
            }
            files.push((dst.clone(), bytes));
        }
        match self.format {
            Format::Gltf => {
                json.push(b'\n');
                if let Some(bin) = self.bin_path.clone().filter(|_| !buffer.is_empty()) {
                    files.push((bin, buffer));
                }
                files.push((self.out.clone(), json));
            }
            Format::Glb => files.push((self.out.clone(), super::glb(json, &buffer)?)),
        }
        Ok(files)
    }
}

/// Every file the input consists of, with the array it comes from ("asset", "buffers",
/// "images"). Relative URIs count even when they leave the asset's folder.
fn input_files(asset: &SourceAsset, in_dir: &Path) -> Vec<(PathBuf, &'static str)> {
    let mut files = vec![(asset.path.clone(), "asset")];
    for key in ["buffers", "images"] {
        for item in items(&asset.json, key) {
            let target = item.get("uri").and_then(Value::as_str).map(uri::classify);
            if let Some(Ok(Target::Relative(rel))) = target {
                files.push((in_dir.join(rel), key));
            }
        }
    }
    files
}

/// True when `a` and `b` exist and are the same file (or folder).
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(ma), Ok(mb)) = (fs::metadata(a), fs::metadata(b)) {
            return ma.dev() == mb.dev() && ma.ino() == mb.ino();
        }
        false
    }
    #[cfg(not(unix))]
    {
        match (fs::canonicalize(a), fs::canonicalize(b)) {
            (Ok(ca), Ok(cb)) => ca == cb,
            _ => false,
        }
    }
}
