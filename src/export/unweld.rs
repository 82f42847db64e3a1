//! De-indexing of unwelded primitives ([`crate::scene::Placement::unweld`]): every attribute and
//! morph-target attribute is gathered through the unweld map into a new accessor, the
//! primitive loses its `indices` and strips and fans become TRIANGLES (glTF §3.7.2.1).

use super::doc::{set_min_max, Doc};
use super::{WriteSummary, ARRAY_BUFFER};
use crate::error::{Error, Result};
use crate::scene::accessor::{ComponentType, Info};
use serde_json::{Map, Value};
use std::collections::HashMap;

/// (source accessor, unweld map) → gathered accessor: one cache for attributes and morph
/// targets, so an accessor used by several primitives with the same map is gathered once.
pub(super) type Cache<'m> = HashMap<(usize, &'m [u32]), usize>;

/// Per-component minimum and maximum of `count` tightly packed elements (`info`'s layout) as
/// JSON numbers of the component type (integers as integers, floats as the shortest text that
/// round-trips the f32).
fn min_max(info: &Info, bytes: &[u8], count: usize) -> Option<(Vec<Value>, Vec<Value>)> {
    let ct = info.component_type;
    let size = ct.size();
    let offsets: Vec<usize> = info.component_offsets().collect();
    let mut lo = vec![f64::INFINITY; offsets.len()];
    let mut hi = vec![f64::NEG_INFINITY; offsets.len()];
    if count == 0 {
        return None;
    }
    for e in bytes.chunks_exact(info.element_size()).take(count) {
        for (k, &o) in offsets.iter().enumerate() {
            let v = ct.to_f64(&e[o..o + size]);
            lo[k] = lo[k].min(v);
            hi[k] = hi[k].max(v);
        }
    }
    let num = |v: f64| -> Value {
        if ct == ComponentType::F32 {
            super::doc::f32_number(v as f32)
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

impl<'a> Doc<'a> {
    /// The accessor holding the elements of `source` at `map`, gathered once per cache.
    fn gathered<'m>(
        &mut self,
        cache: &mut Cache<'m>,
        source: usize,
        map: &'m [u32],
        summary: &mut WriteSummary,
    ) -> Result<usize> {
        if let Some(&i) = cache.get(&(source, map)) {
            return Ok(i);
        }
        let i = self.gather(source, map, summary)?;
        cache.insert((source, map), i);
        Ok(i)
    }

    /// A new accessor holding the elements of `source` at `map` (de-indexing), min/max kept
    /// when every element is used and recomputed otherwise.
    fn gather(&mut self, source: usize, map: &[u32], summary: &mut WriteSummary) -> Result<usize> {
        let el = self.source().read_bytes(source)?;
        let size = el.info.element_size();
        let count = el.info.count;
        let stride = size.div_ceil(4) * 4;
        let mut bytes = vec![0u8; map.len() * stride];
        let mut used = vec![false; count];
        for (dst, &m) in bytes.chunks_exact_mut(stride.max(1)).zip(map) {
            let m = m as usize;
            let src = el.bytes.get(m * size..(m + 1) * size).ok_or_else(|| {
                Error::invalid_at(
                    self.path(),
                    el.info.pointer.as_str(),
                    format!("unweld map refers to vertex {m}, the accessor has {count}"),
                )
            })?;
            dst[..size].copy_from_slice(src);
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
            (stride != size).then_some(stride),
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
            let packed: Vec<u8> = bytes
                .chunks_exact(stride.max(1))
                .flat_map(|e| e[..size].iter().copied())
                .collect();
            set_min_max(&mut acc, min_max(&el.info, &packed, map.len()));
        }
        summary.accessors_added += 1;
        self.push_accessor(acc)
    }

    /// De-indexes the primitive `prim` (at JSON pointer `pptr`) through `map`: its attributes
    /// `attrs` and its morph targets point at gathered accessors afterwards.
    pub(super) fn deindex<'m>(
        &mut self,
        pptr: &str,
        prim: &mut Map<String, Value>,
        attrs: &mut Map<String, Value>,
        map: &'m [u32],
        cache: &mut Cache<'m>,
        summary: &mut WriteSummary,
    ) -> Result<()> {
        for (_, v) in attrs.iter_mut() {
            let src = v.as_u64().ok_or_else(|| {
                Error::invalid_at(
                    self.path(),
                    format!("{pptr}/attributes"),
                    "not an accessor index",
                )
            })? as usize;
            *v = Value::from(self.gathered(cache, src, map, summary)? as u64);
        }
        if let Some(targets) = prim.get_mut("targets").and_then(Value::as_array_mut) {
            let mut tgts = std::mem::take(targets);
            for t in tgts.iter_mut().filter_map(Value::as_object_mut) {
                for (_, v) in t.iter_mut() {
                    let Some(src) = v.as_u64() else { continue };
                    *v = Value::from(self.gathered(cache, src as usize, map, summary)? as u64);
                }
            }
            prim.insert("targets".into(), Value::Array(tgts));
        }
        prim.shift_remove("indices");
        if matches!(prim.get("mode").and_then(Value::as_u64), Some(5 | 6)) {
            prim.insert("mode".into(), Value::from(4u64));
        }
        summary.deindexed_primitives += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::accessor::Source;
    use serde_json::json;
    use std::path::Path;

    #[test]
    fn min_max_of_integers_and_matrices() {
        let json = json!({"accessors": [
                {"bufferView": 0, "componentType": 5121, "count": 2, "type": "VEC3"},
                {"bufferView": 1, "componentType": 5120, "count": 1, "type": "MAT2"}],
            "bufferViews": [{"buffer": 0, "byteLength": 6}, {"buffer": 0, "byteOffset": 8, "byteLength": 8}],
            "buffers": [{"byteLength": 16}]});
        let buffers = vec![vec![1, 5, 3, 4, 2, 6, 0, 0, 1, 2, 0, 0, 3, 0xff, 0, 0]];
        let src = Source {
            path: Path::new("t.gltf"),
            json: &json,
            buffers: &buffers,
        };
        let el = src.read_bytes(0).unwrap();
        let (lo, hi) = min_max(&el.info, &el.bytes, 2).unwrap();
        assert_eq!(Value::Array(lo), json!([1, 2, 3]));
        assert_eq!(Value::Array(hi), json!([4, 5, 6]));
        let el = src.read_bytes(1).unwrap();
        let (lo, _) = min_max(&el.info, &el.bytes, 1).unwrap();
        assert_eq!(Value::Array(lo), json!([1, 2, 3, -1]));
    }
}
