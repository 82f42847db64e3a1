//! Writes the baked asset: edits the original JSON value (never re-serialises a typed document),
//! appends the coefficient accessors and the extension, consolidates buffers, writes atomically.
//!
//! What [`write`] does, in order:
//! 0. Re-bake: an `EXT_lights_image_based` light an earlier `--ibl-compat` bake wrote (marked
//!    [`IBL_MARKER`]) is removed with its images, their bufferViews and bytes; later image and
//!    bufferView indices are renumbered (the only case where existing indices change).
//! 1. Instancing: every node after the first that places a given mesh shares an already baked
//!    version of it when their transfers are the same (bit-identical, or for ray-traced
//!    transfers within [`Baked::tolerance`]; see `share_error`), and otherwise gets its own
//!    copy of the mesh (the world-space transfer differs per placement); a copy shares the
//!    original attribute accessors and gets its own SH attributes.
//! 2. Per placement: attributes listed by an earlier `EXT_sh_radiance_transfer` on the primitive
//!    are removed (re-bake), the primitive is de-indexed when it was unwelded
//!    ([`Placement::unweld`]), and the new SH attributes are added after the primitive's own sets
//!    ([`crate::pack`]). When an old SH accessor has exactly the new size and nothing else uses it,
//!    the new data overwrite it in place; otherwise new accessors are appended and the old ones
//!    stay in the file, unreferenced (indices of other objects never change).
//! 3. All buffers are consolidated into one (each original buffer at a 16-byte aligned offset,
//!    bufferViews re-pointed), followed by the new data (4-byte aligned views).
//!    `.glb`: one BIN chunk, external images embedded. `.gltf`: one `<stem>.bin` beside the
//!    output; relative image files are copied next to the output when it is in another folder.
//! 4. Every file is written to a temporary file in its target folder and renamed; on error
//!    nothing is left behind. The input is never overwritten.
//!
//! The JSON keeps its key order and the text of every number that was not changed
//! (`serde_json` `preserve_order` + `arbitrary_precision`); new keys are appended in a fixed
//! order, so the same input and transfer give byte-identical output.

use crate::error::{Error, Result};
use crate::extension::{self, Environment};
use crate::pack::{self, Packed, Packing, Storage};
use crate::scene::asset::SourceAsset;
use crate::scene::Placement;
use crate::transfer::Transfer;
use serde_json::{Map, Number, Value};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs;
use std::io::Write;
use std::path::{Component, Path, PathBuf};

/// glTF `ARRAY_BUFFER` bufferView target.
const ARRAY_BUFFER: u64 = 34962;
/// glTF FLOAT component type.
const FLOAT: u64 = 5126;
/// Alignment of each original buffer inside the consolidated buffer.
const BUFFER_ALIGN: usize = 16;
/// Alignment of each new bufferView (glTF: 4 for vertex attributes).
const VIEW_ALIGN: usize = 4;
/// `extras` key and value marking the `EXT_lights_image_based` light and images shbake wrote
/// (`--ibl-compat`): every bake removes the marked ones of an earlier bake first.
pub const IBL_MARKER: (&str, &str) = ("shbake", "ibl-compat");

/// Everything the bake produced, to be written into the asset.
#[derive(Debug, Clone)]
pub struct Baked<'a> {
    /// The placements the transfer was computed for (`transfer.coeffs[p]` ↔ `placements[p]`).
    pub placements: &'a [Placement],
    pub transfer: &'a Transfer,
    /// Transfer kind name ("unshadowed", "shadowed").
    pub kind: &'a str,
    /// Visibility rays per vertex (0 for unshadowed).
    pub samples: usize,
    /// Point set and hemisphere warp of the rays (`None` for unshadowed), recorded as the
    /// extension's `sampler` and `importance`.
    pub sampler: Option<&'a str>,
    pub importance: Option<&'a str>,
    /// Projected environments (replace any environments of an earlier bake).
    pub environments: Vec<Environment>,
    /// Index into `environments` every baked primitive refers to.
    pub default_environment: usize,
    pub packing: Packing,
    /// Component type of the SH accessors (f32, or quantized per coefficient: spec eq. 15).
    pub storage: Storage,
    /// Allow the output (and, for .gltf, its .bin) to replace the input's own files
    /// (`--in-place`). The input is already in memory and the write is still atomic.
    pub in_place: bool,
    /// Instancing: a node may share the baked mesh of another node placing the same mesh when
    /// their transfers are bit-identical, or, for ray-traced transfers (`kind` not
    /// "unshadowed"), when the relative RMS difference of their shaded radiance under the
    /// baked environments is at most this ([`crate::bake::BakeOptions::tolerance`]; 0: only
    /// bit-identical transfers share).
    pub tolerance: f64,
}

/// A node that shares the baked mesh of another node placing the same mesh (instancing).
#[derive(Debug, Clone, PartialEq)]
pub struct SharedMesh {
    /// The sharing node.
    pub node: usize,
    /// The mesh the node placed in the input.
    pub mesh: usize,
    /// The output mesh it now places (holding `with_node`'s transfer).
    pub output_mesh: usize,
    /// The node whose transfer is stored.
    pub with_node: usize,
    /// Relative RMS difference of the shaded radiance between the two nodes' transfers, worst
    /// over the baked environments (0: bit-identical). At most [`Baked::tolerance`].
    pub error: f64,
}

/// What [`write`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WriteSummary {
    /// Files written (output, `.bin`, copied images), in write order.
    pub files: Vec<PathBuf>,
    /// Engine-limit and re-bake warnings, each naming its mesh/primitive.
    pub warnings: Vec<String>,
    /// Meshes copied because several nodes placed them with different transfers.
    pub duplicated_meshes: usize,
    /// Nodes that share an already baked mesh instead of getting a copy (instancing: their
    /// transfer is the same, see [`SharedMesh`]).
    pub shared_meshes: usize,
    /// Every sharing node, in node order, with the measured difference it costs.
    pub shared: Vec<SharedMesh>,
    /// Bytes of SH coefficient data the shared meshes did not add (alignment padding aside).
    pub bytes_saved: u64,
    /// Re-bake: (lights, images, bufferViews) of an earlier bake's `EXT_lights_image_based`
    /// output that were removed ([`IBL_MARKER`]); a new light, if any, replaces them.
    pub ibl_removed: (usize, usize, usize),
    /// Primitives de-indexed because they were unwelded.
    pub deindexed_primitives: usize,
    /// Accessors appended (SH coefficients and de-indexed attributes).
    pub accessors_added: usize,
    /// Old SH accessors whose data were overwritten in place (re-bake, same size).
    pub accessors_reused: usize,
    /// Old SH accessors no longer referenced by their primitive (left in the file).
    pub accessors_orphaned: usize,
    /// Bytes of new data appended to the consolidated buffer (with alignment padding).
    pub bytes_added: u64,
    /// Total length of the consolidated buffer.
    pub buffer_bytes: u64,
}

/// Output container, from the output file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Gltf,
    Glb,
}

/// Writes `asset` with the baked transfer to `out` (`.gltf` or `.glb`).
pub fn write(asset: &SourceAsset, baked: &Baked, out: &Path) -> Result<WriteSummary> {
    write_with_ibl(asset, baked, None, out)
}

/// [`write`], also writing `ibl` as an `EXT_lights_image_based` light referenced by glTF scene
/// `ibl.1` (the asset's default scene when `None`); see [`Doc::add_ibl`].
pub fn write_with_ibl(
    asset: &SourceAsset,
    baked: &Baked,
    ibl: Option<(&crate::env::ibl::Ibl, Option<usize>)>,
    out: &Path,
) -> Result<WriteSummary> {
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
    let out_dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let in_dir = match asset.path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !out_dir.is_dir() {
        return Err(Error::output(out, "the output folder does not exist"));
    }
    let bin_path = (format == Format::Gltf).then(|| {
        let mut stem = out.file_stem().unwrap_or(out_name).to_os_string();
        stem.push(".bin");
        out_dir.join(stem)
    });

    // Never write over anything the input consists of.
    let inputs = input_files(asset, &in_dir);
    for target in std::iter::once(out).chain(bin_path.as_deref()) {
        // --in-place: the asset file and its buffers may be replaced (they are in memory);
        // images never are.
        let replaceable = |i: &(PathBuf, &str)| baked.in_place && i.1 != "images";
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

    let mut doc = Doc::new(asset)?;
    let mut summary = WriteSummary::default();
    doc.strip_ibl(&mut summary)?;
    doc.bake(baked, &mut summary)?;
    if let Some((light, scene)) = ibl {
        doc.add_ibl(light, scene, &mut summary)?;
    }

    let same_folder = same_file(&in_dir, &out_dir);
    let copies = doc.images(format, &in_dir, &out_dir, same_folder)?;
    let bin_uri = bin_path
        .as_ref()
        .and_then(|p| p.file_name())
        .map(|n| encode_uri(&n.to_string_lossy()));
    let buffer = doc.consolidate(bin_uri.as_deref())?;
    summary.bytes_added = doc.appended.len() as u64;
    summary.buffer_bytes = buffer.len() as u64;

    let mut json = serde_json::to_vec_pretty(&doc.json)
        .map_err(|e| Error::Internal(format!("serialising the output JSON: {e}")))?;
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    for (src, dst) in &copies {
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
    match format {
        Format::Gltf => {
            json.push(b'\n');
            if let Some(bin) = bin_path.filter(|_| !buffer.is_empty()) {
                files.push((bin, buffer));
            }
            files.push((out.to_path_buf(), json));
        }
        Format::Glb => files.push((out.to_path_buf(), glb(json, &buffer)?)),
    }
    commit(&files)?;
    summary.files = files.into_iter().map(|(p, _)| p).collect();
    Ok(summary)
}

/// The elements of the array `v[key]` (none when absent or not an array).
fn items<'a>(v: &'a Value, key: &str) -> impl Iterator<Item = &'a Value> {
    v.get(key).and_then(Value::as_array).into_iter().flatten()
}

/// The GLB container (glTF 2.0 §4.4): 12-byte header, JSON chunk padded with spaces, BIN chunk
/// (when `bin` is not empty) padded with zeros; every chunk 4-byte aligned. The one GLB writer
/// of shbake (also used for the generated sample and benchmark meshes).
pub fn glb(mut json: Vec<u8>, bin: &[u8]) -> Result<Vec<u8>> {
    while json.len() % 4 != 0 {
        json.push(b' ');
    }
    let bin_padded = bin.len().div_ceil(4) * 4;
    let total = 12 + 8 + json.len() + if bin.is_empty() { 0 } else { 8 + bin_padded };
    let total32 = u32::try_from(total)
        .map_err(|_| Error::Internal(format!("GLB of {total} bytes exceeds 4 GiB")))?;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total32.to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin_padded as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(bin);
        out.resize(total, 0);
    }
    Ok(out)
}

/// Every file the input consists of, with the array it comes from ("asset", "buffers",
/// "images").
fn input_files(asset: &SourceAsset, in_dir: &Path) -> Vec<(PathBuf, &'static str)> {
    let mut files = vec![(asset.path.clone(), "asset")];
    for key in ["buffers", "images"] {
        for item in items(&asset.json, key) {
            if let Some(rel) = item
                .get("uri")
                .and_then(Value::as_str)
                .and_then(relative_uri_path)
            {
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

/// The relative file path of a URI: `None` for data URIs, URLs with a scheme, and absolute
/// paths. Percent-escapes are decoded. `..` components are kept (callers check).
fn relative_uri_path(uri: &str) -> Option<PathBuf> {
    if uri.starts_with("data:") || uri.starts_with('/') || uri.starts_with('\\') {
        return None;
    }
    // A scheme ("http:", "file:", "C:") before any '/'.
    if let Some(colon) = uri.find(':') {
        if !uri[..colon].contains('/') {
            return None;
        }
    }
    let decoded = decode_uri(uri)?;
    let path = PathBuf::from(decoded);
    if path.is_absolute() {
        return None;
    }
    Some(path)
}

/// Percent-decoding (RFC 3986); `None` for malformed escapes or non-UTF-8 results.
fn decode_uri(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = uri.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// Percent-encodes a file name for a relative URI (RFC 3986 unreserved characters kept).
fn encode_uri(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'.' | b'_' | b'~') {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// True when the relative path stays inside its base folder (no `..`, root or prefix).
fn stays_inside(path: &Path) -> bool {
    path.components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

/// Writes every file to a temporary file in its folder, then renames them all into place. On
/// error the temporary files, files already renamed into new places, and folders created are
/// removed.
fn commit(files: &[(PathBuf, Vec<u8>)]) -> Result<()> {
    struct Staged {
        temps: Vec<PathBuf>,
        created_files: Vec<PathBuf>,
        created_dirs: Vec<PathBuf>,
        done: bool,
    }
    impl Drop for Staged {
        fn drop(&mut self) {
            if self.done {
                return;
            }
            for t in self.temps.iter().chain(&self.created_files) {
                let _ = fs::remove_file(t);
            }
            for d in self.created_dirs.iter().rev() {
                let _ = fs::remove_dir(d);
            }
        }
    }
    let mut staged = Staged {
        temps: Vec::new(),
        created_files: Vec::new(),
        created_dirs: Vec::new(),
        done: false,
    };
    let mut temps = Vec::with_capacity(files.len());
    for (n, (path, bytes)) in files.iter().enumerate() {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        // Create missing folders (image copies into subfolders), remembering them for cleanup.
        let mut missing = Vec::new();
        let mut d = dir.as_path();
        while !d.as_os_str().is_empty() && !d.exists() {
            missing.push(d.to_path_buf());
            d = match d.parent() {
                Some(p) => p,
                None => break,
            };
        }
        for m in missing.into_iter().rev() {
            fs::create_dir(&m).map_err(|e| Error::output(&m, e.to_string()))?;
            staged.created_dirs.push(m);
        }
        let name = path
            .file_name()
            .ok_or_else(|| Error::output(path, "not a file name"))?;
        let temp = dir.join(format!(
            ".{}.shbake-{}-{n}.tmp",
            name.to_string_lossy(),
            std::process::id()
        ));
        let mut f = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temp)
            .map_err(|e| {
                // Name the file the user asked for; the temporary name is a detail.
                Error::output(
                    path,
                    format!("cannot create a temporary file in {}: {e}", dir.display()),
                )
            })?;
        staged.temps.push(temp.clone());
        f.write_all(bytes)
            .and_then(|()| f.sync_all())
            .map_err(|e| Error::output(path, e.to_string()))?;
        temps.push(temp);
    }
    for ((path, _), temp) in files.iter().zip(&temps) {
        let existed = path.exists();
        fs::rename(temp, path).map_err(|e| Error::output(path, e.to_string()))?;
        staged.temps.retain(|t| t != temp);
        if !existed {
            staged.created_files.push(path.clone());
        }
    }
    staged.done = true;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Accessor elements as raw bytes.

/// Raw elements of an accessor: `count` elements of `elem_size` bytes each (matrix columns keep
/// their 4-byte padding), sparse substitution applied.
///
/// The byte-level sibling of `scene::accessor::read_f32`: export copies accessors' bytes as they
/// are, where import decodes them to floats.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Elements {
    pub component_type: u64,
    /// Accessor type, e.g. "VEC3".
    pub kind: String,
    pub count: usize,
    pub elem_size: usize,
    pub bytes: Vec<u8>,
}

/// Bytes of one component of `component_type` (5120–5126), or `None` for an unknown type.
#[must_use]
pub fn component_size(component_type: u64) -> Option<usize> {
    match component_type {
        5120 | 5121 => Some(1),
        5122 | 5123 => Some(2),
        5125 | 5126 => Some(4),
        _ => None,
    }
}

/// (columns, rows) of an accessor type: vectors are one column.
fn type_shape(kind: &str) -> Option<(usize, usize)> {
    Some(match kind {
        "SCALAR" => (1, 1),
        "VEC2" => (1, 2),
        "VEC3" => (1, 3),
        "VEC4" => (1, 4),
        "MAT2" => (2, 2),
        "MAT3" => (3, 3),
        "MAT4" => (4, 4),
        _ => return None,
    })
}

/// Byte size of one column: matrix columns start on 4-byte boundaries (glTF §3.6.2.4).
fn column_bytes(cols: usize, rows: usize, comp: usize) -> usize {
    if cols > 1 {
        (rows * comp).div_ceil(4) * 4
    } else {
        rows * comp
    }
}

fn get_usize(v: &Value, key: &str) -> Option<Option<usize>> {
    match v.get(key) {
        None => Some(None),
        Some(x) => x.as_u64().and_then(|n| usize::try_from(n).ok()).map(Some),
    }
}

/// Reads the raw elements of `accessors[index]` of (`json`, `buffers`), checking every offset
/// and length against the buffers; `path` names the file in errors.
pub fn read_elements_bytes(
    path: &Path,
    json: &Value,
    buffers: &[Vec<u8>],
    index: usize,
) -> Result<Elements> {
    let ptr = format!("/accessors/{index}");
    let bad = |p: &str, m: &str| Error::invalid_at(path, p.to_string(), m.to_string());
    let acc = json
        .get("accessors")
        .and_then(|a| a.get(index))
        .filter(|a| a.is_object())
        .ok_or_else(|| bad(&ptr, "no such accessor"))?;
    let component_type = acc
        .get("componentType")
        .and_then(Value::as_u64)
        .ok_or_else(|| bad(&ptr, "missing componentType"))?;
    let comp = component_size(component_type)
        .ok_or_else(|| bad(&ptr, &format!("invalid componentType {component_type}")))?;
    let kind = acc
        .get("type")
        .and_then(Value::as_str)
        .ok_or_else(|| bad(&ptr, "missing type"))?;
    let (cols, rows) =
        type_shape(kind).ok_or_else(|| bad(&ptr, &format!("invalid type {kind}")))?;
    let elem_size = cols * column_bytes(cols, rows, comp);
    let count = get_usize(acc, "count")
        .flatten()
        .ok_or_else(|| bad(&ptr, "missing or invalid count"))?;
    let total = count
        .checked_mul(elem_size)
        .ok_or_else(|| bad(&ptr, "count too large"))?;
    let mut bytes = vec![0u8; total];

    if let Some(view) =
        get_usize(acc, "bufferView").ok_or_else(|| bad(&ptr, "invalid bufferView"))?
    {
        let offset = get_usize(acc, "byteOffset")
            .ok_or_else(|| bad(&ptr, "invalid byteOffset"))?
            .unwrap_or(0);
        let (data, stride) = view_bytes(path, json, buffers, view)?;
        let stride = stride.unwrap_or(elem_size);
        if count > 0 {
            let end = (count - 1)
                .checked_mul(stride)
                .and_then(|x| x.checked_add(offset))
                .and_then(|x| x.checked_add(elem_size))
                .ok_or_else(|| bad(&ptr, "accessor range overflows"))?;
            if end > data.len() {
                return Err(bad(
                    &ptr,
                    &format!(
                        "accessor needs {end} bytes of bufferView {view}, which has {}",
                        data.len()
                    ),
                ));
            }
            for (i, dst) in bytes.chunks_exact_mut(elem_size).enumerate() {
                let s = offset + i * stride;
                dst.copy_from_slice(&data[s..s + elem_size]);
            }
        }
    }

    if let Some(sparse) = acc.get("sparse") {
        let sptr = format!("{ptr}/sparse");
        let n = get_usize(sparse, "count")
            .flatten()
            .ok_or_else(|| bad(&sptr, "missing count"))?;
        let ind = sparse
            .get("indices")
            .ok_or_else(|| bad(&sptr, "missing indices"))?;
        let val = sparse
            .get("values")
            .ok_or_else(|| bad(&sptr, "missing values"))?;
        let ict = ind
            .get("componentType")
            .and_then(Value::as_u64)
            .ok_or_else(|| bad(&sptr, "missing indices.componentType"))?;
        let isz = match ict {
            5121 => 1,
            5123 => 2,
            5125 => 4,
            _ => return Err(bad(&sptr, &format!("invalid indices componentType {ict}"))),
        };
        let slice = |obj: &Value, size: usize, what: &str| -> Result<Vec<u8>> {
            let view = get_usize(obj, "bufferView")
                .flatten()
                .ok_or_else(|| bad(&sptr, &format!("missing {what}.bufferView")))?;
            let off = get_usize(obj, "byteOffset")
                .ok_or_else(|| bad(&sptr, &format!("invalid {what}.byteOffset")))?
                .unwrap_or(0);
            let (data, _) = view_bytes(path, json, buffers, view)?;
            let len = n
                .checked_mul(size)
                .and_then(|l| l.checked_add(off))
                .ok_or_else(|| bad(&sptr, "sparse range overflows"))?;
            data.get(off..len)
                .map(<[u8]>::to_vec)
                .ok_or_else(|| bad(&sptr, &format!("{what} exceed bufferView {view}")))
        };
        let indices = slice(ind, isz, "indices")?;
        let values = slice(val, elem_size, "values")?;
        for (k, value) in values.chunks_exact(elem_size.max(1)).take(n).enumerate() {
            let raw = &indices[k * isz..(k + 1) * isz];
            let i = match isz {
                1 => usize::from(raw[0]),
                2 => usize::from(u16::from_le_bytes([raw[0], raw[1]])),
                _ => u32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]) as usize,
            };
            if i >= count {
                return Err(bad(&sptr, &format!("sparse index {i} ≥ count {count}")));
            }
            bytes[i * elem_size..(i + 1) * elem_size].copy_from_slice(value);
        }
    }
    Ok(Elements {
        component_type,
        kind: kind.to_string(),
        count,
        elem_size,
        bytes,
    })
}

/// The bytes of `bufferViews[view]` and its byteStride.
fn view_bytes<'b>(
    path: &Path,
    json: &Value,
    buffers: &'b [Vec<u8>],
    view: usize,
) -> Result<(&'b [u8], Option<usize>)> {
    let ptr = format!("/bufferViews/{view}");
    let bad = |m: String| Error::invalid_at(path, ptr.clone(), m);
    let bv = json
        .get("bufferViews")
        .and_then(|a| a.get(view))
        .filter(|a| a.is_object())
        .ok_or_else(|| bad("no such bufferView".into()))?;
    let buffer = get_usize(bv, "buffer")
        .flatten()
        .ok_or_else(|| bad("missing buffer".into()))?;
    let offset = get_usize(bv, "byteOffset")
        .ok_or_else(|| bad("invalid byteOffset".into()))?
        .unwrap_or(0);
    let length = get_usize(bv, "byteLength")
        .flatten()
        .ok_or_else(|| bad("missing byteLength".into()))?;
    let stride = get_usize(bv, "byteStride").ok_or_else(|| bad("invalid byteStride".into()))?;
    let data = buffers
        .get(buffer)
        .ok_or_else(|| bad(format!("no such buffer {buffer}")))?;
    let end = offset
        .checked_add(length)
        .filter(|&e| e <= data.len())
        .ok_or_else(|| {
            bad(format!(
                "bytes {offset}+{length} exceed buffer {buffer} ({} bytes)",
                data.len()
            ))
        })?;
    Ok((&data[offset..end], stride))
}

/// Per-component minimum and maximum of `el` as JSON numbers of the component type (integers
/// as integers, floats as the shortest text that round-trips the f32).
fn min_max(el: &Elements) -> Option<(Vec<Value>, Vec<Value>)> {
    let (cols, rows) = type_shape(&el.kind)?;
    let comp = component_size(el.component_type)?;
    let col = column_bytes(cols, rows, comp);
    let mut lo = vec![f64::INFINITY; cols * rows];
    let mut hi = vec![f64::NEG_INFINITY; cols * rows];
    if el.count == 0 {
        return None;
    }
    for e in el.bytes.chunks_exact(el.elem_size) {
        for c in 0..cols {
            for r in 0..rows {
                let s = c * col + r * comp;
                let b = &e[s..s + comp];
                let v = match el.component_type {
                    5120 => f64::from(b[0] as i8),
                    5121 => f64::from(b[0]),
                    5122 => f64::from(i16::from_le_bytes([b[0], b[1]])),
                    5123 => f64::from(u16::from_le_bytes([b[0], b[1]])),
                    5125 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                    _ => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                };
                let k = c * rows + r;
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
            }
        }
    }
    let float = el.component_type == FLOAT;
    let num = |v: f64| -> Value {
        if float {
            f32_number(v as f32)
        } else {
            Value::from(v as i64)
        }
    };
    if lo.iter().chain(&hi).any(|v| !v.is_finite()) {
        return None;
    }
    Some((
        lo.into_iter().map(num).collect(),
        hi.into_iter().map(num).collect(),
    ))
}

/// An f32 as a JSON number with the shortest text that round-trips it ("0.1", "1.0", "1e-10").
fn f32_number(x: f32) -> Value {
    format!("{x:?}")
        .parse::<Number>()
        .map(Value::Number)
        .unwrap_or(Value::Null)
}

/// Instancing: whether node `b`'s placements of a mesh may share the data baked for
/// node `a`'s placements of it, and at what cost. `Some(0.0)` when every primitive's transfer
/// is bit-identical (e.g. unshadowed transfer under pure translations: it depends only on the
/// world normal). Otherwise, only for a ray-traced transfer, `Some(e)` when
/// e = √(Σ (r_a − r_b)² / Σ r_a²) ≤ [`Baked::tolerance`], with r_c(v) = Σ_i L_i,c g_i(v) the
/// shaded radiance (spec eq. 9/13) summed over all vertices and channels of all primitives of
/// the mesh, worst over the baked environments ([`pack::radiance_error`]). An unshadowed
/// transfer is exact, so any difference is real and never shared; a ray-traced transfer
/// already carries Monte Carlo error of the order of the tolerance, which two isolated copies
/// differ by. `None`: duplicate.
fn share_error(
    baked: &Baked,
    a: &[usize],
    b: &[usize],
    n2: usize,
    channels: usize,
) -> Result<Option<f64>> {
    if a.len() != b.len() {
        return Ok(None);
    }
    let mut pairs: Vec<(&[f32], &[f32])> = Vec::with_capacity(b.len());
    for &pb in b {
        let (Some(plb), Some(cb)) = (baked.placements.get(pb), baked.transfer.coeffs.get(pb))
        else {
            return Ok(None);
        };
        let Some((pla, ca)) = a.iter().find_map(|&pa| {
            let pla = baked.placements.get(pa)?;
            (pla.primitive == plb.primitive).then_some((pla, baked.transfer.coeffs.get(pa)?))
        }) else {
            return Ok(None);
        };
        if ca.len() != cb.len()
            || ca.len() != pla.positions.len() * n2
            || pla.positions.len() != plb.positions.len()
            || pla.unweld != plb.unweld
            || !ca.iter().chain(cb).all(|g| g.is_finite())
        {
            return Ok(None);
        }
        pairs.push((ca, cb));
    }
    let identical = pairs.iter().all(|(x, y)| {
        x.iter()
            .zip(y.iter())
            .all(|(u, v)| u.to_bits() == v.to_bits())
    });
    if identical {
        return Ok(Some(0.0));
    }
    if baked.kind == "unshadowed" || baked.tolerance.is_nan() || baked.tolerance <= 0.0 {
        return Ok(None);
    }
    if baked.environments.is_empty() {
        return Ok(None);
    }
    let mut worst = 0.0f64;
    for env in &baked.environments {
        let mut sum = pack::ErrorSum::default();
        for (x, y) in &pairs {
            sum.add(pack::radiance_error(x, y, n2, channels, &env.coefficients)?);
        }
        worst = worst.max(sum.relative_rms());
    }
    Ok((worst <= baked.tolerance).then_some(worst))
}

// ---------------------------------------------------------------------------------------------
// The document being edited.

struct Doc<'a> {
    asset: &'a SourceAsset,
    json: Value,
    /// Working copy of the original buffers (in-place re-bake writes land here).
    buffers: Vec<Vec<u8>>,
    /// New data, laid out after the original buffers; new bufferViews (index ≥
    /// `first_new_view`) have byteOffsets relative to its start.
    appended: Vec<u8>,
    first_new_view: usize,
    /// Per original buffer: byte ranges [start, end) dropped by [`Doc::consolidate`] (the data
    /// of an earlier bake's `EXT_lights_image_based` images, [`Doc::strip_ibl`]); sorted,
    /// disjoint, no remaining bufferView inside, each a multiple of 16 bytes long or reaching
    /// the buffer's end (so every later view keeps its alignment).
    cuts: Vec<Vec<(usize, usize)>>,
}

fn array_len(json: &Value, key: &str) -> usize {
    json.get(key).and_then(Value::as_array).map_or(0, Vec::len)
}

/// `json[key]` as a mutable array, created (appended to the root) when absent.
fn array_mut<'v>(json: &'v mut Value, key: &str) -> Result<&'v mut Vec<Value>> {
    let root = json
        .as_object_mut()
        .ok_or_else(|| Error::Internal("root is not an object".into()))?;
    root.entry(key)
        .or_insert_with(|| Value::Array(Vec::new()))
        .as_array_mut()
        .ok_or_else(|| Error::Internal(format!("`{key}` is not an array")))
}

/// `v[key]` as a mutable object, created (appended) when absent.
fn object_mut<'v>(v: &'v mut Value, key: &str) -> Option<&'v mut Map<String, Value>> {
    v.as_object_mut()?
        .entry(key)
        .or_insert_with(|| Value::Object(Map::new()))
        .as_object_mut()
}

impl<'a> Doc<'a> {
    fn new(asset: &'a SourceAsset) -> Result<Self> {
        if !asset.json.is_object() {
            return Err(Error::invalid(
                &asset.path,
                "the glTF root is not an object",
            ));
        }
        let declared = array_len(&asset.json, "buffers");
        if declared != asset.buffers.len() {
            return Err(Error::Internal(format!(
                "{}: {declared} buffers declared, {} read",
                asset.path.display(),
                asset.buffers.len()
            )));
        }
        let used = |name: &str| {
            ["extensionsUsed", "extensionsRequired"].iter().any(|k| {
                asset
                    .json
                    .get(*k)
                    .and_then(Value::as_array)
                    .is_some_and(|a| a.iter().any(|e| e.as_str() == Some(name)))
            })
        };
        for ext in ["EXT_meshopt_compression", "KHR_meshopt_compression"] {
            if used(ext) {
                return Err(Error::unsupported(
                    &asset.path,
                    format!("{ext} refers to buffers directly; consolidating them would break it"),
                ));
            }
        }
        Ok(Doc {
            asset,
            json: asset.json.clone(),
            buffers: asset.buffers.clone(),
            appended: Vec::new(),
            first_new_view: array_len(&asset.json, "bufferViews"),
            cuts: vec![Vec::new(); asset.buffers.len()],
        })
    }

    fn path(&self) -> &Path {
        &self.asset.path
    }

    /// Appends `bytes` as a new bufferView (4-byte aligned); returns its index.
    fn push_view(
        &mut self,
        bytes: &[u8],
        stride: Option<usize>,
        target: Option<u64>,
    ) -> Result<usize> {
        while self.appended.len() % VIEW_ALIGN != 0 {
            self.appended.push(0);
        }
        let offset = self.appended.len();
        self.appended.extend_from_slice(bytes);
        let mut bv = Map::new();
        bv.insert("buffer".into(), Value::from(0u64));
        bv.insert("byteOffset".into(), Value::from(offset as u64));
        bv.insert("byteLength".into(), Value::from(bytes.len() as u64));
        if let Some(s) = stride {
            bv.insert("byteStride".into(), Value::from(s as u64));
        }
        if let Some(t) = target {
            bv.insert("target".into(), Value::from(t));
        }
        let views = array_mut(&mut self.json, "bufferViews")?;
        views.push(Value::Object(bv));
        Ok(views.len() - 1)
    }

    fn push_accessor(&mut self, acc: Map<String, Value>) -> Result<usize> {
        let accessors = array_mut(&mut self.json, "accessors")?;
        accessors.push(Value::Object(acc));
        Ok(accessors.len() - 1)
    }

    /// Appends attribute `j` of `packed` as a VEC2/VEC4 accessor: FLOAT with min/max, or a
    /// normalized UNSIGNED_SHORT/UNSIGNED_BYTE (byteStride when elements are padded to 4 bytes).
    fn push_attribute(
        &mut self,
        packed: &Packed,
        j: usize,
        summary: &mut WriteSummary,
    ) -> Result<usize> {
        let (Some(data), Some(bytes)) = (packed.data.get(j), packed.bytes.get(j)) else {
            return Err(Error::Internal(format!("packed attribute {j} missing")));
        };
        let (packing, storage) = (packed.packing, packed.storage);
        let c = packing.components();
        let stride = storage.element_stride(packing);
        let padded = stride != c * storage.component_bytes();
        let view = self.push_view(bytes, padded.then_some(stride), Some(ARRAY_BUFFER))?;
        let mut acc = Map::new();
        acc.insert("bufferView".into(), Value::from(view as u64));
        acc.insert(
            "componentType".into(),
            Value::from(storage.component_type()),
        );
        if storage != Storage::F32 {
            acc.insert("normalized".into(), Value::from(true));
        }
        acc.insert("count".into(), Value::from((data.len() / c) as u64));
        acc.insert("type".into(), Value::from(packing.accessor_type()));
        if storage == Storage::F32 {
            if let Some((lo, hi)) = float_min_max(data, c) {
                acc.insert("min".into(), Value::Array(lo));
                acc.insert("max".into(), Value::Array(hi));
            }
        }
        summary.accessors_added += 1;
        self.push_accessor(acc)
    }

    /// Number of references to each accessor / bufferView from the places core glTF uses them.
    fn reference_counts(&self) -> (HashMap<usize, usize>, HashMap<usize, usize>) {
        let mut acc: HashMap<usize, usize> = HashMap::new();
        let mut views: HashMap<usize, usize> = HashMap::new();
        let bump = |m: &mut HashMap<usize, usize>, v: Option<&Value>| {
            if let Some(i) = v.and_then(Value::as_u64) {
                *m.entry(i as usize).or_default() += 1;
            }
        };
        let j = &self.json;
        for mesh in items(j, "meshes") {
            for prim in items(mesh, "primitives") {
                bump(&mut acc, prim.get("indices"));
                for map in
                    std::iter::once(prim.get("attributes")).chain(items(prim, "targets").map(Some))
                {
                    for v in map
                        .and_then(Value::as_object)
                        .into_iter()
                        .flatten()
                        .map(|(_, v)| v)
                    {
                        bump(&mut acc, Some(v));
                    }
                }
            }
        }
        for skin in items(j, "skins") {
            bump(&mut acc, skin.get("inverseBindMatrices"));
        }
        for anim in items(j, "animations") {
            for s in items(anim, "samplers") {
                bump(&mut acc, s.get("input"));
                bump(&mut acc, s.get("output"));
            }
        }
        for a in items(j, "accessors") {
            bump(&mut views, a.get("bufferView"));
            if let Some(sp) = a.get("sparse") {
                bump(
                    &mut views,
                    sp.get("indices").and_then(|i| i.get("bufferView")),
                );
                bump(
                    &mut views,
                    sp.get("values").and_then(|i| i.get("bufferView")),
                );
            }
        }
        for im in items(j, "images") {
            bump(&mut views, im.get("bufferView"));
        }
        (acc, views)
    }

    /// Writes attribute `j` of `packed` over old accessor `index` when it is a dense, unshared
    /// accessor of the same component type, normalization, type and count whose bufferView
    /// holds exactly its elements; returns success.
    fn overwrite(&mut self, index: usize, packed: &Packed, j: usize, shared: bool) -> bool {
        let (Some(data), Some(bytes)) = (packed.data.get(j), packed.bytes.get(j)) else {
            return false;
        };
        let (packing, storage) = (packed.packing, packed.storage);
        if shared {
            return false;
        }
        let c = packing.components();
        let Some(acc) = self.json.get("accessors").and_then(|a| a.get(index)) else {
            return false;
        };
        let normalized = storage != Storage::F32;
        let ok = acc.get("componentType").and_then(Value::as_u64) == Some(storage.component_type())
            && acc.get("type").and_then(Value::as_str) == Some(packing.accessor_type())
            && acc.get("count").and_then(Value::as_u64) == Some((data.len() / c) as u64)
            && acc.get("sparse").is_none()
            && acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) == 0
            && (acc.get("normalized").and_then(Value::as_bool) == Some(true)) == normalized;
        let Some(view) = acc.get("bufferView").and_then(Value::as_u64) else {
            return false;
        };
        let Some(bv) = self
            .json
            .get("bufferViews")
            .and_then(|a| a.get(view as usize))
        else {
            return false;
        };
        let len = bytes.len();
        let stride = storage.element_stride(packing);
        let stride_ok = match bv.get("byteStride") {
            None => stride == c * storage.component_bytes(),
            Some(s) => s.as_u64() == Some(stride as u64),
        };
        let (Some(buffer), Some(offset)) = (
            bv.get("buffer").and_then(Value::as_u64),
            Some(bv.get("byteOffset").map_or(Some(0), Value::as_u64)).flatten(),
        ) else {
            return false;
        };
        let ok =
            ok && stride_ok && bv.get("byteLength").and_then(Value::as_u64) == Some(len as u64);
        let (buffer, offset) = (buffer as usize, offset as usize);
        let Some(dst) = self
            .buffers
            .get_mut(buffer)
            .and_then(|b| b.get_mut(offset..offset.saturating_add(len)))
        else {
            return false;
        };
        if !ok {
            return false;
        }
        dst.copy_from_slice(bytes);
        if let Some(acc) = self
            .json
            .get_mut("accessors")
            .and_then(|a| a.get_mut(index))
            .and_then(Value::as_object_mut)
        {
            match float_min_max(data, c).filter(|_| !normalized) {
                Some((lo, hi)) => {
                    acc.insert("min".into(), Value::Array(lo));
                    acc.insert("max".into(), Value::Array(hi));
                }
                None => {
                    acc.shift_remove("min");
                    acc.shift_remove("max");
                }
            }
        }
        true
    }

    /// A new accessor holding the elements of `source` at `map` (de-indexing), min/max kept
    /// when every element is used and recomputed otherwise.
    fn gather(&mut self, source: usize, map: &[u32], summary: &mut WriteSummary) -> Result<usize> {
        let el = read_elements_bytes(self.path(), &self.asset.json, &self.asset.buffers, source)?;
        let stride = el.elem_size.div_ceil(4) * 4;
        let mut bytes = vec![0u8; map.len() * stride];
        let mut used = vec![false; el.count];
        for (dst, &m) in bytes.chunks_exact_mut(stride.max(1)).zip(map) {
            let m = m as usize;
            let src = el
                .bytes
                .get(m * el.elem_size..(m + 1) * el.elem_size)
                .ok_or_else(|| {
                    Error::invalid_at(
                        self.path(),
                        format!("/accessors/{source}"),
                        format!(
                            "unweld map refers to vertex {m}, the accessor has {}",
                            el.count
                        ),
                    )
                })?;
            dst[..el.elem_size].copy_from_slice(src);
            used[m] = true;
        }
        let orig = self
            .asset
            .json
            .get("accessors")
            .and_then(|a| a.get(source))
            .and_then(Value::as_object)
            .cloned()
            .unwrap_or_default();
        let view = self.push_view(
            &bytes,
            (stride != el.elem_size).then_some(stride),
            Some(ARRAY_BUFFER),
        )?;
        let mut acc = Map::new();
        // Keep the source's keys in their order, minus the storage ones.
        for (k, v) in &orig {
            match k.as_str() {
                "bufferView" => {
                    acc.insert(k.clone(), Value::from(view as u64));
                }
                "byteOffset" | "sparse" => {}
                "count" => {
                    acc.insert(k.clone(), Value::from(map.len() as u64));
                }
                _ => {
                    acc.insert(k.clone(), v.clone());
                }
            }
        }
        if !acc.contains_key("bufferView") {
            acc.insert("bufferView".into(), Value::from(view as u64));
        }
        if (orig.contains_key("min") || orig.contains_key("max")) && !used.iter().all(|&u| u) {
            let sub = Elements {
                bytes: bytes
                    .chunks_exact(stride.max(1))
                    .flat_map(|e| e[..el.elem_size].iter().copied())
                    .collect(),
                count: map.len(),
                ..el
            };
            match min_max(&sub) {
                Some((lo, hi)) => {
                    acc.insert("min".into(), Value::Array(lo));
                    acc.insert("max".into(), Value::Array(hi));
                }
                None => {
                    acc.shift_remove("min");
                    acc.shift_remove("max");
                }
            }
        }
        summary.accessors_added += 1;
        self.push_accessor(acc)
    }

    fn bake(&mut self, baked: &Baked, summary: &mut WriteSummary) -> Result<()> {
        let path = self.asset.path.clone();
        let n = baked.transfer.bands;
        let channels = baked.transfer.channels;
        // Values per vertex: n² coefficients, times 3 for an RGB transfer (spec eq. 13).
        let n2 = n * n * channels;
        if n == 0 || !(channels == 1 || channels == 3) {
            return Err(Error::Internal(format!(
                "transfer with {n} bands and {channels} channels"
            )));
        }
        if baked.transfer.coeffs.len() != baked.placements.len() {
            return Err(Error::Internal(format!(
                "{} transfer vectors for {} placements",
                baked.transfer.coeffs.len(),
                baked.placements.len()
            )));
        }
        if baked.default_environment >= baked.environments.len() {
            return Err(Error::Internal(format!(
                "default environment {} of {}",
                baked.default_environment,
                baked.environments.len()
            )));
        }

        // 1. Which mesh each placement writes to. The first node placing a mesh keeps it; every
        //    further node shares an already baked version of the mesh when its transfer is the
        //    same ([`share_error`]), and gets its own copy otherwise (a mesh is shared or
        //    duplicated as a whole: all of its baked primitives must qualify).
        let mut seen = BTreeSet::new();
        let meshes = array_len(&self.json, "meshes");
        // mesh → the nodes placing it (first-seen order), each with its placements.
        let mut nodes_of: BTreeMap<usize, Vec<(usize, Vec<usize>)>> = BTreeMap::new();
        for (p, pl) in baked.placements.iter().enumerate() {
            let node_mesh = self
                .json
                .get("nodes")
                .and_then(|a| a.get(pl.node))
                .and_then(|nd| nd.get("mesh"))
                .and_then(Value::as_u64);
            if node_mesh != Some(pl.mesh as u64) || pl.mesh >= meshes {
                return Err(Error::Internal(format!(
                    "placement {p}: node {} does not place mesh {}",
                    pl.node, pl.mesh
                )));
            }
            if !seen.insert((pl.node, pl.mesh, pl.primitive)) {
                return Err(Error::Internal(format!(
                    "placement {p}: node {} mesh {} primitive {} placed twice",
                    pl.node, pl.mesh, pl.primitive
                )));
            }
            let nodes = nodes_of.entry(pl.mesh).or_default();
            match nodes.iter_mut().find(|(node, _)| *node == pl.node) {
                Some((_, ps)) => ps.push(p),
                None => nodes.push((pl.node, vec![p])),
            }
        }
        let mut copies: Vec<(usize, usize)> = Vec::new(); // (node, original mesh), in order
        let mut target: HashMap<(usize, usize), usize> = HashMap::new(); // (node, mesh) → mesh
                                                                         // Placements whose data are written (false: the node shares another node's mesh).
        let mut writes = vec![true; baked.placements.len()];
        let mut shares: Vec<(usize, usize, usize, usize, f64)> = Vec::new();
        for (&mesh, nodes) in &nodes_of {
            // The baked versions of this mesh: (output mesh, node whose transfer it stores,
            // that node's placements).
            let mut versions: Vec<(usize, usize, &[usize])> = Vec::new();
            for (node, ps) in nodes {
                let mut best: Option<(usize, usize, f64)> = None;
                for &(m, owner, owner_ps) in &versions {
                    if let Some(e) = share_error(baked, owner_ps, ps, n2, channels)? {
                        if best.is_none_or(|b| e < b.2) {
                            best = Some((m, owner, e));
                        }
                    }
                }
                match best {
                    Some((m, owner, e)) => {
                        target.insert((*node, mesh), m);
                        for &p in ps {
                            writes[p] = false;
                        }
                        shares.push((*node, mesh, m, owner, e));
                    }
                    None => {
                        let m = if versions.is_empty() {
                            mesh
                        } else {
                            copies.push((*node, mesh));
                            meshes + copies.len() - 1
                        };
                        target.insert((*node, mesh), m);
                        versions.push((m, *node, ps));
                    }
                }
            }
        }
        let originals: Vec<Value> = copies
            .iter()
            .map(|&(_, m)| self.asset.json["meshes"][m].clone())
            .collect();
        array_mut(&mut self.json, "meshes")?.extend(originals);
        for (&(node, _), &m) in &target {
            if let Some(nd) = self.json["nodes"]
                .get_mut(node)
                .and_then(Value::as_object_mut)
            {
                if nd.get("mesh").and_then(Value::as_u64) != Some(m as u64) {
                    nd.insert("mesh".into(), Value::from(m as u64));
                }
            }
        }
        summary.duplicated_meshes = copies.len();
        summary.shared_meshes = shares.len();
        let bytes_per_vertex = baked.storage.bytes_per_vertex(baked.packing, n2) as u64;
        summary.bytes_saved = (0..baked.placements.len())
            .filter(|&p| !writes[p])
            .map(|p| baked.placements[p].positions.len() as u64 * bytes_per_vertex)
            .sum();
        shares.sort_by_key(|s| s.0);
        summary.shared = shares
            .into_iter()
            .map(|(node, mesh, output_mesh, with_node, error)| SharedMesh {
                node,
                mesh,
                output_mesh,
                with_node,
                error,
            })
            .collect();

        // Accessors/bufferViews referenced more than once may not be overwritten in place.
        let (acc_refs, view_refs) = self.reference_counts();
        let mut gathered: HashMap<(usize, &[u32]), usize> = HashMap::new();
        let mut baked_prims = BTreeSet::new();

        for (p, (pl, coeffs)) in baked
            .placements
            .iter()
            .zip(&baked.transfer.coeffs)
            .enumerate()
        {
            if !writes[p] {
                continue; // Shares another node's baked mesh (step 1).
            }
            let mesh = target[&(pl.node, pl.mesh)];
            let is_copy = mesh != pl.mesh;
            baked_prims.insert((mesh, pl.primitive));
            let pptr = format!("/meshes/{mesh}/primitives/{}", pl.primitive);
            let vertices = pl.positions.len();
            if coeffs.len() != vertices * n2 {
                return Err(Error::Internal(format!(
                    "placement {p}: {} coefficients for {vertices} vertices × {n2}",
                    coeffs.len()
                )));
            }
            if let Some(bad) = coeffs.iter().position(|g| !g.is_finite()) {
                return Err(Error::Internal(format!(
                    "placement {p}: coefficient {bad} is not finite"
                )));
            }
            let prim = self.json["meshes"][mesh]
                .get("primitives")
                .and_then(|a| a.get(pl.primitive))
                .filter(|v| v.is_object())
                .ok_or_else(|| Error::invalid_at(&path, pptr.clone(), "no such primitive"))?
                .clone();
            let mut attrs = prim
                .get("attributes")
                .and_then(Value::as_object)
                .cloned()
                .ok_or_else(|| Error::invalid_at(&path, format!("{pptr}/attributes"), "missing"))?;

            // Re-bake: drop the attributes an earlier bake listed.
            let mut old: Vec<usize> = Vec::new();
            if let Some(ext) = prim.get("extensions").and_then(|e| e.get(extension::NAME)) {
                match ext.get("attributes").and_then(Value::as_array) {
                    Some(list) => {
                        for name in list.iter().filter_map(Value::as_str) {
                            if let Some(a) = attrs.shift_remove(name).and_then(|v| v.as_u64()) {
                                old.push(a as usize);
                            }
                        }
                    }
                    None => summary.warnings.push(format!(
                        "mesh {mesh} primitive {}: earlier {} object has no attribute list; its attributes were kept",
                        pl.primitive,
                        extension::NAME
                    )),
                }
            }

            let mut new_prim = prim.as_object().cloned().unwrap_or_default();
            match &pl.unweld {
                None => {
                    let pos = attrs.get("POSITION").and_then(Value::as_u64).and_then(|a| {
                        self.json
                            .get("accessors")
                            .and_then(|x| x.get(a as usize))
                            .and_then(|x| x.get("count"))
                            .and_then(Value::as_u64)
                    });
                    if pos != Some(vertices as u64) {
                        return Err(Error::Internal(format!(
                            "placement {p}: {vertices} vertices, but {pptr} POSITION has {pos:?}"
                        )));
                    }
                }
                Some(map) => {
                    if map.len() != vertices || map.len() % 3 != 0 {
                        return Err(Error::Internal(format!(
                            "placement {p}: unweld map of {} for {vertices} vertices",
                            map.len()
                        )));
                    }
                    for (_, v) in attrs.iter_mut() {
                        let src = v.as_u64().ok_or_else(|| {
                            Error::invalid_at(
                                &path,
                                format!("{pptr}/attributes"),
                                "not an accessor index",
                            )
                        })? as usize;
                        let idx = match gathered.get(&(src, map.as_slice())) {
                            Some(&i) => i,
                            None => {
                                let i = self.gather(src, map, summary)?;
                                gathered.insert((src, map.as_slice()), i);
                                i
                            }
                        };
                        *v = Value::from(idx as u64);
                    }
                    if let Some(targets) = new_prim.get_mut("targets").and_then(Value::as_array_mut)
                    {
                        let mut tgts = std::mem::take(targets);
                        for t in tgts.iter_mut().filter_map(Value::as_object_mut) {
                            for (_, v) in t.iter_mut() {
                                let Some(src) = v.as_u64() else { continue };
                                let src = src as usize;
                                let idx = match gathered.get(&(src, map.as_slice())) {
                                    Some(&i) => i,
                                    None => {
                                        let i = self.gather(src, map, summary)?;
                                        gathered.insert((src, map.as_slice()), i);
                                        i
                                    }
                                };
                                *v = Value::from(idx as u64);
                            }
                        }
                        new_prim.insert("targets".into(), Value::Array(tgts));
                    }
                    new_prim.shift_remove("indices");
                    if matches!(new_prim.get("mode").and_then(Value::as_u64), Some(5 | 6)) {
                        new_prim.insert("mode".into(), Value::from(4u64));
                    }
                    summary.deindexed_primitives += 1;
                }
            }

            let existing: Vec<&str> = attrs.keys().map(String::as_str).collect();
            let packed = pack::pack_primitive_as(
                coeffs,
                vertices,
                n2,
                baked.packing,
                baked.storage,
                &existing,
            )?;
            for w in &packed.warnings {
                summary.warnings.push(format!(
                    "mesh {mesh} primitive {} (node {}): {w}",
                    pl.primitive, pl.node
                ));
            }
            for (j, name) in packed.names.iter().enumerate() {
                let reused = old.get(j).copied().filter(|&a| {
                    let view = self
                        .json
                        .get("accessors")
                        .and_then(|x| x.get(a))
                        .and_then(|x| x.get("bufferView"))
                        .and_then(Value::as_u64)
                        .map(|v| v as usize);
                    let shared = is_copy
                        || acc_refs.get(&a).copied().unwrap_or(0) != 1
                        || view.is_none_or(|v| view_refs.get(&v).copied().unwrap_or(0) != 1);
                    self.overwrite(a, &packed, j, shared)
                });
                let index = match reused {
                    Some(a) => {
                        summary.accessors_reused += 1;
                        a
                    }
                    None => self.push_attribute(&packed, j, summary)?,
                };
                attrs.insert(name.clone(), Value::from(index as u64));
            }
            if !is_copy {
                // Old SH accessors this primitive no longer uses (a copy's stay with the original).
                summary.accessors_orphaned += old
                    .iter()
                    .filter(|&&a| !attrs.values().any(|v| v.as_u64() == Some(a as u64)))
                    .count();
            }

            new_prim.insert("attributes".into(), Value::Object(attrs));
            let ext = extension::Primitive {
                transfer: baked.kind.to_string(),
                bands: n,
                packing: baked.packing.name().to_string(),
                attributes: packed.names.clone(),
                environment: baked.default_environment,
                samples: baked.samples,
                channels: (channels == 3).then_some(3),
                bounces: baked
                    .transfer
                    .interreflection
                    .as_ref()
                    .map(|ir| ir.bounces.len().saturating_sub(1)),
                quantization: packed
                    .quantization
                    .as_ref()
                    .map(|q| extension::Quantization {
                        component_type: q.storage.component_type(),
                        offset: q.offset.clone(),
                        scale: q.scale.clone(),
                    }),
                sampler: baked.sampler.map(str::to_string),
                importance: baked.importance.map(str::to_string),
            };
            let ext = serde_json::to_value(&ext).map_err(|e| Error::Internal(e.to_string()))?;
            let mut wrapper = Value::Object(new_prim);
            object_mut(&mut wrapper, "extensions")
                .ok_or_else(|| {
                    Error::invalid_at(&path, format!("{pptr}/extensions"), "not an object")
                })?
                .insert(extension::NAME.into(), ext);
            self.json["meshes"][mesh]["primitives"][pl.primitive] = wrapper;
        }

        // Primitives carrying an earlier bake that this one did not touch.
        for (m, mesh) in items(&self.json, "meshes").enumerate() {
            for (i, prim) in items(mesh, "primitives").enumerate() {
                if !baked_prims.contains(&(m, i))
                    && prim
                        .get("extensions")
                        .and_then(|e| e.get(extension::NAME))
                        .is_some()
                {
                    summary.warnings.push(format!(
                        "mesh {m} primitive {i}: keeps the coefficients of an earlier bake (its environment index now refers to this bake's environments)"
                    ));
                }
            }
        }

        // Root extension and extensionsUsed (not extensionsRequired: the asset renders without it).
        let root = extension::Root {
            environments: baked.environments.clone(),
        };
        let root = serde_json::to_value(&root).map_err(|e| Error::Internal(e.to_string()))?;
        let used = array_mut(&mut self.json, "extensionsUsed")?;
        if !used.iter().any(|e| e.as_str() == Some(extension::NAME)) {
            used.push(Value::from(extension::NAME));
        }
        object_mut(&mut self.json, "extensions")
            .ok_or_else(|| Error::invalid_at(&path, "/extensions", "not an object"))?
            .insert(extension::NAME.into(), root);
        Ok(())
    }

    /// `EXT_lights_image_based` compatibility output (spec README, "EXT_lights_image_based
    /// compatibility"): every face of every mip as an RGBD PNG image in a new bufferView, the
    /// light appended to the root extension's `lights`, referenced by the scene, and the
    /// extension added to `extensionsUsed` only. The light and its images carry
    /// `extras.shbake = "ibl-compat"` ([`IBL_MARKER`]) so that a re-bake replaces them
    /// ([`Doc::strip_ibl`]); other lights and images are kept.
    fn add_ibl(
        &mut self,
        ibl: &crate::env::ibl::Ibl,
        scene: Option<usize>,
        summary: &mut WriteSummary,
    ) -> Result<()> {
        use crate::env::ibl;
        let path = self.asset.path.clone();
        let mut clamped = 0;
        let mut mips = Vec::with_capacity(ibl.levels.len());
        for (k, level) in ibl.levels.iter().enumerate() {
            let s = level.cube.size;
            let mut faces = Vec::with_capacity(6);
            for (f, face) in level.cube.faces.iter().enumerate() {
                let (rgba, c) = ibl::rgbd_face(face);
                clamped += c;
                let side = u32::try_from(s).map_err(|_| Error::Internal("cube size".into()))?;
                let mut png_bytes = Vec::new();
                let mut enc = png::Encoder::new(&mut png_bytes, side, side);
                enc.set_color(png::ColorType::Rgba);
                enc.set_depth(png::BitDepth::Eight);
                enc.write_header()
                    .and_then(|mut w| w.write_image_data(&rgba))
                    .map_err(|e| Error::Internal(format!("encoding a cube face: {e}")))?;
                let view = self.push_view(&png_bytes, None, None)?;
                let images = array_mut(&mut self.json, "images")?;
                images.push(serde_json::json!({
                    "bufferView": view,
                    "mimeType": "image/png",
                    "name": format!("{} {} mip {k} face {f}", ibl::NAME, ibl.name),
                    "extras": { IBL_MARKER.0: IBL_MARKER.1 },
                }));
                faces.push(Value::from((images.len() - 1) as u64));
            }
            mips.push(Value::Array(faces));
        }
        if clamped > 0 {
            summary.warnings.push(format!(
                "{}: {clamped} specular cube texels exceed the RGBD range {} and were clamped (the irradiance coefficients are exact)",
                ibl::NAME,
                ibl::RGBD_MAX
            ));
        }
        let size = ibl.levels.first().map_or(0, |l| l.cube.size);
        let light = serde_json::json!({
            "name": ibl.name,
            "rotation": ibl.rotation,
            "intensity": ibl.intensity,
            "irradianceCoefficients": ibl.irradiance,
            "specularImageSize": size,
            "specularImages": mips,
            "extras": { IBL_MARKER.0: IBL_MARKER.1 },
        });
        let ext = object_mut(&mut self.json, "extensions")
            .ok_or_else(|| Error::invalid_at(&path, "/extensions", "not an object"))?
            .entry(ibl::NAME)
            .or_insert_with(|| Value::Object(Map::new()));
        let lights_ptr = format!("/extensions/{}/lights", ibl::NAME);
        let lights = ext
            .as_object_mut()
            .ok_or_else(|| Error::invalid_at(&path, &lights_ptr, "the extension is not an object"))?
            .entry("lights")
            .or_insert_with(|| Value::Array(Vec::new()))
            .as_array_mut()
            .ok_or_else(|| Error::invalid_at(&path, &lights_ptr, "not an array"))?;
        lights.push(light);
        let light_index = lights.len() - 1;
        let scene = scene
            .or_else(|| {
                self.json
                    .get("scene")
                    .and_then(Value::as_u64)
                    .map(|s| s as usize)
            })
            .unwrap_or(0);
        match self.json.get_mut("scenes").and_then(|s| s.get_mut(scene)) {
            Some(sc) => {
                object_mut(sc, "extensions")
                    .ok_or_else(|| {
                        Error::invalid_at(
                            &path,
                            format!("/scenes/{scene}/extensions"),
                            "not an object",
                        )
                    })?
                    .insert(
                        ibl::NAME.into(),
                        serde_json::json!({ "light": light_index }),
                    );
            }
            None => summary.warnings.push(format!(
                "{}: the asset has no scene {scene} to reference the light",
                ibl::NAME
            )),
        }
        let used = array_mut(&mut self.json, "extensionsUsed")?;
        if !used.iter().any(|e| e.as_str() == Some(ibl::NAME)) {
            used.push(Value::from(ibl::NAME));
        }
        Ok(())
    }

    /// Re-bake: removes the `EXT_lights_image_based` lights an earlier shbake bake wrote
    /// (marked [`IBL_MARKER`]), whether or not this bake writes a new one, so lights never
    /// stack and a light derived from an old environment never outlives it. Their marked images
    /// that nothing else uses are removed, then the bufferViews only those images used, and the
    /// views' bytes are cut from the buffer ([`Doc::cuts`]); references to lights (scenes),
    /// images (textures, texture extensions' `source`, remaining lights) and bufferViews
    /// (every `bufferView` key) are renumbered. Unmarked lights and images are kept as they are.
    fn strip_ibl(&mut self, summary: &mut WriteSummary) -> Result<()> {
        use crate::env::ibl;
        let marked = |v: &Value| {
            v.get("extras")
                .and_then(|e| e.get(IBL_MARKER.0))
                .and_then(Value::as_str)
                == Some(IBL_MARKER.1)
        };
        let Some(lights) = self
            .json
            .get("extensions")
            .and_then(|e| e.get(ibl::NAME))
            .and_then(|e| e.get("lights"))
            .and_then(Value::as_array)
        else {
            return Ok(());
        };
        let keep_light: Vec<bool> = lights.iter().map(|l| !marked(l)).collect();
        if keep_light.iter().all(|&k| k) {
            return Ok(());
        }
        let image_refs = |l: &Value| -> Vec<usize> {
            items(l, "specularImages")
                .flat_map(|mip| mip.as_array().into_iter().flatten())
                .filter_map(Value::as_u64)
                .map(|i| i as usize)
                .collect()
        };
        let mut candidates: BTreeSet<usize> = BTreeSet::new();
        let mut still_used: BTreeSet<usize> = BTreeSet::new();
        for (l, &keep) in lights.iter().zip(&keep_light) {
            if keep {
                still_used.extend(image_refs(l));
            } else {
                candidates.extend(image_refs(l));
            }
        }
        for t in items(&self.json, "textures") {
            still_used.extend(t.get("source").and_then(Value::as_u64).map(|i| i as usize));
            for (_, e) in t
                .get("extensions")
                .and_then(Value::as_object)
                .into_iter()
                .flatten()
            {
                still_used.extend(e.get("source").and_then(Value::as_u64).map(|i| i as usize));
            }
        }
        let images = array_len(&self.json, "images");
        let remove_image: Vec<bool> = (0..images)
            .map(|i| {
                candidates.contains(&i)
                    && !still_used.contains(&i)
                    && marked(&self.json["images"][i])
            })
            .collect();

        let keep_image: Vec<bool> = remove_image.iter().map(|r| !r).collect();
        let image_map = renumber(&keep_image);

        // Lights and the scenes' references to them.
        let light_map = renumber(&keep_light);
        let removed_lights = keep_light.iter().filter(|&&k| !k).count();
        let mut lights_left = 0;
        if let Some(ext) = self
            .json
            .get_mut("extensions")
            .and_then(|e| e.get_mut(ibl::NAME))
            .and_then(Value::as_object_mut)
        {
            if let Some(lights) = ext.get_mut("lights").and_then(Value::as_array_mut) {
                let mut k = 0;
                lights.retain(|_| {
                    k += 1;
                    keep_light[k - 1]
                });
                for l in lights.iter_mut() {
                    remap_images(l, &image_map);
                }
                lights_left = lights.len();
            }
            if lights_left == 0 {
                ext.shift_remove("lights");
            }
            if ext.is_empty() {
                if let Some(root) = self
                    .json
                    .get_mut("extensions")
                    .and_then(Value::as_object_mut)
                {
                    root.shift_remove(ibl::NAME);
                }
            }
        }
        for sc in self
            .json
            .get_mut("scenes")
            .and_then(Value::as_array_mut)
            .into_iter()
            .flatten()
        {
            let Some(exts) = sc.get_mut("extensions").and_then(Value::as_object_mut) else {
                continue;
            };
            let Some(e) = exts.get_mut(ibl::NAME).and_then(Value::as_object_mut) else {
                continue;
            };
            if let Some(l) = e.get("light").and_then(Value::as_u64).map(|l| l as usize) {
                // An index out of range (invalid input) is left as it was.
                match light_map.get(l) {
                    Some(Some(n)) if *n != l => {
                        e.insert("light".into(), Value::from(*n as u64));
                    }
                    Some(None) => {
                        e.shift_remove("light");
                    }
                    _ => {}
                }
            }
            if e.is_empty() {
                exts.shift_remove(ibl::NAME);
            }
            if exts.is_empty() {
                if let Some(o) = sc.as_object_mut() {
                    o.shift_remove("extensions");
                }
            }
        }
        let referenced = self
            .json
            .get("extensions")
            .and_then(|e| e.get(ibl::NAME))
            .is_some()
            || items(&self.json, "scenes").any(|sc| {
                sc.get("extensions")
                    .and_then(|e| e.get(ibl::NAME))
                    .is_some()
            });
        if !referenced {
            if let Some(used) = self
                .json
                .get_mut("extensionsUsed")
                .and_then(Value::as_array_mut)
            {
                used.retain(|e| e.as_str() != Some(ibl::NAME));
            }
        }

        // Images and the textures' references to them.
        let mut freed_views: BTreeSet<usize> = BTreeSet::new();
        if let Some(imgs) = self.json.get_mut("images").and_then(Value::as_array_mut) {
            let mut k = 0;
            imgs.retain(|im| {
                k += 1;
                if !keep_image[k - 1] {
                    freed_views.extend(
                        im.get("bufferView")
                            .and_then(Value::as_u64)
                            .map(|v| v as usize),
                    );
                }
                keep_image[k - 1]
            });
        }
        for t in self
            .json
            .get_mut("textures")
            .and_then(Value::as_array_mut)
            .into_iter()
            .flatten()
        {
            remap_key(t, "source", &image_map);
            if let Some(exts) = t.get_mut("extensions").and_then(Value::as_object_mut) {
                for (_, e) in exts.iter_mut() {
                    remap_key(e, "source", &image_map);
                }
            }
        }
        let removed_images = remove_image.iter().filter(|&&r| r).count();
        if images > 0
            && self
                .json
                .get("images")
                .and_then(Value::as_array)
                .is_some_and(Vec::is_empty)
        {
            if let Some(root) = self.json.as_object_mut() {
                root.shift_remove("images");
            }
        }

        // BufferViews only the removed images used; their bytes are cut from the buffer.
        let mut counts: HashMap<usize, usize> = HashMap::new();
        count_key(&self.json, "bufferView", &mut counts);
        let views = array_len(&self.json, "bufferViews");
        let remove_view: Vec<bool> = (0..views)
            .map(|v| freed_views.contains(&v) && counts.get(&v).copied().unwrap_or(0) == 0)
            .collect();
        // Extensions that refer to bufferViews by keys other than `bufferView`.
        let other_keys = [
            "EXT_structural_metadata",
            "EXT_meshopt_compression",
            "KHR_meshopt_compression",
        ]
        .iter()
        .any(|x| items(&self.json, "extensionsUsed").any(|e| e.as_str() == Some(x)));
        let removed_views = if other_keys {
            summary.warnings.push(format!(
                "{}: the bufferViews of the earlier bake's light images stay in the file, unused (an extension of the asset may refer to bufferViews)",
                ibl::NAME
            ));
            0
        } else {
            self.drop_views(&remove_view)?
        };
        summary.ibl_removed = (removed_lights, removed_images, removed_views);
        Ok(())
    }

    /// Removes the bufferViews marked in `remove` (all within the original buffers), records
    /// their byte ranges as [`Doc::cuts`] and renumbers every `bufferView` key; returns how many
    /// were removed.
    fn drop_views(&mut self, remove: &[bool]) -> Result<usize> {
        let path = self.asset.path.clone();
        let range = |bv: &Value| -> Option<(usize, usize, usize)> {
            let b = bv.get("buffer")?.as_u64()? as usize;
            let o = bv.get("byteOffset").map_or(Some(0), Value::as_u64)? as usize;
            let l = bv.get("byteLength")?.as_u64()? as usize;
            Some((b, o, o.checked_add(l)?))
        };
        let all: Vec<Value> = items(&self.json, "bufferViews").cloned().collect();
        let mut dropped: Vec<Vec<(usize, usize)>> = vec![Vec::new(); self.buffers.len()];
        let mut kept: Vec<Vec<(usize, usize)>> = vec![Vec::new(); self.buffers.len()];
        for (k, bv) in all.iter().enumerate() {
            let (b, s, e) = range(bv).ok_or_else(|| {
                Error::invalid_at(&path, format!("/bufferViews/{k}"), "invalid buffer range")
            })?;
            let list = if remove.get(k).copied().unwrap_or(false) {
                &mut dropped
            } else {
                &mut kept
            };
            list.get_mut(b)
                .ok_or_else(|| {
                    Error::invalid_at(&path, format!("/bufferViews/{k}"), "no such buffer")
                })?
                .push((s, e));
        }
        for (b, mut ranges) in dropped.into_iter().enumerate() {
            ranges.sort_unstable();
            // Merge ranges separated by view alignment padding only.
            let mut merged: Vec<(usize, usize)> = Vec::new();
            for (s, e) in ranges {
                match merged.last_mut() {
                    Some(last) if s <= last.1 + VIEW_ALIGN => last.1 = last.1.max(e),
                    _ => merged.push((s, e)),
                }
            }
            let len = self.buffers[b].len();
            let mut cuts = Vec::new();
            for (s, e) in merged {
                let e = e.min(len);
                let (s, e) = if e == len {
                    // Nothing follows: also drop the padding after the last view kept before.
                    let before = kept[b].iter().map(|k| k.1).filter(|&ke| ke <= s).max();
                    (before.unwrap_or(0), e)
                } else {
                    // Later views move by a multiple of 16 bytes and keep their alignment.
                    (s, s + (e.saturating_sub(s)) / BUFFER_ALIGN * BUFFER_ALIGN)
                };
                if e > s && !kept[b].iter().any(|&(ks, ke)| ks < e && s < ke) {
                    cuts.push((s, e));
                }
            }
            self.cuts[b] = cuts;
        }
        let keep: Vec<bool> = remove.iter().map(|r| !r).collect();
        let map = renumber(&keep);
        if let Some(views) = self
            .json
            .get_mut("bufferViews")
            .and_then(Value::as_array_mut)
        {
            let mut k = 0;
            views.retain(|_| {
                k += 1;
                keep.get(k - 1).copied().unwrap_or(true)
            });
        }
        remap_all(&mut self.json, "bufferView", &map);
        self.first_new_view = array_len(&self.json, "bufferViews");
        Ok(remove.iter().filter(|&&r| r).count())
    }

    /// Images: `.glb` embeds every image file (and data URI) as a bufferView; `.gltf` keeps URIs
    /// and returns the (source, destination) copies needed when the output is in another folder.
    fn images(
        &mut self,
        format: Format,
        in_dir: &Path,
        out_dir: &Path,
        same_folder: bool,
    ) -> Result<Vec<(PathBuf, PathBuf)>> {
        let path = self.asset.path.clone();
        let mut copies = Vec::new();
        let mut seen = BTreeSet::new();
        for i in 0..array_len(&self.json, "images") {
            let ptr = format!("/images/{i}");
            let Some(uri) = self.json["images"][i]
                .get("uri")
                .and_then(Value::as_str)
                .map(str::to_string)
            else {
                continue;
            };
            match format {
                Format::Glb => {
                    let (bytes, mime) = if let Some(rest) = uri.strip_prefix("data:") {
                        let (header, data) = rest
                            .split_once(',')
                            .ok_or_else(|| Error::invalid_at(&path, &ptr, "malformed data URI"))?;
                        let mime = header.split(';').next().unwrap_or("").to_string();
                        if !header.ends_with(";base64") {
                            return Err(Error::unsupported(
                                &path,
                                format!("{ptr}: data URI is not base64"),
                            ));
                        }
                        use base64::Engine as _;
                        let bytes = base64::engine::general_purpose::STANDARD
                            .decode(data)
                            .map_err(|e| {
                                Error::invalid_at(&path, &ptr, format!("data URI: {e}"))
                            })?;
                        (bytes, Some(mime).filter(|m| !m.is_empty()))
                    } else {
                        let Some(rel) = relative_uri_path(&uri) else {
                            continue; // A URL: a .glb may reference it as it is.
                        };
                        if !stays_inside(&rel) {
                            return Err(Error::unsupported(
                                &path,
                                format!("{ptr}: image URI {uri:?} leaves the asset's folder"),
                            ));
                        }
                        let file = in_dir.join(&rel);
                        let bytes = fs::read(&file).map_err(|e| Error::io(&file, e))?;
                        (bytes, mime_from_name(&rel).map(str::to_string))
                    };
                    let view = self.push_view(&bytes, None, None)?;
                    let img = self.json["images"][i]
                        .as_object_mut()
                        .ok_or_else(|| Error::invalid_at(&path, &ptr, "not an object"))?;
                    img.shift_remove("uri");
                    img.insert("bufferView".into(), Value::from(view as u64));
                    if !img.contains_key("mimeType") {
                        let mime = mime.ok_or_else(|| {
                            Error::unsupported(
                                &path,
                                format!("{ptr}: unknown image type of {uri:?}"),
                            )
                        })?;
                        img.insert("mimeType".into(), Value::from(mime));
                    }
                }
                Format::Gltf => {
                    if same_folder {
                        continue;
                    }
                    let Some(rel) = relative_uri_path(&uri) else {
                        continue;
                    };
                    if !stays_inside(&rel) {
                        return Err(Error::unsupported(
                            &path,
                            format!("{ptr}: image URI {uri:?} leaves the asset's folder; write the output beside the input"),
                        ));
                    }
                    if seen.insert(rel.clone()) {
                        copies.push((in_dir.join(&rel), out_dir.join(&rel)));
                    }
                }
            }
        }
        Ok(copies)
    }

    /// Lays the original buffers (16-aligned) and the appended data into one buffer, re-points
    /// every bufferView and replaces `buffers` by a single buffer (`uri` for .gltf).
    fn consolidate(&mut self, bin_uri: Option<&str>) -> Result<Vec<u8>> {
        let mut out = Vec::new();
        let mut offsets = Vec::with_capacity(self.buffers.len());
        for (b, cuts) in self.buffers.iter().zip(&self.cuts) {
            out.resize(out.len().div_ceil(BUFFER_ALIGN) * BUFFER_ALIGN, 0);
            offsets.push(out.len());
            let mut pos = 0;
            for &(start, end) in cuts {
                out.extend_from_slice(b.get(pos..start).unwrap_or_default());
                pos = end;
            }
            out.extend_from_slice(b.get(pos..).unwrap_or_default());
        }
        if !self.appended.is_empty() {
            out.resize(out.len().div_ceil(BUFFER_ALIGN) * BUFFER_ALIGN, 0);
        }
        let appended_at = out.len();
        out.extend_from_slice(&self.appended);
        let first_new = self.first_new_view;
        let path = self.asset.path.clone();
        for (k, bv) in array_mut(&mut self.json, "bufferViews")?
            .iter_mut()
            .enumerate()
        {
            let ptr = format!("/bufferViews/{k}");
            let bv = bv
                .as_object_mut()
                .ok_or_else(|| Error::invalid_at(&path, &ptr, "not an object"))?;
            let old = bv.get("byteOffset").map_or(Some(0), Value::as_u64);
            let old =
                old.ok_or_else(|| Error::invalid_at(&path, &ptr, "invalid byteOffset"))? as usize;
            let (base, old) = if k >= first_new {
                (appended_at, old)
            } else {
                let b = bv
                    .get("buffer")
                    .and_then(Value::as_u64)
                    .map(|b| b as usize)
                    .filter(|&b| b < offsets.len())
                    .ok_or_else(|| Error::invalid_at(&path, &ptr, "invalid buffer"))?;
                // Bytes cut out before this view (no view lies inside a cut).
                let cut: usize = self.cuts[b]
                    .iter()
                    .filter(|c| c.1 <= old)
                    .map(|c| c.1 - c.0)
                    .sum();
                (offsets[b], old - cut)
            };
            if bv.get("buffer").and_then(Value::as_u64) != Some(0) {
                bv.insert("buffer".into(), Value::from(0u64));
            }
            if base != 0 {
                bv.insert("byteOffset".into(), Value::from((base + old) as u64));
            }
        }
        let root = self
            .json
            .as_object_mut()
            .ok_or_else(|| Error::Internal("root".into()))?;
        if out.is_empty() && self.buffers.is_empty() {
            return Ok(out);
        }
        let mut buffer = root
            .get("buffers")
            .and_then(|b| b.get(0))
            .and_then(Value::as_object)
            .cloned()
            .unwrap_or_default();
        match bin_uri {
            Some(uri) => {
                buffer.insert("uri".into(), Value::from(uri));
            }
            None => {
                buffer.shift_remove("uri");
            }
        }
        buffer.insert("byteLength".into(), Value::from(out.len() as u64));
        root.insert("buffers".into(), Value::Array(vec![Value::Object(buffer)]));
        Ok(out)
    }
}

/// Old index → new index after removing the elements whose `keep` is false.
fn renumber(keep: &[bool]) -> Vec<Option<usize>> {
    let mut next = 0;
    keep.iter()
        .map(|&k| {
            k.then(|| {
                next += 1;
                next - 1
            })
        })
        .collect()
}

/// Renumbers the index `v[key]` by `map` (an index that maps to nothing or beyond is kept).
fn remap_key(v: &mut Value, key: &str, map: &[Option<usize>]) {
    let Some(obj) = v.as_object_mut() else { return };
    let Some(i) = obj.get(key).and_then(Value::as_u64).map(|i| i as usize) else {
        return;
    };
    if let Some(Some(n)) = map.get(i) {
        if *n != i {
            obj.insert(key.into(), Value::from(*n as u64));
        }
    }
}

/// Renumbers the image indices of a light's `specularImages`.
fn remap_images(light: &mut Value, map: &[Option<usize>]) {
    for mip in light
        .get_mut("specularImages")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        for f in mip.as_array_mut().into_iter().flatten() {
            if let Some(Some(n)) = f.as_u64().and_then(|i| map.get(i as usize)) {
                if f.as_u64() != Some(*n as u64) {
                    *f = Value::from(*n as u64);
                }
            }
        }
    }
}

/// Renumbers every integer `key` member of every object in `v`.
fn remap_all(v: &mut Value, key: &str, map: &[Option<usize>]) {
    match v {
        Value::Object(o) => {
            for (k, x) in o.iter_mut() {
                if k == key && x.is_u64() {
                    if let Some(Some(n)) = x.as_u64().and_then(|i| map.get(i as usize)) {
                        if x.as_u64() != Some(*n as u64) {
                            *x = Value::from(*n as u64);
                        }
                    }
                } else {
                    remap_all(x, key, map);
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(|x| remap_all(x, key, map)),
        _ => {}
    }
}

/// Counts every integer `key` member of every object in `v`.
fn count_key(v: &Value, key: &str, counts: &mut HashMap<usize, usize>) {
    match v {
        Value::Object(o) => {
            for (k, x) in o {
                if k == key {
                    if let Some(i) = x.as_u64() {
                        *counts.entry(i as usize).or_default() += 1;
                    }
                } else {
                    count_key(x, key, counts);
                }
            }
        }
        Value::Array(a) => a.iter().for_each(|x| count_key(x, key, counts)),
        _ => {}
    }
}

/// Per-component min/max of c-component float elements.
fn float_min_max(data: &[f32], c: usize) -> Option<(Vec<Value>, Vec<Value>)> {
    if data.is_empty() {
        return None;
    }
    let mut lo = vec![f32::INFINITY; c];
    let mut hi = vec![f32::NEG_INFINITY; c];
    for e in data.chunks_exact(c) {
        for k in 0..c {
            lo[k] = lo[k].min(e[k]);
            hi[k] = hi[k].max(e[k]);
        }
    }
    Some((
        lo.into_iter().map(f32_number).collect(),
        hi.into_iter().map(f32_number).collect(),
    ))
}

/// MIME type of an image file name, for embedding.
fn mime_from_name(rel: &Path) -> Option<&'static str> {
    let ext = rel.extension()?.to_str()?.to_ascii_lowercase();
    Some(match ext.as_str() {
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "webp" => "image/webp",
        "ktx2" => "image/ktx2",
        "dds" => "image/vnd-ms.dds",
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uri_helpers() {
        assert_eq!(
            relative_uri_path("a%20b/c.png"),
            Some(PathBuf::from("a b/c.png"))
        );
        assert_eq!(relative_uri_path("data:image/png;base64,AAAA"), None);
        assert_eq!(relative_uri_path("https://x/y.png"), None);
        assert_eq!(relative_uri_path("/etc/passwd"), None);
        assert_eq!(relative_uri_path("bad%2"), None);
        assert!(!stays_inside(Path::new("../x.png")));
        assert!(stays_inside(Path::new("./tex/x.png")));
        assert_eq!(encode_uri("my out.bin"), "my%20out.bin");
    }

    #[test]
    fn f32_numbers_round_trip() {
        for x in [0.1f32, 1.0, -0.0, 1e-10, 3.4028235e38, -0.28209479] {
            let v = f32_number(x);
            let back: f32 = v.to_string().parse().unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{x} → {v}");
        }
    }

    fn asset_with(accessor: Value, views: Value, buffer: Vec<u8>) -> (Value, Vec<Vec<u8>>) {
        (
            serde_json::json!({"accessors": [accessor], "bufferViews": views, "buffers": [{"byteLength": buffer.len()}]}),
            vec![buffer],
        )
    }

    #[test]
    fn reads_strided_elements() {
        // Two VEC3 u8 elements, interleaved with stride 4 starting at byte 1 of the view.
        let buf = vec![9, 1, 2, 3, 9, 4, 5, 6, 9, 9];
        let (json, bufs) = asset_with(
            serde_json::json!({"bufferView": 0, "byteOffset": 1, "componentType": 5121, "count": 2, "type": "VEC3"}),
            serde_json::json!([{"buffer": 0, "byteLength": 9, "byteStride": 4}]),
            buf,
        );
        let el = read_elements_bytes(Path::new("t.gltf"), &json, &bufs, 0).unwrap();
        assert_eq!(el.elem_size, 3);
        assert_eq!(el.bytes, [1, 2, 3, 4, 5, 6]);
        let (lo, hi) = min_max(&el).unwrap();
        assert_eq!(Value::Array(lo), serde_json::json!([1, 2, 3]));
        assert_eq!(Value::Array(hi), serde_json::json!([4, 5, 6]));
    }

    #[test]
    fn reads_sparse_without_buffer_view_and_pads_matrices() {
        // 3 SCALAR u16 zeros, sparse: index 2 ← 7 (u8 indices at 0, values at 2).
        let buf = vec![2, 0, 7, 0];
        let (json, bufs) = asset_with(
            serde_json::json!({"componentType": 5123, "count": 3, "type": "SCALAR",
                "sparse": {"count": 1, "indices": {"bufferView": 0, "componentType": 5121},
                           "values": {"bufferView": 0, "byteOffset": 2}}}),
            serde_json::json!([{"buffer": 0, "byteLength": 4}]),
            buf,
        );
        let el = read_elements_bytes(Path::new("t.gltf"), &json, &bufs, 0).unwrap();
        assert_eq!(el.bytes, [0, 0, 0, 0, 7, 0]);
        // MAT2 of bytes: each column padded to 4 bytes → 8-byte elements.
        let (json, bufs) = asset_with(
            serde_json::json!({"bufferView": 0, "componentType": 5120, "count": 1, "type": "MAT2"}),
            serde_json::json!([{"buffer": 0, "byteLength": 8}]),
            vec![1, 2, 0, 0, 3, 4, 0, 0],
        );
        let el = read_elements_bytes(Path::new("t.gltf"), &json, &bufs, 0).unwrap();
        assert_eq!(el.elem_size, 8);
        let (lo, _) = min_max(&el).unwrap();
        assert_eq!(Value::Array(lo), serde_json::json!([1, 2, 3, 4]));
    }

    #[test]
    fn rejects_out_of_range_reads() {
        let cases = [
            // Accessor runs past its view.
            (
                serde_json::json!({"bufferView": 0, "componentType": 5126, "count": 2, "type": "VEC2"}),
                serde_json::json!([{"buffer": 0, "byteLength": 8}]),
            ),
            // View runs past its buffer.
            (
                serde_json::json!({"bufferView": 0, "componentType": 5126, "count": 1, "type": "VEC2"}),
                serde_json::json!([{"buffer": 0, "byteOffset": 4, "byteLength": 8}]),
            ),
            // Sparse index beyond count.
            (
                serde_json::json!({"componentType": 5121, "count": 1, "type": "SCALAR",
                "sparse": {"count": 1, "indices": {"bufferView": 0, "componentType": 5121},
                           "values": {"bufferView": 0, "byteOffset": 1}}}),
                serde_json::json!([{"buffer": 0, "byteLength": 8}]),
            ),
            // Unknown component type, missing view.
            (
                serde_json::json!({"bufferView": 0, "componentType": 5124, "count": 1, "type": "SCALAR"}),
                serde_json::json!([{"buffer": 0, "byteLength": 8}]),
            ),
            (
                serde_json::json!({"bufferView": 3, "componentType": 5126, "count": 1, "type": "SCALAR"}),
                serde_json::json!([]),
            ),
        ];
        for (acc, views) in cases {
            let (json, bufs) = asset_with(acc.clone(), views, vec![5u8; 8]);
            let r = read_elements_bytes(Path::new("t.gltf"), &json, &bufs, 0);
            assert!(matches!(r, Err(Error::Invalid { .. })), "{acc}: {r:?}");
        }
    }

    #[test]
    fn glb_chunks_are_aligned_and_padded() {
        let g = glb(b"{\"a\":1}".to_vec(), &[1, 2, 3, 4, 5]).unwrap();
        assert_eq!(&g[0..4], b"glTF");
        assert_eq!(
            u32::from_le_bytes(g[8..12].try_into().unwrap()) as usize,
            g.len()
        );
        let jlen = u32::from_le_bytes(g[12..16].try_into().unwrap()) as usize;
        assert_eq!(jlen, 8);
        assert_eq!(&g[20..28], b"{\"a\":1} ");
        let blen = u32::from_le_bytes(g[28..32].try_into().unwrap()) as usize;
        assert_eq!(blen, 8);
        assert_eq!(&g[32..36], b"BIN\0");
        assert_eq!(&g[36..], &[1, 2, 3, 4, 5, 0, 0, 0]);
    }
}
