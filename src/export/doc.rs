//! The document being edited: the JSON value, a working copy of the buffers, the appended data,
//! and the small JSON helpers every step uses.

use super::{WriteSummary, ARRAY_BUFFER, VIEW_ALIGN};
use crate::error::{Error, Result};
use crate::pack::{Packed, Storage};
use crate::scene::accessor::Source;
use crate::scene::asset::SourceAsset;
use serde_json::{Map, Number, Value};
use std::collections::HashMap;
use std::path::Path;

pub(super) struct Doc<'a> {
    pub(super) asset: &'a SourceAsset,
    pub(super) json: Value,
    /// Working copy of the original buffers (in-place re-bake writes land here).
    pub(super) buffers: Vec<Vec<u8>>,
    /// New data, laid out after the original buffers; new bufferViews (index ≥
    /// `first_new_view`) have byteOffsets relative to its start.
    pub(super) appended: Vec<u8>,
    pub(super) first_new_view: usize,
    /// Per original buffer: byte ranges [start, end) dropped by [`Doc::consolidate`] (the data
    /// of an earlier bake's `EXT_lights_image_based` images, [`Doc::strip_ibl`]); sorted,
    /// disjoint, no remaining bufferView inside, each a multiple of 16 bytes long or reaching
    /// the buffer's end (so every later view keeps its alignment).
    pub(super) cuts: Vec<Vec<(usize, usize)>>,
}

/// The elements of the array `v[key]` (none when absent or not an array).
pub(super) fn items<'a>(v: &'a Value, key: &str) -> impl Iterator<Item = &'a Value> {
    v.get(key).and_then(Value::as_array).into_iter().flatten()
}

pub(super) fn array_len(json: &Value, key: &str) -> usize {
    json.get(key).and_then(Value::as_array).map_or(0, Vec::len)
}

/// `json[key]` as a mutable array, created (appended to the root) when absent.
pub(super) fn array_mut<'v>(json: &'v mut Value, key: &str) -> Result<&'v mut Vec<Value>> {
    let root = json
        .as_object_mut()
        .ok_or_else(|| Error::Internal("root is not an object".into()))?;
    root.entry(key)
        .or_insert_with(|| Value::Array(Vec::new()))
        .as_array_mut()
        .ok_or_else(|| Error::Internal(format!("`{key}` is not an array")))
}

/// `v[key]` as a mutable object, created (appended) when absent.
pub(super) fn object_mut<'v>(v: &'v mut Value, key: &str) -> Option<&'v mut Map<String, Value>> {
    v.as_object_mut()?
        .entry(key)
        .or_insert_with(|| Value::Object(Map::new()))
        .as_object_mut()
}

/// glTF scene `scene`, or the asset's default scene (`scene`, else 0) when `None`.
pub(super) fn scene_or_default(json: &Value, scene: Option<usize>) -> usize {
    scene
        .or_else(|| {
            json.get("scene")
                .and_then(Value::as_u64)
                .map(|s| s as usize)
        })
        .unwrap_or(0)
}

/// Adds `name` to `extensionsUsed` unless it is listed already.
pub(super) fn mark_used(json: &mut Value, name: &str) -> Result<()> {
    let used = array_mut(json, "extensionsUsed")?;
    if !used.iter().any(|e| e.as_str() == Some(name)) {
        used.push(Value::from(name));
    }
    Ok(())
}

/// Sets `min`/`max` of an accessor object, or removes them when `None`.
pub(super) fn set_min_max(acc: &mut Map<String, Value>, bounds: Option<(Vec<Value>, Vec<Value>)>) {
    match bounds {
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

/// An f32 as a JSON number with the shortest text that round-trips it ("0.1", "1.0", "1e-10").
pub(super) fn f32_number(x: f32) -> Value {
    format!("{x:?}")
        .parse::<Number>()
        .map(Value::Number)
        .unwrap_or(Value::Null)
}

/// Per-component min/max of c-component float elements.
pub(super) fn float_min_max(data: &[f32], c: usize) -> Option<(Vec<Value>, Vec<Value>)> {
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

impl<'a> Doc<'a> {
    pub(super) fn new(asset: &'a SourceAsset) -> Result<Self> {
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

    pub(super) fn path(&self) -> &Path {
        &self.asset.path
    }

    /// The input's accessors, as read: the original JSON and bytes (this bake's edits, which
    /// only renumber views or touch SH accessors, are not seen).
    pub(super) fn source(&self) -> Source<'a> {
        Source::from(self.asset)
    }

    /// Appends `bytes` as a new bufferView (4-byte aligned); returns its index.
    pub(super) fn push_view(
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

    pub(super) fn push_accessor(&mut self, acc: Map<String, Value>) -> Result<usize> {
        let accessors = array_mut(&mut self.json, "accessors")?;
        accessors.push(Value::Object(acc));
        Ok(accessors.len() - 1)
    }

    /// Appends attribute `j` of `packed` as a VEC2/VEC4 accessor: FLOAT with min/max, or a
    /// normalized UNSIGNED_SHORT/UNSIGNED_BYTE (byteStride when elements are padded to 4 bytes).
    pub(super) fn push_attribute(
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
    pub(super) fn reference_counts(&self) -> References {
        let mut acc: HashMap<usize, usize> = HashMap::new();
        let mut views: HashMap<usize, usize> = HashMap::new();
        let bump = |m: &mut HashMap<usize, usize>, v: Option<&Value>| {
            if let Some(i) = v.and_then(Value::as_u64) {
                *m.entry(i as usize).or_default() += 1;
            }
        };
        let j = &self.json;
        for prim in items(j, "meshes").flat_map(|m| items(m, "primitives")) {
            bump(&mut acc, prim.get("indices"));
            let maps =
                std::iter::once(prim.get("attributes")).chain(items(prim, "targets").map(Some));
            for v in maps.flat_map(|m| m.and_then(Value::as_object).into_iter().flatten()) {
                bump(&mut acc, Some(v.1));
            }
        }
        for skin in items(j, "skins") {
            bump(&mut acc, skin.get("inverseBindMatrices"));
        }
        for s in items(j, "animations").flat_map(|a| items(a, "samplers")) {
            bump(&mut acc, s.get("input"));
            bump(&mut acc, s.get("output"));
        }
        for a in items(j, "accessors") {
            bump(&mut views, a.get("bufferView"));
            if let Some(sp) = a.get("sparse") {
                for part in ["indices", "values"] {
                    bump(&mut views, sp.get(part).and_then(|i| i.get("bufferView")));
                }
            }
        }
        for im in items(j, "images") {
            bump(&mut views, im.get("bufferView"));
        }
        References {
            accessors: acc,
            views,
        }
    }
}

/// How often each accessor and bufferView is referenced ([`Doc::reference_counts`]).
pub(super) struct References {
    pub(super) accessors: HashMap<usize, usize>,
    pub(super) views: HashMap<usize, usize>,
}

impl References {
    /// True when accessor `a` or its bufferView `view` is used by anything else as well.
    pub(super) fn shared(&self, a: usize, view: Option<usize>) -> bool {
        self.accessors.get(&a).copied().unwrap_or(0) != 1
            || view.is_none_or(|v| self.views.get(&v).copied().unwrap_or(0) != 1)
    }
}
