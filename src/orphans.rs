//! Coefficient sets that lost their `EXT_sh_radiance_transfer` object: a tool that does not know
//! the extension (glTF-Transform without it registered, say) drops the primitive's object and
//! keeps the attributes, which then look like texture coordinates nobody uses. `inspect` names
//! them; a bake replaces them instead of stacking new sets beside them.
//!
//! The rule, on a primitive without the extension (pure: the document and an accessor reader):
//! * **custom packing**: every `_SH_TRANSFER_k` attribute (the name is shbake's own);
//! * **texcoord packing**: the trailing run of TEXCOORD sets (up to the highest index) that no
//!   texture of the primitive's material reads, each a VEC2 of FLOAT or normalized
//!   UNSIGNED_BYTE/SHORT with one element per vertex. Of that run, the last m sets are
//!   coefficients when m = ⌈c·n²/2⌉ is the count shbake writes for n ≥ 2 bands and c = 1 or 3
//!   channels (n = 2, c = 1 excepted: two unused UV sets are common). When c·n² is odd the
//!   last set's second component is the spare, 0 at every vertex, and a run whose spare
//!   column is all 0 takes only such layouts. The layout covering the whole run wins, else
//!   the longest that fits. Unused UV sets just before the coefficients stay outside it.

use crate::extension;
use crate::math::sh::MAX_BANDS;
use crate::pack::Packing;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};

/// Prefix of the custom packing's attributes.
const CUSTOM_PREFIX: &str = "_SH_TRANSFER_";

/// Coefficient sets of one primitive without their extension object.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Orphan {
    pub mesh: usize,
    pub primitive: usize,
    pub packing: Packing,
    /// The attributes, in set order.
    pub attributes: Vec<String>,
    /// texcoord: the (bands, channels) layout the sets match.
    pub layout: Option<(usize, usize)>,
}

impl Orphan {
    /// "mesh 0 primitive 1: TEXCOORD_1..TEXCOORD_5 (3 bands)".
    #[must_use]
    pub fn describe(&self) -> String {
        let sets = match self.attributes.as_slice() {
            [one] => one.clone(),
            [first, .., last] => format!("{first}..{last}"),
            [] => String::new(),
        };
        let layout = match self.layout {
            Some((n, 3)) => format!(" ({n} bands, RGB)"),
            Some((n, _)) => format!(" ({n} bands)"),
            None => String::new(),
        };
        format!(
            "mesh {} primitive {}: {sets}{layout}",
            self.mesh, self.primitive
        )
    }
}

/// Every primitive's orphaned coefficient sets in `json`, by the rule of this module.
/// `read_accessor(i)` decodes accessor i element-major as f32 (only the spare column is read).
pub fn find(json: &Value, read_accessor: impl Fn(usize) -> crate::Result<Vec<f32>>) -> Vec<Orphan> {
    let mut out = Vec::new();
    let meshes = json.get("meshes").and_then(Value::as_array);
    for (m, mesh) in meshes.into_iter().flatten().enumerate() {
        let prims = mesh.get("primitives").and_then(Value::as_array);
        for (p, prim) in prims.into_iter().flatten().enumerate() {
            if prim
                .get("extensions")
                .and_then(|e| e.get(extension::NAME))
                .is_some()
            {
                continue;
            }
            let Some(attrs) = prim.get("attributes").and_then(Value::as_object) else {
                continue;
            };
            let mut custom: Vec<(usize, &String)> = attrs
                .keys()
                .filter_map(|k| Some((k.strip_prefix(CUSTOM_PREFIX)?.parse().ok()?, k)))
                .collect();
            custom.sort();
            if !custom.is_empty() {
                out.push(Orphan {
                    mesh: m,
                    primitive: p,
                    packing: Packing::Custom,
                    attributes: custom.into_iter().map(|(_, k)| k.clone()).collect(),
                    layout: None,
                });
            }
            if let Some((sets, layout)) = texcoord_run(json, prim, attrs, &read_accessor) {
                out.push(Orphan {
                    mesh: m,
                    primitive: p,
                    packing: Packing::Texcoord,
                    attributes: sets,
                    layout: Some(layout),
                });
            }
        }
    }
    out
}

/// The texcoord rule for one primitive: the orphaned set names and their (bands, channels).
fn texcoord_run(
    json: &Value,
    prim: &Value,
    attrs: &serde_json::Map<String, Value>,
    read_accessor: &impl Fn(usize) -> crate::Result<Vec<f32>>,
) -> Option<(Vec<String>, (usize, usize))> {
    let index = |v: &Value| v.as_u64().and_then(|i| usize::try_from(i).ok());
    let accessor = |i: usize| json.get("accessors").and_then(|a| a.get(i));
    let vertices = attrs
        .get("POSITION")
        .and_then(index)
        .and_then(accessor)
        .and_then(|a| a.get("count"))
        .and_then(Value::as_u64)?;
    let sets: BTreeMap<usize, usize> = attrs
        .iter()
        .filter_map(|(k, v)| Some((k.strip_prefix("TEXCOORD_")?.parse().ok()?, index(v)?)))
        .collect();
    let used = material_texcoords(json, prim);
    let looks_like_coefficients = |a: usize| {
        let Some(acc) = accessor(a) else { return false };
        let ct = acc.get("componentType").and_then(Value::as_u64);
        let normalized = acc.get("normalized").and_then(Value::as_bool) == Some(true);
        acc.get("type").and_then(Value::as_str) == Some("VEC2")
            && acc.get("count").and_then(Value::as_u64) == Some(vertices)
            && (ct == Some(5126) || (normalized && matches!(ct, Some(5121 | 5123))))
    };
    // The trailing run of unused, coefficient-shaped sets, in set order.
    let mut run: Vec<(usize, usize)> = Vec::new();
    let mut k = *sets.keys().next_back()?;
    while let Some(&a) = sets.get(&k) {
        if used.contains(&k) || !looks_like_coefficients(a) {
            break;
        }
        run.push((k, a));
        if k == 0 {
            break;
        }
        k -= 1;
    }
    run.reverse();
    let &(_, last) = run.last()?;
    let spare_is_zero = read_accessor(last)
        .map(|d| d.iter().skip(1).step_by(2).all(|&y| y == 0.0))
        .unwrap_or(false);
    let mut layouts: Vec<(usize, usize, usize)> = Vec::new(); // (sets, bands, channels)
    for c in [1, 3] {
        for n in 2..=MAX_BANDS {
            let values = c * n * n;
            let m = values.div_ceil(2);
            let spare = values % 2 == 1;
            if m > run.len() || (n == 2 && c == 1) || (spare_is_zero && !spare) {
                continue;
            }
            layouts.push((m, n, c));
        }
    }
    let &(m, n, c) = layouts
        .iter()
        .find(|l| l.0 == run.len())
        .or_else(|| layouts.iter().max_by_key(|l| l.0))?;
    let names = run[run.len() - m..]
        .iter()
        .map(|(k, _)| format!("TEXCOORD_{k}"))
        .collect();
    Some((names, (n, c)))
}

/// The TEXCOORD set indices the textures of `prim`'s material read: every texture reference
/// (an object with `index`) in the material, with its `texCoord` (default 0) and a
/// `KHR_texture_transform` override of it.
fn material_texcoords(json: &Value, prim: &Value) -> BTreeSet<usize> {
    fn walk(v: &Value, out: &mut BTreeSet<usize>) {
        match v {
            Value::Object(o) => {
                if o.get("index").is_some_and(Value::is_u64) {
                    let tc = |x: Option<&Value>| x.and_then(Value::as_u64).map(|t| t as usize);
                    out.insert(tc(o.get("texCoord")).unwrap_or(0));
                    if let Some(t) = tc(o
                        .get("extensions")
                        .and_then(|e| e.get("KHR_texture_transform"))
                        .and_then(|t| t.get("texCoord")))
                    {
                        out.insert(t);
                    }
                }
                o.values().for_each(|x| walk(x, out));
            }
            Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
            _ => {}
        }
    }
    let mut out = BTreeSet::new();
    if let Some(mat) = prim
        .get("material")
        .and_then(Value::as_u64)
        .and_then(|m| json.get("materials")?.get(m as usize))
    {
        walk(mat, &mut out);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// A primitive with `sets` VEC2 float TEXCOORD sets (accessor k+1 for set k) over 3
    /// vertices; `spare_zero`: every set's second component is 0.
    fn doc(sets: usize, material: Value) -> Value {
        let mut attrs = serde_json::Map::new();
        attrs.insert("POSITION".into(), json!(0));
        let mut accessors = vec![json!({"componentType": 5126, "count": 3, "type": "VEC3"})];
        for k in 0..sets {
            attrs.insert(format!("TEXCOORD_{k}"), json!(k + 1));
            accessors.push(json!({"componentType": 5126, "count": 3, "type": "VEC2"}));
        }
        json!({
            "meshes": [{"primitives": [{"attributes": attrs, "material": 0}]}],
            "materials": [material],
            "accessors": accessors,
        })
    }

    fn found(json: &Value, spare_zero: bool) -> Vec<String> {
        find(json, |_| {
            Ok([0.1, if spare_zero { 0.0 } else { 0.2 }].repeat(3))
        })
        .into_iter()
        .flat_map(|o| o.attributes)
        .collect()
    }

    fn names(r: std::ops::Range<usize>) -> Vec<String> {
        r.map(|k| format!("TEXCOORD_{k}")).collect()
    }

    #[test]
    fn three_band_sets_after_a_used_uv_set() {
        let textured = json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}});
        assert_eq!(found(&doc(6, textured.clone()), true), names(1..6));
        // An unused UV set before them stays outside the spare layout.
        assert_eq!(found(&doc(6, json!({})), true), names(1..6));
        // A material reading TEXCOORD_3 ends the run above it: too short for a layout.
        let late =
            json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "texCoord": 3}}});
        assert!(found(&doc(6, late), true).is_empty());
        // Four bands (8 sets, no spare column) after one unused UV set.
        assert_eq!(found(&doc(9, json!({})), false), names(1..9));
        // RGB, three bands: 14 sets with a spare.
        assert_eq!(found(&doc(14, json!({})), true), names(0..14));
    }

    #[test]
    fn ordinary_uv_sets_are_not_coefficients() {
        for sets in 1..=3 {
            assert!(found(&doc(sets, json!({})), false).is_empty(), "{sets}");
        }
        // With the extension object the sets are not orphans.
        let mut d = doc(5, json!({}));
        d["meshes"][0]["primitives"][0]["extensions"] = json!({extension::NAME: {}});
        assert!(found(&d, true).is_empty());
        // A VEC3 set is not a coefficient set.
        let mut d = doc(5, json!({}));
        d["accessors"][5]["type"] = json!("VEC3");
        assert!(found(&d, true).is_empty());
    }

    #[test]
    fn custom_sets_are_found_by_name() {
        let d = json!({"meshes": [{"primitives": [{"attributes":
            {"POSITION": 0, "_SH_TRANSFER_1": 2, "_SH_TRANSFER_0": 1, "_OTHER": 3}}]}]});
        let o = find(&d, |_| Ok(Vec::new()));
        assert_eq!(o.len(), 1);
        assert_eq!(o[0].attributes, ["_SH_TRANSFER_0", "_SH_TRANSFER_1"]);
        assert_eq!(
            o[0].describe(),
            "mesh 0 primitive 0: _SH_TRANSFER_0.._SH_TRANSFER_1"
        );
    }
}
