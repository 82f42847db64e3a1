//! The glTF container: the original JSON (kept verbatim as a `serde_json::Value` so export can edit
//! it without losing anything) and the bytes of every buffer.
//!
//! Reading follows the glTF 2.0 specification §4 (files, URIs) and the GLB layout of §4.4: a
//! 12-byte header (magic `glTF`, version 2, total length), a JSON chunk, then an optional BIN chunk
//! that is the content of `buffers[0]` when that buffer has no `uri`. Every length in the header and
//! chunks is checked against the file before use, and every buffer's `byteLength` against the bytes
//! actually available.

use super::json::Obj;
use crate::error::{Error, Result};
use base64::Engine as _;
use serde_json::Value;
use std::path::{Component, Path, PathBuf};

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
}

/// Extensions whose geometry shbake cannot decode; assets requiring or using them are refused.
pub const UNSUPPORTED_EXTENSIONS: [&str; 2] =
    ["KHR_draco_mesh_compression", "EXT_meshopt_compression"];

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// Reads a .gltf or .glb file and every buffer it references. URIs are resolved relative to the
/// file; absolute paths and `..` escapes out of the asset's folder are refused.
///
/// A file is read as GLB when its name ends in `.glb` (case-insensitive) or its first four bytes are
/// `glTF`; otherwise as JSON. Assets that require or use Draco or meshopt compression are refused
/// with [`Error::Unsupported`] naming the extension.
pub fn read(path: &Path) -> Result<SourceAsset> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse(path, &bytes)
}

/// Like [`read`], with the file's content already in memory: `path` names the asset in errors,
/// selects GLB by its extension and is the base for relative buffer URIs.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<SourceAsset> {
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
    let root = Obj::new(path, "", &json)?;
    check_version(&root)?;
    check_extensions(&root)?;
    let buffers = load_buffers(&root, bin)?;
    Ok(SourceAsset {
        path: path.to_path_buf(),
        json,
        buffers,
        is_glb,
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
fn load_buffers(root: &Obj, bin: Option<&[u8]>) -> Result<Vec<Vec<u8>>> {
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
            Some(uri) => load_uri(path, &ptr, uri)?,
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

/// Bytes of a buffer URI: a `data:` URI, or a relative reference to a file inside the asset's
/// folder. Absolute paths, other schemes and `..` escapes are refused.
fn load_uri(path: &Path, ptr: &str, uri: &str) -> Result<Vec<u8>> {
    let at = |m: String| Error::invalid_at(path, format!("{ptr}/uri"), m);
    if let Some(rest) = uri.strip_prefix("data:") {
        let (header, payload) = rest
            .split_once(',')
            .ok_or_else(|| at("data URI without a ',' separator".into()))?;
        return if header.ends_with(";base64") {
            let cleaned: String = payload.chars().filter(|c| !c.is_whitespace()).collect();
            base64::engine::general_purpose::STANDARD
                .decode(cleaned.as_bytes())
                .map_err(|e| at(format!("invalid base64 in data URI: {e}")))
        } else {
            percent_decode(payload).ok_or_else(|| at("invalid percent-encoding in data URI".into()))
        };
    }
    let rel = resolve_relative(uri).map_err(at)?;
    let base = path.parent().unwrap_or(Path::new(""));
    let file = base.join(&rel);
    // Symbolic links could still lead outside the folder: compare canonical paths.
    let cannot = |f: &Path, e: std::io::Error| at(format!("cannot read {}: {e}", f.display()));
    let canon_base = std::fs::canonicalize(if base.as_os_str().is_empty() {
        Path::new(".")
    } else {
        base
    })
    .map_err(|e| cannot(base, e))?;
    let canon_file = std::fs::canonicalize(&file).map_err(|e| cannot(&file, e))?;
    if !canon_file.starts_with(&canon_base) {
        return Err(at(format!(
            "URI {uri:?} resolves outside the asset's folder (through a symbolic link)"
        )));
    }
    std::fs::read(&canon_file).map_err(|e| cannot(&file, e))
}

/// Percent-decodes `uri` and normalises it into a relative path that stays inside the asset's
/// folder. Refuses schemes, absolute paths, drive letters, NUL bytes and `..` escapes.
pub fn resolve_relative(uri: &str) -> std::result::Result<PathBuf, String> {
    if uri.is_empty() {
        return Err("empty URI".into());
    }
    // A scheme is `ALPHA *( ALPHA / DIGIT / "+" / "-" / "." ) ":"` before any '/', '?' or '#'.
    if let Some(colon) = uri.find(':') {
        let head = &uri[..colon];
        if !head.contains(['/', '?', '#']) {
            return Err(format!(
                "URI {uri:?} has a scheme (only data: URIs and relative paths are supported)"
            ));
        }
    }
    // Query and fragment are not part of the path.
    let path_part = uri.split(['?', '#']).next().unwrap_or("");
    let decoded =
        percent_decode(path_part).ok_or_else(|| format!("invalid percent-encoding in {uri:?}"))?;
    let decoded =
        String::from_utf8(decoded).map_err(|_| format!("URI {uri:?} is not UTF-8 once decoded"))?;
    if decoded.contains('\0') {
        return Err(format!("URI {uri:?} contains a NUL byte"));
    }
    if decoded.starts_with(['/', '\\']) || decoded.contains(':') {
        return Err(format!("URI {uri:?} is an absolute path"));
    }
    let mut parts: Vec<&str> = Vec::new();
    for seg in decoded.split(['/', '\\']) {
        match seg {
            "" | "." => {}
            ".." => {
                if parts.pop().is_none() {
                    return Err(format!("URI {uri:?} escapes the asset's folder"));
                }
            }
            s => parts.push(s),
        }
    }
    if parts.is_empty() {
        return Err(format!("URI {uri:?} names no file"));
    }
    let out: PathBuf = parts.iter().collect();
    // Belt and braces: only plain components may remain.
    if out.components().all(|c| matches!(c, Component::Normal(_))) {
        Ok(out)
    } else {
        Err(format!("URI {uri:?} is not a plain relative path"))
    }
}

/// RFC 3986 percent-decoding; `None` on a malformed escape.
fn percent_decode(s: &str) -> Option<Vec<u8>> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b.get(i + 1..i + 3)?;
            let hex = std::str::from_utf8(hex).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_uris() {
        assert_eq!(resolve_relative("a.bin").unwrap(), PathBuf::from("a.bin"));
        assert_eq!(
            resolve_relative("sub/../b%20c.bin").unwrap(),
            PathBuf::from("b c.bin")
        );
        assert_eq!(
            resolve_relative("./x/y.bin").unwrap(),
            ["x", "y.bin"].iter().collect::<PathBuf>()
        );
        for bad in [
            "../a.bin",
            "../../etc/passwd",
            "x/../../a.bin",
            "%2e%2e/a.bin",
            "..%2fa.bin",
            "..\\a.bin",
            "/etc/passwd",
            "%2Fetc/passwd",
            "C:/x.bin",
            "file:///etc/passwd",
            "http://example.com/a.bin",
            "a%00.bin",
            "a%zz.bin",
            "",
            ".",
        ] {
            assert!(resolve_relative(bad).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn percent() {
        assert_eq!(percent_decode("a%41%2f").unwrap(), b"aA/");
        assert!(percent_decode("%4").is_none());
    }
}
