//! Round-trip fidelity: a differential check of every bakeable corpus model against its
//! baked output, proving that ONLY the additions documented in src/export.rs changed.
//!
//! Allowed differences (src/export.rs module doc): `extensionsUsed` gains the extension; root
//! `extensions.EXT_sh_radiance_transfer`; `accessors`/`bufferViews` gain entries appended at the
//! end (existing accessors identical; existing bufferViews identical except `buffer`/`byteOffset`,
//! re-pointed into the consolidated buffer, and their bytes identical); `buffers` replaced by one
//! buffer; baked primitives gain SH attributes and the extension object; meshes placed by several
//! nodes with different transfers are copied (appended; those nodes' `mesh` repointed; nodes
//! with the same transfer share the original or a copy); unwelded primitives without NORMAL
//! are de-indexed (attributes point at new accessors holding exactly the indexed elements,
//! `indices` removed, strips/fans become mode 4); in .glb output, images with a `uri` become
//! `bufferView` + `mimeType` with identical bytes. Everything else is compared as serialised JSON
//! text (key order and number text exact: serde_json `preserve_order` + `arbitrary_precision`).
//!
//! Run: `cargo test --release --test integration roundtrip:: -- --nocapture` (one summary
//! line per asset).

use crate::common::{corpus, json_of, list, shbake, tempdir};
use base64::Engine as _;
use serde_json::{Map, Value};
use shbake::scene::accessor::{read_f32, read_indices};
use shbake::scene::asset::{self, SourceAsset};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

const EXT: &str = "EXT_sh_radiance_transfer";

/// Exact text of a JSON value (key order, number text).
fn text(v: &Value) -> String {
    serde_json::to_string(v).unwrap()
}

/// `v` as an object with `keys` removed (order of the rest kept).
fn without(v: &Value, keys: &[&str]) -> Value {
    let mut m = v.as_object().cloned().unwrap_or_default();
    for k in keys {
        m.shift_remove(*k);
    }
    Value::Object(m)
}

fn arr<'a>(v: &'a Value, key: &str) -> &'a [Value] {
    v.get(key)
        .and_then(Value::as_array)
        .map_or(&[][..], Vec::as_slice)
}

fn idx(v: Option<&Value>) -> Option<usize> {
    v.and_then(Value::as_u64).map(|i| i as usize)
}

/// The differences found, as "pointer: what" lines.
struct Diff {
    errors: Vec<String>,
}

impl Diff {
    fn same(&mut self, ptr: &str, a: &Value, b: &Value) {
        let (ta, tb) = (text(a), text(b));
        if ta != tb {
            let cut = |s: &str| s.chars().take(300).collect::<String>();
            self.errors.push(format!(
                "{ptr}: changed\n  in:  {}\n  out: {}",
                cut(&ta),
                cut(&tb)
            ));
        }
    }
    fn check(&mut self, ok: bool, msg: impl FnOnce() -> String) {
        if !ok {
            self.errors.push(msg());
        }
    }
}

/// Bytes of image `i` of an asset: its bufferView slice, data URI or file beside the asset.
fn image_bytes(a: &SourceAsset, i: usize) -> Vec<u8> {
    let img = &a.json["images"][i];
    if let Some(uri) = img.get("uri").and_then(Value::as_str) {
        if let Some(rest) = uri.strip_prefix("data:") {
            let (_, data) = rest.split_once(";base64,").expect("base64 data URI");
            return base64::engine::general_purpose::STANDARD
                .decode(data)
                .expect("base64");
        }
        let rel = uri.replace("%20", " ");
        let file = a.path.parent().unwrap().join(rel);
        return std::fs::read(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    }
    let v = idx(img.get("bufferView")).expect("image without uri or bufferView");
    view_bytes(a, v).to_vec()
}

fn view_bytes(a: &SourceAsset, v: usize) -> &[u8] {
    let bv = &a.json["bufferViews"][v];
    let buf = &a.buffers[idx(bv.get("buffer")).unwrap()];
    let off = idx(bv.get("byteOffset")).unwrap_or(0);
    let len = idx(bv.get("byteLength")).unwrap();
    &buf[off..off + len]
}

/// Every accessor index the output's JSON references (core glTF places).
fn referenced_accessors(j: &Value) -> BTreeSet<usize> {
    let mut s = BTreeSet::new();
    for mesh in arr(j, "meshes") {
        for prim in arr(mesh, "primitives") {
            s.extend(idx(prim.get("indices")));
            let mut maps = vec![prim.get("attributes")];
            maps.extend(arr(prim, "targets").iter().map(Some));
            for m in maps.into_iter().flatten().filter_map(Value::as_object) {
                s.extend(m.values().filter_map(Value::as_u64).map(|i| i as usize));
            }
        }
    }
    for skin in arr(j, "skins") {
        s.extend(idx(skin.get("inverseBindMatrices")));
    }
    for anim in arr(j, "animations") {
        for smp in arr(anim, "samplers") {
            s.extend(idx(smp.get("input")));
            s.extend(idx(smp.get("output")));
        }
    }
    s
}

struct Stats {
    baked_prims: usize,
    deindexed: usize,
    copied_meshes: usize,
    accessors_checked: usize,
    views_checked: usize,
    images_checked: usize,
}

/// The vertex indices of each triangle per the glTF spec (§3.7.2.1): TRIANGLES as they are,
/// TRIANGLE_STRIP p_i = {v_i, v_(i+1+i%2), v_(i+2-i%2)}, TRIANGLE_FAN p_i = {v_(i+1), v_(i+2), v_0}.
fn triangle_list(mode: u64, ind: &[u32]) -> Vec<u32> {
    let n = ind.len();
    match mode {
        5 => (0..n.saturating_sub(2))
            .flat_map(|i| [ind[i], ind[i + 1 + i % 2], ind[i + 2 - i % 2]])
            .collect(),
        6 => (0..n.saturating_sub(2))
            .flat_map(|i| [ind[i + 1], ind[i + 2], ind[0]])
            .collect(),
        _ => ind.to_vec(),
    }
}

/// Compares a primitive's attribute (or morph-target) map: original names first, in order, same
/// accessor unless de-indexed (then a new accessor holding exactly the indexed elements).
#[allow(clippy::too_many_arguments)]
fn compare_attr_map(
    d: &mut Diff,
    ptr: &str,
    a: &SourceAsset,
    b: &SourceAsset,
    oa: &Map<String, Value>,
    ob: &Map<String, Value>,
    deindex: Option<&[u32]>,
    extra: &[String],
) {
    let names_a: Vec<&String> = oa.keys().collect();
    let names_b: Vec<&String> = ob.keys().collect();
    let mut expect: Vec<&String> = names_a.clone();
    expect.extend(extra.iter());
    d.check(names_b == expect, || {
        format!("{ptr}: names {names_b:?}, expected {expect:?}")
    });
    let n_orig = arr(&a.json, "accessors").len();
    for (name, va) in oa {
        let Some(vb) = ob.get(name) else { continue };
        match deindex {
            None => d.same(&format!("{ptr}/{name}"), va, vb),
            Some(ind) => {
                let (Some(ia), Some(ib)) = (idx(Some(va)), idx(Some(vb))) else {
                    d.errors.push(format!("{ptr}/{name}: not an index"));
                    continue;
                };
                d.check(ib >= n_orig, || {
                    format!("{ptr}/{name}: de-indexed but points at original accessor {ib}")
                });
                let src = read_f32(a, ia).unwrap();
                let got = read_f32(b, ib).unwrap();
                let c = src.components;
                let elem = |k: u32| -> Vec<u32> {
                    src.data[k as usize * c..(k as usize + 1) * c]
                        .iter()
                        .map(|x| x.to_bits())
                        .collect()
                };
                let got_bits: Vec<u32> = got.data.iter().map(|x| x.to_bits()).collect();
                // Triangle k of the output must be triangle k of the input (glTF winding), its
                // three corners possibly rotated (same winding), never mirrored.
                let ok = got.components == c
                    && got_bits.len() == ind.len() * c
                    && ind.chunks_exact(3).enumerate().all(|(t, tri)| {
                        let out = &got_bits[t * 3 * c..(t + 1) * 3 * c];
                        (0..3).any(|r| {
                            (0..3).all(|k| elem(tri[(k + r) % 3]) == out[k * c..(k + 1) * c])
                        })
                    });
                d.check(ok, || {
                    format!(
                        "{ptr}/{name}: de-indexed data are not accessor {ia}'s triangles \
                         ({} elements, {} expected)",
                        got.count,
                        ind.len()
                    )
                });
                // The new accessor keeps the original's type/componentType/normalized.
                for k in ["componentType", "type", "normalized"] {
                    d.same(
                        &format!("{ptr}/{name} (accessor {ib}).{k}"),
                        &a.json["accessors"][ia]
                            .get(k)
                            .cloned()
                            .unwrap_or(Value::Null),
                        &b.json["accessors"][ib]
                            .get(k)
                            .cloned()
                            .unwrap_or(Value::Null),
                    );
                }
            }
        }
    }
}

fn compare_mesh(
    d: &mut Diff,
    ptr: &str,
    a: &SourceAsset,
    b: &SourceAsset,
    ma: &Value,
    mb: &Value,
    st: &mut Stats,
) {
    d.same(
        ptr,
        &without(ma, &["primitives"]),
        &without(mb, &["primitives"]),
    );
    let (pa, pb) = (arr(ma, "primitives"), arr(mb, "primitives"));
    d.check(pa.len() == pb.len(), || {
        format!("{ptr}/primitives: {} → {}", pa.len(), pb.len())
    });
    for (p, (qa, qb)) in pa.iter().zip(pb).enumerate() {
        let pp = format!("{ptr}/primitives/{p}");
        let Some(ext) = qb.get("extensions").and_then(|e| e.get(EXT)) else {
            d.same(&pp, qa, qb);
            continue;
        };
        st.baked_prims += 1;
        let sh: Vec<String> = arr(ext, "attributes")
            .iter()
            .filter_map(Value::as_str)
            .map(str::to_string)
            .collect();
        d.check(!sh.is_empty(), || {
            format!("{pp}: extension lists no attributes")
        });
        let attrs_a = qa["attributes"].as_object().cloned().unwrap_or_default();
        let attrs_b = qb["attributes"].as_object().cloned().unwrap_or_default();
        let deindexed = qa.get("indices").is_some() && qb.get("indices").is_none();
        let ind = if deindexed {
            st.deindexed += 1;
            d.check(!attrs_a.contains_key("NORMAL"), || {
                format!("{pp}: de-indexed although it has NORMAL")
            });
            let raw = read_indices(a, idx(qa.get("indices")).unwrap()).unwrap();
            Some(triangle_list(
                qa.get("mode").and_then(Value::as_u64).unwrap_or(4),
                &raw,
            ))
        } else {
            None
        };
        compare_attr_map(
            d,
            &format!("{pp}/attributes"),
            a,
            b,
            &attrs_a,
            &attrs_b,
            ind.as_deref(),
            &sh,
        );
        // SH attributes are new accessors.
        let n_orig = arr(&a.json, "accessors").len();
        for name in &sh {
            d.check(idx(attrs_b.get(name)).is_some_and(|i| i >= n_orig), || {
                format!("{pp}/attributes/{name}: not a new accessor")
            });
        }
        let (ta, tb) = (arr(qa, "targets"), arr(qb, "targets"));
        d.check(ta.len() == tb.len(), || {
            format!("{pp}/targets: count changed")
        });
        for (t, (xa, xb)) in ta.iter().zip(tb).enumerate() {
            compare_attr_map(
                d,
                &format!("{pp}/targets/{t}"),
                a,
                b,
                &xa.as_object().cloned().unwrap_or_default(),
                &xb.as_object().cloned().unwrap_or_default(),
                ind.as_deref(),
                &[],
            );
        }
        // mode: strips/fans become lists when de-indexed; otherwise identical.
        let mode_a = qa.get("mode").cloned();
        let mode_b = qb.get("mode").cloned();
        let strip = matches!(qa.get("mode").and_then(Value::as_u64), Some(5 | 6));
        if deindexed && strip {
            d.check(mode_b.as_ref().and_then(Value::as_u64) == Some(4), || {
                format!("{pp}/mode: {mode_a:?} de-indexed → {mode_b:?}, expected 4")
            });
        } else {
            d.same(
                &format!("{pp}/mode"),
                &mode_a.unwrap_or(Value::Null),
                &mode_b.unwrap_or(Value::Null),
            );
        }
        // extensions: original ones identical and in order, EXT appended.
        let ea = qa
            .get("extensions")
            .cloned()
            .unwrap_or(Value::Object(Map::new()));
        let eb = without(&qb["extensions"], &[EXT]);
        d.same(&format!("{pp}/extensions"), &without(&ea, &[EXT]), &eb);
        // Every other key of the primitive identical, in order.
        let skip = ["attributes", "targets", "indices", "mode", "extensions"];
        d.same(&pp, &without(qa, &skip), &without(qb, &skip));
    }
}

/// The whole differential check of input `a` against output `b`.
fn compare(a: &SourceAsset, b: &SourceAsset, st: &mut Stats) -> Vec<String> {
    let mut d = Diff { errors: Vec::new() };
    let (ja, jb) = (&a.json, &b.json);
    let special = [
        "extensionsUsed",
        "extensions",
        "accessors",
        "bufferViews",
        "buffers",
        "meshes",
        "nodes",
        "images",
    ];
    // Root: same keys in the same order (new keys only the allowed ones, appended).
    let ka: Vec<&String> = ja.as_object().unwrap().keys().collect();
    let kb: Vec<&String> = jb.as_object().unwrap().keys().collect();
    let kb_known: Vec<&String> = kb.iter().copied().filter(|k| ka.contains(k)).collect();
    d.check(ka == kb_known, || format!("root keys {ka:?} → {kb:?}"));
    for k in kb.iter().filter(|k| !ka.contains(k)) {
        d.check(
            [
                "extensionsUsed",
                "extensions",
                "accessors",
                "bufferViews",
                "buffers",
            ]
            .contains(&k.as_str()),
            || format!("root: unexpected new key {k}"),
        );
    }
    for k in &ka {
        if !special.contains(&k.as_str()) {
            d.same(&format!("/{k}"), &ja[k.as_str()], &jb[k.as_str()]);
        }
    }

    // extensionsUsed: the original list, then EXT (once).
    let mut used: Vec<Value> = arr(ja, "extensionsUsed").to_vec();
    if !used.iter().any(|v| v == EXT) {
        used.push(Value::from(EXT));
    }
    d.same(
        "/extensionsUsed",
        &Value::Array(used),
        &jb["extensionsUsed"],
    );
    // extensions: the original ones identical, EXT added.
    let ea = ja
        .get("extensions")
        .cloned()
        .unwrap_or(Value::Object(Map::new()));
    d.same(
        "/extensions",
        &without(&ea, &[EXT]),
        &without(&jb["extensions"], &[EXT]),
    );
    d.check(jb["extensions"].get(EXT).is_some(), || {
        "/extensions: no EXT_sh_radiance_transfer".into()
    });

    // accessors: originals identical, new ones appended.
    let (aa, ab) = (arr(ja, "accessors"), arr(jb, "accessors"));
    d.check(ab.len() >= aa.len(), || "/accessors: shrank".into());
    for (i, (x, y)) in aa.iter().zip(ab).enumerate() {
        d.same(&format!("/accessors/{i}"), x, y);
    }

    // bufferViews: identical except buffer/byteOffset; bytes identical.
    let (va, vb) = (arr(ja, "bufferViews"), arr(jb, "bufferViews"));
    d.check(vb.len() >= va.len(), || "/bufferViews: shrank".into());
    for (i, (x, y)) in va.iter().zip(vb).enumerate() {
        let skip = ["buffer", "byteOffset"];
        d.same(
            &format!("/bufferViews/{i}"),
            &without(x, &skip),
            &without(y, &skip),
        );
        d.check(view_bytes(a, i) == view_bytes(b, i), || {
            format!("/bufferViews/{i}: bytes differ")
        });
        st.views_checked += 1;
    }

    // buffers: one consolidated buffer, keeping buffers[0]'s other keys.
    let (ba, bb) = (arr(ja, "buffers"), arr(jb, "buffers"));
    d.check(bb.len() == 1, || {
        format!("/buffers: {} buffers in output", bb.len())
    });
    if let (Some(x), Some(y)) = (ba.first(), bb.first()) {
        let skip = ["uri", "byteLength"];
        d.same("/buffers/0", &without(x, &skip), &without(y, &skip));
        d.check(
            idx(y.get("byteLength")) == b.buffers.first().map(Vec::len),
            || "/buffers/0/byteLength: not the buffer's length".into(),
        );
    }
    if b.is_glb {
        d.check(bb.iter().all(|x| x.get("uri").is_none()), || {
            "/buffers/0: .glb buffer has a uri".into()
        });
    }

    // nodes: identical except `mesh` repointed at an appended copy (each copy placed once).
    let (na, nb) = (arr(ja, "nodes"), arr(jb, "nodes"));
    let (ma, mb) = (arr(ja, "meshes"), arr(jb, "meshes"));
    d.check(na.len() == nb.len(), || "/nodes: count changed".into());
    let mut copy_of: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (i, (x, y)) in na.iter().zip(nb).enumerate() {
        let (mx, my) = (idx(x.get("mesh")), idx(y.get("mesh")));
        if mx != my {
            match (mx, my) {
                (Some(o), Some(c)) if c >= ma.len() => copy_of.entry(c).or_default().push(o),
                _ => d.errors.push(format!("/nodes/{i}/mesh: {mx:?} → {my:?}")),
            }
        }
        let mut y2 = y.clone();
        if let (Some(m), Some(obj)) = (x.get("mesh"), y2.as_object_mut()) {
            obj.insert("mesh".into(), m.clone());
        }
        d.same(&format!("/nodes/{i}"), x, &y2);
    }
    d.check(mb.len() == ma.len() + copy_of.len(), || {
        format!(
            "/meshes: {} → {}, but {} nodes repointed to copies",
            ma.len(),
            mb.len(),
            copy_of.len()
        )
    });
    for (i, (x, y)) in ma.iter().zip(mb).enumerate() {
        compare_mesh(&mut d, &format!("/meshes/{i}"), a, b, x, y, st);
    }
    for (c, origs) in &copy_of {
        // Instancing: a copy may be shared by several nodes placing the same original mesh.
        d.check(origs.iter().all(|o| Some(o) == origs.first()), || {
            format!("/meshes/{c}: placed by nodes of different meshes {origs:?}")
        });
        if let (Some(&o), Some(y)) = (origs.first(), mb.get(*c)) {
            st.copied_meshes += 1;
            compare_mesh(
                &mut d,
                &format!("/meshes/{c} (copy of {o})"),
                a,
                b,
                &ma[o],
                y,
                st,
            );
        }
    }

    // images: identical except uri → bufferView + mimeType (.glb); bytes identical.
    let (ia, ib) = (arr(ja, "images"), arr(jb, "images"));
    d.check(ia.len() == ib.len(), || "/images: count changed".into());
    for (i, (x, y)) in ia.iter().zip(ib).enumerate() {
        let ptr = format!("/images/{i}");
        if x.get("uri").is_some() && y.get("uri").is_none() {
            d.check(b.is_glb, || format!("{ptr}: uri removed in .gltf output"));
            d.check(
                idx(y.get("bufferView")).is_some_and(|v| v >= va.len()),
                || format!("{ptr}: embedded image is not in a new bufferView"),
            );
            d.check(y.get("mimeType").and_then(Value::as_str).is_some(), || {
                format!("{ptr}: embedded image has no mimeType")
            });
            if let Some(m) = x.get("mimeType") {
                d.same(&format!("{ptr}/mimeType"), m, &y["mimeType"]);
            }
            let skip = ["uri", "bufferView", "mimeType"];
            d.same(&ptr, &without(x, &skip), &without(y, &skip));
        } else {
            d.same(&ptr, x, y);
        }
        d.check(image_bytes(a, i) == image_bytes(b, i), || {
            format!("{ptr}: image bytes differ")
        });
        st.images_checked += 1;
    }

    // Every original accessor the output still references: identical decoded values.
    for i in referenced_accessors(jb)
        .into_iter()
        .filter(|&i| i < aa.len())
    {
        let (x, y) = (read_f32(a, i).unwrap(), read_f32(b, i).unwrap());
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        d.check(
            x.count == y.count && x.components == y.components && bits(&x.data) == bits(&y.data),
            || format!("/accessors/{i}: decoded values differ"),
        );
        st.accessors_checked += 1;
    }
    for mesh in mb {
        for prim in arr(mesh, "primitives") {
            if let Some(i) = idx(prim.get("indices")).filter(|&i| i < aa.len()) {
                d.check(
                    read_indices(a, i).unwrap() == read_indices(b, i).unwrap(),
                    || format!("/accessors/{i}: indices differ"),
                );
            }
        }
    }
    d.errors
}

fn bake(input: &Path, output: &Path) -> Result<(), String> {
    let args = [
        "bake".to_string(),
        input.display().to_string(),
        "-o".into(),
        output.display().to_string(),
        "--samples".into(),
        "16".into(),
    ];
    let run = shbake(&args);
    if run.code == 0 {
        Ok(())
    } else {
        Err(format!("exit {}: {}", run.code, run.stderr.trim()))
    }
}

/// Compression an asset requires (shbake refuses these; not part of this check).
fn requires_compression(a: &SourceAsset) -> bool {
    arr(&a.json, "extensionsRequired")
        .iter()
        .any(|e| e == "KHR_draco_mesh_compression" || e == "EXT_meshopt_compression")
}

/// Reads the input's JSON without shbake's refusal of compressed assets.
fn required_of(path: &Path) -> Vec<String> {
    arr(&json_of(path), "extensionsRequired")
        .iter()
        .filter_map(Value::as_str)
        .map(str::to_string)
        .collect()
}

#[test]
fn corpus_roundtrip_changes_only_documented_parts() {
    let Some(dir) = corpus() else { return };
    let models_dir = dir.join("models");
    let models: Vec<String> = list(&models_dir)
        .into_iter()
        .filter(|p| p.ends_with(".gltf") || p.ends_with(".glb"))
        .collect();
    // .gltf outputs too for these (external .bin + images, data URIs, skins/animations).
    let also_gltf = [
        "BoxTextured/glTF/BoxTextured.gltf",
        "Duck/glTF-Embedded/Duck.gltf",
        "Fox/glTF/Fox.gltf",
        "MultiUVTest/glTF/MultiUVTest.gltf",
    ];
    let tmp = tempdir();
    let mut failures = Vec::new();
    let (mut checked, mut skipped) = (0, 0);
    for rel in &models {
        let input = models_dir.join(rel);
        let req = required_of(&input);
        if req
            .iter()
            .any(|e| e == "KHR_draco_mesh_compression" || e == "EXT_meshopt_compression")
        {
            eprintln!("{rel}: skipped (requires {})", req.join(","));
            skipped += 1;
            continue;
        }
        let a = asset::read(&input).unwrap_or_else(|e| panic!("{rel}: {e}"));
        assert!(!requires_compression(&a));
        let mut outs = vec!["glb"];
        if also_gltf.contains(&rel.as_str()) {
            outs.push("gltf");
        }
        for ext in outs {
            // Each output in its own folder (a .gltf output's images are copied beside it).
            let odir = tmp
                .path()
                .join(format!("{}_{ext}", rel.replace(['/', '.'], "_")));
            std::fs::create_dir_all(&odir).unwrap();
            let output = odir.join(format!("out.{ext}"));
            if let Err(e) = bake(&input, &output) {
                failures.push(format!("{rel} → .{ext}: bake failed: {e}"));
                continue;
            }
            let b = asset::read(&output).unwrap_or_else(|e| panic!("{rel} → .{ext}: {e}"));
            let mut st = Stats {
                baked_prims: 0,
                deindexed: 0,
                copied_meshes: 0,
                accessors_checked: 0,
                views_checked: 0,
                images_checked: 0,
            };
            let errors = compare(&a, &b, &mut st);
            eprintln!(
                "{rel} → .{ext}: {} | {} baked prims, {} de-indexed, {} mesh copies, \
                 {} accessors + {} bufferViews + {} images byte-identical",
                if errors.is_empty() { "OK" } else { "DIFF" },
                st.baked_prims,
                st.deindexed,
                st.copied_meshes,
                st.accessors_checked,
                st.views_checked,
                st.images_checked
            );
            if st.baked_prims == 0 {
                failures.push(format!("{rel} → .{ext}: no baked primitive"));
            }
            for e in errors {
                failures.push(format!("{rel} → .{ext}: {e}"));
            }
            checked += 1;
        }
    }
    eprintln!("roundtrip: {checked} outputs checked, {skipped} compressed assets skipped");
    assert!(checked >= 20, "only {checked} outputs checked");
    assert_eq!(
        skipped, 4,
        "expected the 4 Draco/meshopt assets to be skipped"
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The check itself can fail: single undocumented edits of a real baked output are each reported
/// (number text "1.0" → "1", a dropped extras key, a reordered key, a changed image/view byte).
#[test]
fn differential_check_detects_undocumented_edits() {
    let Some(dir) = corpus() else { return };
    let input = dir.join("models/BoxTextured/glTF/BoxTextured.gltf");
    let tmp = tempdir();
    let output = tmp.path().join("out.glb");
    bake(&input, &output).unwrap();
    let a = asset::read(&input).unwrap();
    let b = asset::read(&output).unwrap();
    let st = || Stats {
        baked_prims: 0,
        deindexed: 0,
        copied_meshes: 0,
        accessors_checked: 0,
        views_checked: 0,
        images_checked: 0,
    };
    assert!(compare(&a, &b, &mut st()).is_empty());
    // Number text: same value, different text.
    let mut m = b.clone();
    let n: Value = serde_json::from_str("1").unwrap();
    let f = &mut m.json["materials"][0]["pbrMetallicRoughness"]["metallicFactor"];
    assert_eq!(text(f), "0.0", "fixture changed");
    *f = serde_json::from_str("0").unwrap();
    assert!(!compare(&a, &m, &mut st()).is_empty(), "number text");
    // Key order of a node.
    let mut m = b.clone();
    let node = m.json["nodes"][0].as_object_mut().unwrap();
    let k = node.keys().next().unwrap().clone();
    let v = node.shift_remove(&k).unwrap();
    node.insert(k, v);
    assert!(!compare(&a, &m, &mut st()).is_empty(), "key order");
    // An added key inside a baked primitive.
    let mut m = b.clone();
    m.json["meshes"][0]["primitives"][0]["extras"] = n;
    assert!(!compare(&a, &m, &mut st()).is_empty(), "added extras");
    // One byte of an original bufferView, and of the embedded image.
    let mut m = b.clone();
    let off = idx(m.json["bufferViews"][0].get("byteOffset")).unwrap_or(0);
    m.buffers[0][off] ^= 1;
    assert!(!compare(&a, &m, &mut st()).is_empty(), "view byte");
    let mut m = b.clone();
    let v = idx(m.json["images"][0].get("bufferView")).unwrap();
    let off = idx(m.json["bufferViews"][v].get("byteOffset")).unwrap_or(0);
    m.buffers[0][off + 100] ^= 1;
    assert!(!compare(&a, &m, &mut st()).is_empty(), "image byte");
}
