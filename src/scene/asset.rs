//! The glTF container: the original JSON (kept verbatim as a `serde_json::Value` so export can edit
//! it without losing anything) and the bytes of every buffer.
//!
//! Reading follows the glTF 2.0 specification §4 (files, URIs) and the GLB layout of §4.4: a
//! 12-byte header (magic `glTF`, version 2, total length), a JSON chunk, then an optional BIN chunk
//! that is the content of `buffers[0]` when that buffer has no `uri`. Every length in the header and
//! chunks is checked against the file before use, and every buffer's `byteLength` against the bytes
//! actually available.

use super::json::Obj;
use super::uri;
pub use super::uri::resolve_relative;
use crate::error::{Error, Result};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// A glTF asset as read from disk.
#[derive(Debug, Clone)]
pub struct SourceAsset {
    /// The file that was read.
    pub path: PathBuf,
    /// The document, exactly as parsed (key order preserved).
    pub json: serde_json::Value,
    /// The bytes of `buffers[i]` (GLB BIN chunk, external file or data URI), truncated to the
    /// buffer's `byteLength` (a GLB BIN chunk may carry up to 3 padding bytes more).
    pub buffers: Vec<Vec<u8>>,
    /// True when read from a .glb.
    pub is_glb: bool,
    /// The folder every file the asset references must lie in (see [`uri::locate`]), when
    /// reading untrusted input; `None` follows any relative URI.
    pub root: Option<PathBuf>,
}

/// Extensions whose geometry shbake cannot decode; assets requiring or using them are refused.
pub const UNSUPPORTED_EXTENSIONS: [&str; 2] =
    ["KHR_draco_mesh_compression", "EXT_meshopt_compression"];

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// Reads a .gltf or .glb file and every buffer it references. URIs are resolved relative to the
/// file (`..` included); absolute paths and schemes other than `data:` are refused.
///
/// A file is read as GLB when its name ends in `.glb` (case-insensitive) or its first four bytes are
/// `glTF`; otherwise as JSON. Assets that require or use Draco or meshopt compression are refused
/// with [`Error::Unsupported`] naming the extension.
pub fn read(path: &Path) -> Result<SourceAsset> {
    read_within(path, None)
}

/// Like [`read`], refusing every buffer and image outside the folder `root` when one is given
/// (the rule of [`uri::locate`], for untrusted input). The asset file itself is the caller's
/// choice and is not checked.
pub fn read_within(path: &Path, root: Option<&Path>) -> Result<SourceAsset> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_within(path, root, &bytes)
}

/// Like [`read`], with the file's content already in memory: `path` names the asset in errors,
/// selects GLB by its extension and is the base for relative buffer URIs.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<SourceAsset> {
    parse_within(path, None, bytes)
}

/// [`parse`] with the `root` rule of [`read_within`].
pub fn parse_within(path: &Path, root: Option<&Path>, bytes: &[u8]) -> Result<SourceAsset> {
    let named_glb = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"));
    let is_glb = named_glb || bytes.starts_with(GLB_MAGIC);
    let (json_bytes, bin) = if is_glb {
        split_glb(path, bytes)?
    } else {
        (bytes, None)
    };
    // Tolerate a UTF-8 BOM and NUL padding of the JSON chunk (seen from some exporters).
    let json_bytes = json_bytes
        .strip_prefix(b"\xEF\xBB\xBF")
        .unwrap_or(json_bytes);
    let end = json_bytes
        .iter()
        .rposition(|&b| b != 0)
        .map_or(0, |i| i + 1);
    let json: Value = serde_json::from_slice(&json_bytes[..end])
        .map_err(|e| Error::invalid(path, format!("invalid JSON: {e}")))?;
    let obj = Obj::new(path, "", &json)?;
    check_version(&obj)?;
    check_extensions(&obj)?;
    let buffers = load_buffers(&obj, root, bin)?;
    Ok(SourceAsset {
        path: path.to_path_buf(),
        json,
        buffers,
        is_glb,
        root: root.map(Path::to_path_buf),
    })
}

/// Splits a GLB file into its JSON chunk and optional BIN chunk, checking every length.
fn split_glb<'a>(path: &Path, bytes: &'a [u8]) -> Result<(&'a [u8], Option<&'a [u8]>)> {
    let bad = |m: String| Error::invalid(path, format!("GLB: {m}"));
    let u32_at = |off: usize| -> Option<u32> {
        let b = bytes.get(off..off.checked_add(4)?)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    if bytes.len() < 12 {
        return Err(bad(format!(
            "file is {} bytes, shorter than the 12-byte header",
            bytes.len()
        )));
    }
    if !bytes.starts_with(GLB_MAGIC) {
        return Err(bad("wrong magic (expected \"glTF\")".into()));
    }
    let version = u32_at(4).unwrap_or(0);
    if version != 2 {
        return Err(bad(format!(
            "unsupported container version {version} (expected 2)"
        )));
    }
    let length = u32_at(8).unwrap_or(0) as usize;
    if length != bytes.len() {
        return Err(bad(format!(
            "header length {length} does not match the file size {}",
            bytes.len()
        )));
    }
    let mut offset = 12usize;
    let mut json = None;
    let mut bin = None;
    let mut index = 0usize;
    while offset < length {
        let (Some(chunk_len), Some(chunk_type)) = (u32_at(offset), u32_at(offset + 4)) else {
            return Err(bad(format!(
                "chunk {index} header at byte {offset} is truncated"
            )));
        };
        let start = offset + 8;
        let end = start
            .checked_add(chunk_len as usize)
            .filter(|&e| e <= length)
            .ok_or_else(|| {
                bad(format!(
                    "chunk {index} length {chunk_len} at byte {offset} runs past the end of the file"
                ))
            })?;
        let data = &bytes[start..end];
        match (index, chunk_type) {
            (0, CHUNK_JSON) => json = Some(data),
            (0, _) => return Err(bad("the first chunk is not a JSON chunk".into())),
            (1, CHUNK_BIN) => bin = Some(data),
            (_, CHUNK_JSON) => return Err(bad(format!("chunk {index} is a second JSON chunk"))),
            (_, CHUNK_BIN) => return Err(bad(format!("chunk {index} is a second BIN chunk"))),
            _ => {} // Unknown chunk types are ignored (spec §4.4.3.1).
        }
        // Chunks are 4-byte aligned; tolerate a missing final padding.
        offset = end.checked_add(3).map_or(end, |e| (e & !3).min(length));
        index += 1;
    }
    let json = json.ok_or_else(|| bad("no JSON chunk".into()))?;
    Ok((json, bin))
}

/// `asset.version` must be present and of major version 2.
fn check_version(root: &Obj) -> Result<()> {
    let (ptr, asset) = root
        .opt_obj("asset")?
        .ok_or_else(|| root.err("missing required member \"asset\""))?;
    let asset = Obj::new(root.path, &ptr, asset)?;
    let version = asset
        .opt_str("version")?
        .ok_or_else(|| asset.err("missing required member \"version\""))?;
    let major = version.split('.').next().unwrap_or("");
    if major != "2" {
        return Err(asset.err_key(
            "version",
            format!("glTF version {version:?} is not supported (expected 2.x)"),
        ));
    }
    Ok(())
}

/// Refuses Draco and meshopt: as required extensions, on any primitive or on any buffer view.
fn check_extensions(root: &Obj) -> Result<()> {
    let path = root.path;
    for key in ["extensionsRequired"] {
        if let Some(list) = root.opt_array(key)? {
            for name in list.iter().filter_map(Value::as_str) {
                if UNSUPPORTED_EXTENSIONS.contains(&name) {
                    return Err(Error::unsupported(
                        path,
                        format!("{key} lists {name}: compressed geometry is not supported; decompress the asset first (e.g. `gltf-transform copy`)"),
                    ));
                }
            }
        }
    }
    let uses = |v: &Value| -> Option<&'static str> {
        let ext = v.get("extensions")?;
        UNSUPPORTED_EXTENSIONS
            .iter()
            .copied()
            .find(|n| ext.get(n).is_some())
    };
    for (mi, mesh) in array(&root.value["meshes"]).iter().enumerate() {
        for (pi, prim) in array(&mesh["primitives"]).iter().enumerate() {
            if let Some(name) = uses(prim) {
                return Err(Error::unsupported(
                    path,
                    format!("/meshes/{mi}/primitives/{pi} uses {name}: compressed geometry is not supported"),
                ));
            }
        }
    }
    for (i, view) in array(&root.value["bufferViews"]).iter().enumerate() {
        if let Some(name) = uses(view) {
            return Err(Error::unsupported(
                path,
                format!("/bufferViews/{i} uses {name}: compressed geometry is not supported"),
            ));
        }
    }
    Ok(())
}

fn array(v: &Value) -> &[Value] {
    v.as_array().map_or(&[], Vec::as_slice)
}

/// Loads every `buffers[i]`: GLB BIN chunk, data URI or external file.
fn load_buffers(root: &Obj, within: Option<&Path>, bin: Option<&[u8]>) -> Result<Vec<Vec<u8>>> {
    let path = root.path;
    let list = root.opt_array("buffers")?.map_or(&[][..], Vec::as_slice);
    let mut out = Vec::with_capacity(list.len());
    for (i, b) in list.iter().enumerate() {
        let ptr = format!("/buffers/{i}");
        let buf = Obj::new(path, &ptr, b)?;
        let byte_length = buf.req_usize("byteLength")?;
        let mut data = match buf.opt_str("uri")? {
            None => match (i, bin) {
                (0, Some(bin)) => bin.to_vec(),
                _ => {
                    return Err(buf.err(if bin.is_some() || i > 0 {
                        "buffer has no uri (only buffers[0] may use the GLB BIN chunk)"
                    } else {
                        "buffer has no uri and the file has no GLB BIN chunk"
                    }))
                }
            },
            Some(uri) => uri::read(path, within, &ptr, uri)?,
        };
        if data.len() < byte_length {
            return Err(buf.err(format!(
                "byteLength {byte_length} exceeds the {} bytes of data available",
                data.len()
            )));
        }
        data.truncate(byte_length);
        out.push(data);
    }
    Ok(out)
}
