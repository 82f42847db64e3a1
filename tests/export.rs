//! Export end to end on hand-built assets: the written files are parsed back with the `gltf`
//! crate (an independent reader) and, when `node` and `tests/validator/node_modules` exist, checked
//! by the Khronos glTF-Validator (zero errors).

use crate::common::{glb, tempdir};
use glam::Vec3;
use serde_json::{json, Value};
use shbake::error::Error;
use shbake::export::{self, Baked, WriteSummary};
use shbake::extension::{self, Environment};
use shbake::pack::Packing;
use shbake::scene::asset::SourceAsset;
use shbake::scene::Placement;
use shbake::transfer::Transfer;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------------
// Fixture builder

/// Lays out buffer bytes (4-aligned views) and collects accessors/bufferViews.
#[derive(Default)]
struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Builder {
    fn view(&mut self, bytes: &[u8], target: Option<u64>) -> usize {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    /// Float vertex attribute accessor in its own view.
    fn floats(&mut self, data: &[f32], kind: &str, comps: usize, minmax: bool) -> usize {
        self.floats_with(data, kind, comps, minmax, Some(34962))
    }

    fn floats_with(
        &mut self,
        data: &[f32],
        kind: &str,
        comps: usize,
        minmax: bool,
        target: Option<u64>,
    ) -> usize {
        let bytes: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let mut acc = json!({"bufferView": view, "componentType": 5126, "count": data.len() / comps, "type": kind});
        if minmax {
            let mut lo = vec![f32::INFINITY; comps];
            let mut hi = vec![f32::NEG_INFINITY; comps];
            for e in data.chunks(comps) {
                for k in 0..comps {
                    lo[k] = lo[k].min(e[k]);
                    hi[k] = hi[k].max(e[k]);
                }
            }
            acc["min"] = json!(lo);
            acc["max"] = json!(hi);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    fn indices(&mut self, idx: &[u16]) -> usize {
        let bytes: Vec<u8> = idx.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(34963));
        self.accessors.push(json!({"bufferView": view, "componentType": 5123, "count": idx.len(), "type": "SCALAR"}));
        self.accessors.len() - 1
    }
}

/// A number whose text must survive verbatim.
const PRECISE: &str = "0.123456789123";

fn precise() -> Value {
    serde_json::from_str(PRECISE).unwrap()
}

struct Fixture {
    json: Value,
    bin: Vec<u8>,
    /// Source positions of the baked primitive (mesh 0, primitive 0).
    positions: Vec<Vec3>,
    /// Accessor index of POSITION in the input.
    position_accessor: usize,
}

/// One indexed triangle with NORMAL and TEXCOORD_0, a morph target, an animation, a skin, a
/// camera, a textured material, unknown extensions and extras. `nodes` nodes place mesh 0.
fn triangle(nodes: usize) -> Fixture {
    let mut b = Builder::default();
    let p = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let pos = b.floats(&p, "VEC3", 3, true);
    let nor = b.floats(
        &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        "VEC3",
        3,
        false,
    );
    let uv = b.floats(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0], "VEC2", 2, false);
    let ind = b.indices(&[0, 1, 2]);
    let tgt = b.floats(
        &[0.0, 0.0, 0.5, 0.0, 0.0, 0.5, 0.0, 0.0, 0.5],
        "VEC3",
        3,
        true,
    );
    let times = b.floats_with(&[0.0, 1.0], "SCALAR", 1, true, None);
    let moves = b.floats_with(&[0.0, 0.0, 0.0, 0.0, 1.0, 0.0], "VEC3", 3, false, None);
    let mut node_list = vec![];
    for k in 0..nodes {
        node_list.push(
            json!({"name": format!("tri{k}"), "mesh": 0, "translation": [2.0 * k as f64, 0.0, 0.0],
            "extras": {"precise": precise()}}),
        );
    }
    let cam = node_list.len();
    node_list.push(json!({"name": "cam", "camera": 0, "translation": [0.0, 0.0, 5.0]}));
    let joint = node_list.len();
    node_list.push(json!({"name": "joint"}));
    let scene_nodes: Vec<usize> = (0..node_list.len()).collect();
    let json = json!({
        "asset": {"version": "2.0", "generator": "shbake tests",
                  "extensions": {"EXT_shbake_test_unknown": {"note": "asset-level"}}},
        "extensionsUsed": ["EXT_shbake_test_unknown"],
        "scene": 0,
        "scenes": [{"nodes": scene_nodes, "extras": {"keep": true}}],
        "nodes": node_list,
        "cameras": [{"type": "perspective", "perspective": {"yfov": precise(), "znear": 0.01}}],
        "meshes": [{"name": "tri", "weights": [0.0], "primitives": [{
            "attributes": {"POSITION": pos, "NORMAL": nor, "TEXCOORD_0": uv},
            "indices": ind, "material": 0, "mode": 4,
            "targets": [{"POSITION": tgt}],
            "extensions": {"EXT_shbake_test_unknown": {"level": "primitive"}},
            "extras": {"primitive": precise()}
        }]}],
        "materials": [{"name": "m", "pbrMetallicRoughness": {"baseColorFactor": [1.0, 0.5, 0.25, 1.0],
                       "roughnessFactor": precise()}}],
        "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 33648}],
        "animations": [{"name": "move", "channels": [{"sampler": 0, "target": {"node": joint, "path": "translation"}}],
                        "samplers": [{"input": times, "output": moves, "interpolation": "LINEAR"}]}],
        "skins": [{"joints": [joint], "name": "skin"}],
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{"byteLength": b.bin.len(), "name": "geometry"}],
        "extras": {"root": precise()}
    });
    let _ = cam;
    Fixture {
        json,
        bin: b.bin,
        positions: p.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
        position_accessor: pos,
    }
}

/// Input container variants.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Input {
    ExternalBin,
    DataUri,
    Glb,
}

/// Writes the fixture into `dir` as `input.gltf`/`input.glb` and returns the asset as
/// `scene::asset::read` would return it.
fn materialize(fx: &Fixture, dir: &Path, input: Input) -> SourceAsset {
    let mut json = fx.json.clone();
    let path;
    match input {
        Input::ExternalBin => {
            json["buffers"][0]["uri"] = json!("input.bin");
            std::fs::write(dir.join("input.bin"), &fx.bin).unwrap();
            path = dir.join("input.gltf");
            std::fs::write(&path, serde_json::to_vec_pretty(&json).unwrap()).unwrap();
        }
        Input::DataUri => {
            use base64::Engine as _;
            let b64 = base64::engine::general_purpose::STANDARD.encode(&fx.bin);
            json["buffers"][0]["uri"] =
                json!(format!("data:application/octet-stream;base64,{b64}"));
            path = dir.join("input.gltf");
            std::fs::write(&path, serde_json::to_vec_pretty(&json).unwrap()).unwrap();
        }
        Input::Glb => {
            path = dir.join("input.glb");
            std::fs::write(&path, glb(&json, &fx.bin)).unwrap();
        }
    }
    SourceAsset {
        path,
        json,
        buffers: vec![fx.bin.clone()],
        is_glb: input == Input::Glb,
        root: None,
    }
}

/// A placement of mesh 0 primitive 0 by `node` (positions as given, no unweld).
fn placement(node: usize, positions: &[Vec3]) -> Placement {
    Placement {
        node,
        mesh: 0,
        primitive: 0,
        instance: None,
        positions: positions.to_vec(),
        normals: vec![Vec3::Z; positions.len()],
        triangles: (0..positions.len() as u32 / 3)
            .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect(),
        unweld: None,
        material: Some(0),
    }
}

/// Distinct fake coefficients: placement p, vertex v, coefficient i → p + v/10 + i/1000 − 0.3.
fn fake_transfer(bands: usize, vertices: &[usize], salt: f32) -> Transfer {
    let n2 = bands * bands;
    Transfer {
        bands,
        coeffs: vertices
            .iter()
            .enumerate()
            .map(|(p, &nv)| {
                (0..nv * n2)
                    .map(|k| {
                        salt + p as f32 + (k / n2) as f32 / 10.0 + (k % n2) as f32 / 1000.0 - 0.3
                    })
                    .collect()
            })
            .collect(),
        rays: 0,
        clear_vertices: 0,
        channels: 1,
        interreflection: None,
    }
}

fn environments(bands: usize) -> Vec<Environment> {
    vec![Environment {
        name: "default".into(),
        source: "default".into(),
        basis: extension::BASIS.into(),
        bands,
        coefficients: (0..bands * bands)
            .map(|i| [1.0 + i as f64, 0.5, 0.25])
            .collect(),
        rotation: [0.0, 0.0, 0.0, 1.0],
        window: None,
        lights: Vec::new(),
    }]
}

fn baked<'a>(placements: &'a [Placement], transfer: &'a Transfer, packing: Packing) -> Baked<'a> {
    Baked {
        placements,
        transfer,
        kind: shbake::transfer::TransferKind::Unshadowed,
        samples: 0,
        sampler: None,
        importance: None,
        seed: None,
        environments: environments(transfer.bands),
        default_environment: 0,
        light_slots: Vec::new(),
        packing,
        engine: shbake::pack::Engine::Any,
        storage: shbake::pack::Storage::F32,
        in_place: false,
        tolerance: 0.0,
    }
}

// ---------------------------------------------------------------------------------------------
// Reading outputs back

struct Output {
    json: Value,
    bin: Vec<u8>,
    doc: gltf::Document,
}

fn load(path: &Path) -> Output {
    let bytes = std::fs::read(path).unwrap();
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (json_bytes, bin) = if bytes.starts_with(b"glTF") {
        let glb = check_glb(&bytes);
        (glb.0, glb.1)
    } else {
        let json: Value = serde_json::from_slice(&bytes).unwrap();
        let bin = match json["buffers"][0]["uri"].as_str() {
            Some(uri) => std::fs::read(path.parent().unwrap().join(uri)).unwrap(),
            None => Vec::new(),
        };
        (bytes.clone(), bin)
    };
    // The independent reader resolves the buffers (GLB BIN chunk or relative URI) to the same bytes.
    let buffers = gltf::import_buffers(&gltf.document, path.parent(), gltf.blob.clone())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    if let Some(first) = buffers.first() {
        assert_eq!(
            &first[..bin.len()],
            &bin[..],
            "{}: buffers[0]",
            path.display()
        );
    }
    Output {
        json: serde_json::from_slice(&json_bytes).unwrap(),
        bin,
        doc: gltf.document,
    }
}

/// Checks the GLB layout (glTF 2.0 §4.4) and returns the JSON and BIN chunk contents.
fn check_glb(bytes: &[u8]) -> (Vec<u8>, Vec<u8>) {
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap()) as usize;
    assert_eq!(&bytes[0..4], b"glTF");
    assert_eq!(u32_at(4), 2);
    assert_eq!(u32_at(8), bytes.len(), "header length");
    let jlen = u32_at(12);
    assert_eq!(&bytes[16..20], b"JSON");
    assert_eq!(jlen % 4, 0, "JSON chunk length aligned");
    let json = &bytes[20..20 + jlen];
    let text_end = json.iter().rposition(|&c| c == b'}').unwrap() + 1;
    assert!(
        json[text_end..].iter().all(|&c| c == b' '),
        "JSON padded with spaces"
    );
    let bo = 20 + jlen;
    assert_eq!(bo % 4, 0);
    let blen = u32_at(bo);
    assert_eq!(blen % 4, 0, "BIN chunk length aligned");
    assert_eq!(&bytes[bo + 4..bo + 8], b"BIN\0");
    assert_eq!(bo + 8 + blen, bytes.len());
    let bin = bytes[bo + 8..].to_vec();
    let v: Value = serde_json::from_slice(&json[..text_end]).unwrap();
    let declared = v["buffers"][0]["byteLength"].as_u64().unwrap() as usize;
    assert!(declared <= blen && blen - declared < 4, "BIN padding < 4");
    assert!(
        bin[declared..].iter().all(|&z| z == 0),
        "BIN padded with zeros"
    );
    assert!(v["buffers"][0].get("uri").is_none());
    (json[..text_end].to_vec(), bin)
}

impl Output {
    fn floats(&self, accessor: usize) -> Vec<f32> {
        let acc = self.doc.accessors().nth(accessor).unwrap();
        let n = acc.dimensions().multiplicity();
        let bin = &self.bin;
        match n {
            1 => gltf::accessor::Iter::<f32>::new(acc, |_| Some(bin))
                .unwrap()
                .collect(),
            2 => gltf::accessor::Iter::<[f32; 2]>::new(acc, |_| Some(bin))
                .unwrap()
                .flatten()
                .collect(),
            3 => gltf::accessor::Iter::<[f32; 3]>::new(acc, |_| Some(bin))
                .unwrap()
                .flatten()
                .collect(),
            4 => gltf::accessor::Iter::<[f32; 4]>::new(acc, |_| Some(bin))
                .unwrap()
                .flatten()
                .collect(),
            _ => unreachable!(),
        }
    }

    /// The raw bytes of a dense accessor.
    fn raw(&self, accessor: usize) -> Vec<u8> {
        raw_bytes(&self.json, &self.bin, accessor)
    }

    fn prim(&self, mesh: usize) -> &Value {
        &self.json["meshes"][mesh]["primitives"][0]
    }

    fn ext(&self, mesh: usize) -> extension::Primitive {
        serde_json::from_value(self.prim(mesh)["extensions"][extension::NAME].clone()).unwrap()
    }

    /// Reassembles the vertex-major coefficients of mesh `mesh` primitive 0 from its extension.
    fn coefficients(&self, mesh: usize) -> Vec<f32> {
        let ext = self.ext(mesh);
        let n2 = ext.bands * ext.bands;
        let c = ext.packing.components();
        let attrs: Vec<Vec<f32>> = ext
            .attributes
            .iter()
            .map(|a| self.floats(self.prim(mesh)["attributes"][a].as_u64().unwrap() as usize))
            .collect();
        let vertices = attrs[0].len() / c;
        let mut out = Vec::new();
        for v in 0..vertices {
            for i in 0..n2 {
                out.push(attrs[i / c][v * c + i % c]);
            }
        }
        // Trailing components are zero.
        for v in 0..vertices {
            for i in n2..attrs.len() * c {
                assert_eq!(attrs[i / c][v * c + i % c], 0.0, "trailing component {i}");
            }
        }
        out
    }
}

/// Raw bytes of a dense, tightly packed accessor of (json, bin).
fn raw_bytes(json: &Value, bin: &[u8], accessor: usize) -> Vec<u8> {
    let acc = &json["accessors"][accessor];
    let view = &json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
    let start = view["byteOffset"].as_u64().unwrap_or(0) + acc["byteOffset"].as_u64().unwrap_or(0);
    let len = view["byteLength"].as_u64().unwrap();
    bin[start as usize..(start + len) as usize].to_vec()
}

// ---------------------------------------------------------------------------------------------
// The Khronos glTF-Validator

// The shared helper (tests/common): zero errors, no warnings besides unknown extensions; fails
// instead of skipping under CI.
use crate::common::validate;

fn list(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

// ---------------------------------------------------------------------------------------------
// Tests

/// Bakes the triangle fixture (one node) with 3 bands into `out` and checks everything the
/// output promises (README, "Guarantees").
fn bake_triangle(input: Input, out_name: &str) -> (tempfile::TempDir, PathBuf, WriteSummary) {
    let fx = triangle(1);
    let in_dir = tempdir();
    let asset = materialize(&fx, in_dir.path(), input);
    let input_bytes = std::fs::read(&asset.path).unwrap();
    let out_dir = tempdir();
    let out = out_dir.path().join(out_name);
    let placements = [placement(0, &fx.positions)];
    let transfer = fake_transfer(3, &[3], 0.0);
    let summary = export::write(
        &asset,
        &baked(&placements, &transfer, Packing::Texcoord),
        &out,
    )
    .unwrap();
    assert_eq!(
        std::fs::read(&asset.path).unwrap(),
        input_bytes,
        "input untouched"
    );

    let o = load(&out);
    // Extension declared as used, not required.
    let used: Vec<&str> = o.json["extensionsUsed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(used, ["EXT_shbake_test_unknown", extension::NAME]);
    assert!(o.json.get("extensionsRequired").is_none());
    let root: extension::Root =
        serde_json::from_value(o.json["extensions"][extension::NAME].clone()).unwrap();
    assert_eq!(root.environments, environments(3));
    // Existing sets untouched; 9 coefficients → 5 VEC2 sets TEXCOORD_1..5.
    let prim = o.prim(0);
    let keys: Vec<&String> = prim["attributes"].as_object().unwrap().keys().collect();
    assert_eq!(
        keys,
        [
            "POSITION",
            "NORMAL",
            "TEXCOORD_0",
            "TEXCOORD_1",
            "TEXCOORD_2",
            "TEXCOORD_3",
            "TEXCOORD_4",
            "TEXCOORD_5"
        ]
    );
    for (k, name) in ["POSITION", "NORMAL", "TEXCOORD_0"].iter().enumerate() {
        assert_eq!(
            prim["attributes"][name],
            fx.json["meshes"][0]["primitives"][0]["attributes"][name]
        );
        let a = prim["attributes"][name].as_u64().unwrap() as usize;
        assert_eq!(
            o.raw(a),
            raw_bytes(&fx.json, &fx.bin, a),
            "{name} bytes ({k})"
        );
    }
    for a in 1..=5 {
        let acc = &o.json["accessors"][prim["attributes"][format!("TEXCOORD_{a}")]
            .as_u64()
            .unwrap() as usize];
        assert_eq!(acc["type"], "VEC2");
        assert_eq!(acc["componentType"], 5126);
        assert_eq!(acc["count"], 3);
    }
    let ext = o.ext(0);
    assert_eq!(
        ext,
        extension::Primitive {
            transfer: shbake::transfer::TransferKind::Unshadowed,
            bands: 3,
            packing: Packing::Texcoord,
            attributes: (1..=5).map(|k| format!("TEXCOORD_{k}")).collect(),
            environment: 0,
            samples: 0,
            channels: None,
            bounces: None,
            quantization: None,
            sampler: None,
            importance: None,
            seed: None,
            lights: Vec::new(),
        }
    );
    assert_eq!(
        o.coefficients(0),
        transfer.coeffs[0],
        "coefficients read back"
    );
    // The primitive keeps its indices, mode, targets, material, extensions and extras.
    for key in ["indices", "mode", "material", "targets", "extras"] {
        assert_eq!(
            prim[key], fx.json["meshes"][0]["primitives"][0][key],
            "{key}"
        );
    }
    assert_eq!(
        prim["extensions"]["EXT_shbake_test_unknown"],
        json!({"level": "primitive"})
    );
    // Every other top-level object survives unchanged.
    for key in [
        "asset",
        "scene",
        "scenes",
        "nodes",
        "cameras",
        "materials",
        "samplers",
        "animations",
        "skins",
        "extras",
    ] {
        assert_eq!(o.json[key], fx.json[key], "{key}");
    }
    // Untouched numbers keep their text.
    let text = if out_name.ends_with(".glb") {
        String::from_utf8(check_glb(&std::fs::read(&out).unwrap()).0).unwrap()
    } else {
        std::fs::read_to_string(&out).unwrap()
    };
    assert_eq!(text.matches(PRECISE).count(), 5, "{PRECISE} kept verbatim");
    // The original accessors all still decode to the input's values.
    assert_eq!(
        o.floats(fx.position_accessor),
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    );
    assert_eq!(summary.duplicated_meshes, 0);
    assert_eq!(summary.accessors_added, 5);
    assert!(
        summary.warnings.iter().any(|w| w.contains("three.js")),
        "{:?}",
        summary.warnings
    );
    validate(&out);
    (out_dir, out, summary)
}

#[test]
fn gltf_with_external_bin() {
    let (dir, out, summary) = bake_triangle(Input::ExternalBin, "baked.gltf");
    assert_eq!(list(dir.path()), ["baked.bin", "baked.gltf"]);
    assert_eq!(summary.files, [dir.path().join("baked.bin"), out.clone()]);
    let o = load(&out);
    assert_eq!(
        o.json["buffers"],
        json!([{"byteLength": o.bin.len(), "name": "geometry", "uri": "baked.bin"}])
    );
    assert!(std::fs::read_to_string(&out).unwrap().ends_with("}\n"));
}

#[test]
fn gltf_with_data_uri_buffer() {
    let (dir, out, _) = bake_triangle(Input::DataUri, "baked.gltf");
    assert_eq!(list(dir.path()), ["baked.bin", "baked.gltf"]);
    assert_eq!(load(&out).json["buffers"][0]["uri"], "baked.bin");
}

#[test]
fn glb_in_glb_out() {
    let (dir, out, summary) = bake_triangle(Input::Glb, "baked.glb");
    assert_eq!(list(dir.path()), ["baked.glb"]);
    let o = load(&out);
    // New views are 4-aligned and lie after the original bytes (which start at 0).
    for (k, v) in o.json["bufferViews"].as_array().unwrap().iter().enumerate() {
        assert_eq!(v["byteOffset"].as_u64().unwrap_or(0) % 4, 0, "view {k}");
        assert_eq!(v["buffer"], 0);
    }
    let fx = triangle(1);
    assert_eq!(
        &o.bin[..fx.bin.len()],
        &fx.bin[..],
        "original bytes first, unchanged"
    );
    assert_eq!(
        summary.buffer_bytes as usize,
        o.json["buffers"][0]["byteLength"].as_u64().unwrap() as usize
    );
    assert_eq!(summary.bytes_added, 5 * 3 * 8);
}

#[test]
fn glb_input_to_gltf_output_and_back() {
    let (_d, out, _) = bake_triangle(Input::Glb, "baked.gltf");
    assert_eq!(load(&out).json["buffers"][0]["uri"], "baked.bin");
    let (_d, out, _) = bake_triangle(Input::ExternalBin, "baked.glb");
    assert!(load(&out).json["buffers"][0].get("uri").is_none());
}

#[test]
fn custom_packing_uses_vec4_sh_transfer_attributes() {
    let fx = triangle(1);
    let d = tempdir();
    let asset = materialize(&fx, d.path(), Input::Glb);
    let out = d.path().join("custom.glb");
    let placements = [placement(0, &fx.positions)];
    let transfer = fake_transfer(3, &[3], 0.0);
    let s = export::write(
        &asset,
        &baked(&placements, &transfer, Packing::Custom),
        &out,
    )
    .unwrap();
    let o = load(&out);
    let ext = o.ext(0);
    assert_eq!(ext.packing, Packing::Custom);
    assert_eq!(
        ext.attributes,
        ["_SH_TRANSFER_0", "_SH_TRANSFER_1", "_SH_TRANSFER_2"]
    );
    for a in &ext.attributes {
        let acc = &o.json["accessors"][o.prim(0)["attributes"][a].as_u64().unwrap() as usize];
        assert_eq!(acc["type"], "VEC4");
    }
    assert!(o.prim(0)["attributes"].get("TEXCOORD_1").is_none());
    assert_eq!(o.coefficients(0), transfer.coeffs[0]);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    validate(&out);
}

#[test]
fn rebake_replaces_coefficients_in_place() {
    let fx = triangle(1);
    let d = tempdir();
    let asset = materialize(&fx, d.path(), Input::Glb);
    let placements = [placement(0, &fx.positions)];
    let first = d.path().join("first.glb");
    let t1 = fake_transfer(3, &[3], 0.0);
    export::write(&asset, &baked(&placements, &t1, Packing::Texcoord), &first).unwrap();

    // Read the baked file back as an asset and bake different coefficients into it.
    let o1 = load(&first);
    let again = SourceAsset {
        path: first.clone(),
        json: o1.json.clone(),
        buffers: vec![
            o1.bin[..o1.json["buffers"][0]["byteLength"].as_u64().unwrap() as usize].to_vec(),
        ],
        is_glb: true,
        root: None,
    };
    let second = d.path().join("second.glb");
    let t2 = fake_transfer(3, &[3], 7.0);
    let s = export::write(&again, &baked(&placements, &t2, Packing::Texcoord), &second).unwrap();
    assert_eq!(s.accessors_reused, 5);
    assert_eq!(s.accessors_added, 0);
    assert_eq!(s.accessors_orphaned, 0);
    assert_eq!(s.bytes_added, 0);
    let o2 = load(&second);
    // Same buffer size: the data went into the old bufferViews (only min/max text differs).
    assert_eq!(o2.bin.len(), o1.bin.len());
    assert_eq!(o2.json["bufferViews"], o1.json["bufferViews"]);
    assert_eq!(
        o2.json["accessors"].as_array().unwrap().len(),
        o1.json["accessors"].as_array().unwrap().len()
    );
    assert_eq!(o2.prim(0)["attributes"], o1.prim(0)["attributes"]);
    assert_eq!(o2.coefficients(0), t2.coeffs[0]);
    assert_ne!(o1.coefficients(0), o2.coefficients(0));
    let used = o2.json["extensionsUsed"].as_array().unwrap();
    assert_eq!(used.iter().filter(|e| *e == extension::NAME).count(), 1);
    validate(&second);

    // A different band count: the old sets are dropped (orphaned), the new ones still start at 1.
    let third = d.path().join("third.glb");
    let t3 = fake_transfer(2, &[3], 3.0);
    let s = export::write(&again, &baked(&placements, &t3, Packing::Texcoord), &third).unwrap();
    let o3 = load(&third);
    let keys: Vec<&String> = o3.prim(0)["attributes"]
        .as_object()
        .unwrap()
        .keys()
        .collect();
    assert_eq!(
        keys,
        [
            "POSITION",
            "NORMAL",
            "TEXCOORD_0",
            "TEXCOORD_1",
            "TEXCOORD_2"
        ]
    );
    assert_eq!(o3.coefficients(0), t3.coeffs[0]);
    // Sets 1 and 2 fit in place (same VEC2 × 3 size), sets 3..5 are left unreferenced.
    assert_eq!((s.accessors_reused, s.accessors_orphaned), (2, 3));
    validate(&third);
}

#[test]
fn mesh_placed_by_two_nodes_is_duplicated() {
    let fx = triangle(2);
    let d = tempdir();
    let asset = materialize(&fx, d.path(), Input::ExternalBin);
    let shifted: Vec<Vec3> = fx.positions.iter().map(|p| *p + Vec3::X * 2.0).collect();
    let placements = [placement(0, &fx.positions), placement(1, &shifted)];
    let transfer = fake_transfer(2, &[3, 3], 0.0);
    let out = d.path().join("dup.gltf");
    let s = export::write(
        &asset,
        &baked(&placements, &transfer, Packing::Texcoord),
        &out,
    )
    .unwrap();
    assert_eq!(s.duplicated_meshes, 1);
    let o = load(&out);
    assert_eq!(o.json["meshes"].as_array().unwrap().len(), 2);
    assert_eq!(o.json["nodes"][0]["mesh"], 0);
    assert_eq!(o.json["nodes"][1]["mesh"], 1);
    assert_eq!(o.json["meshes"][1]["name"], "tri");
    let (a0, a1) = (&o.prim(0)["attributes"], &o.prim(1)["attributes"]);
    for name in ["POSITION", "NORMAL", "TEXCOORD_0"] {
        assert_eq!(a0[name], a1[name], "{name} shared");
    }
    assert_eq!(o.prim(0)["indices"], o.prim(1)["indices"]);
    assert_ne!(a0["TEXCOORD_1"], a1["TEXCOORD_1"]);
    assert_eq!(o.coefficients(0), transfer.coeffs[0]);
    assert_eq!(o.coefficients(1), transfer.coeffs[1]);
    validate(&out);
}

/// Quad of 5 vertices (vertex 4 unused, and the only one with x = 9) without normals, indexed.
fn quad() -> Fixture {
    let mut b = Builder::default();
    let p = [
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0, 9.0, 9.0, 9.0,
    ];
    let pos = b.floats(&p, "VEC3", 3, true);
    let uv = b.floats(
        &[0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.5, 0.5],
        "VEC2",
        2,
        false,
    );
    // COLOR_0 as normalized VEC3 u8: 3-byte elements need a 4-byte stride when de-indexed.
    let colors: Vec<u8> = (0..5u8).flat_map(|v| [v * 10, v * 20, 255, 0]).collect();
    let cview = b.view(&colors, Some(34962));
    b.views[cview]["byteStride"] = json!(4);
    b.accessors.push(json!({"bufferView": cview, "componentType": 5121, "normalized": true, "count": 5, "type": "VEC3"}));
    let col = b.accessors.len() - 1;
    let ind = b.indices(&[0, 1, 2, 0, 2, 3]);
    let tgt = b.floats(
        &[
            0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 3.0, 0.0, 0.0, 4.0, 0.0, 0.0, 5.0,
        ],
        "VEC3",
        3,
        true,
    );
    // A sparse morph target without a bufferView: vertex 2 moves by (0, 0, 7).
    let sidx = b.view(&[2], None);
    let sval = b.view(
        &[0.0f32, 0.0, 7.0]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect::<Vec<u8>>(),
        None,
    );
    b.accessors.push(json!({"componentType": 5126, "count": 5, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 7.0],
        "sparse": {"count": 1, "indices": {"bufferView": sidx, "componentType": 5121}, "values": {"bufferView": sval}}}));
    let sparse = b.accessors.len() - 1;
    let json = json!({
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{
            "attributes": {"POSITION": pos, "TEXCOORD_0": uv, "COLOR_0": col},
            "indices": ind, "targets": [{"POSITION": tgt}, {"POSITION": sparse}]}], "weights": [0.5, 0.25]}],
        "accessors": b.accessors, "bufferViews": b.views,
        "buffers": [{"byteLength": b.bin.len()}]
    });
    Fixture {
        json,
        bin: b.bin,
        positions: p.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
        position_accessor: pos,
    }
}

#[test]
fn unwelded_placement_is_deindexed() {
    let fx = quad();
    let d = tempdir();
    let asset = materialize(&fx, d.path(), Input::Glb);
    let map = vec![0u32, 1, 2, 0, 2, 3];
    let mut pl = placement(
        0,
        &map.iter()
            .map(|&m| fx.positions[m as usize])
            .collect::<Vec<_>>(),
    );
    pl.unweld = Some(map.clone());
    let placements = [pl];
    let transfer = fake_transfer(2, &[6], 0.0);
    let out = d.path().join("flat.glb");
    let s = export::write(
        &asset,
        &baked(&placements, &transfer, Packing::Texcoord),
        &out,
    )
    .unwrap();
    assert_eq!(s.deindexed_primitives, 1);
    let o = load(&out);
    let prim = o.prim(0);
    assert!(prim.get("indices").is_none());
    assert!(prim.get("mode").is_none_or(|m| m == 4));
    let attr = |name: &str| prim["attributes"][name].as_u64().unwrap() as usize;
    let want_pos: Vec<f32> = map
        .iter()
        .flat_map(|&m| fx.positions[m as usize].to_array())
        .collect();
    assert_eq!(o.floats(attr("POSITION")), want_pos);
    let pos_acc = &o.json["accessors"][attr("POSITION")];
    assert_eq!(pos_acc["count"], 6);
    // Vertex 4 is gone, so min/max were recomputed.
    assert_eq!(pos_acc["max"], json!([1.0, 1.0, 0.0]));
    assert_eq!(pos_acc["min"], json!([0.0, 0.0, 0.0]));
    let uv: Vec<f32> = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0].to_vec();
    assert_eq!(o.floats(attr("TEXCOORD_0")), uv);
    // COLOR_0 (normalized u8 VEC3) copied byte-wise at a 4-byte stride.
    let col_acc = &o.json["accessors"][attr("COLOR_0")];
    assert_eq!(col_acc["normalized"], true);
    let view = &o.json["bufferViews"][col_acc["bufferView"].as_u64().unwrap() as usize];
    assert_eq!(view["byteStride"], 4);
    let start = view["byteOffset"].as_u64().unwrap() as usize;
    for (i, &m) in map.iter().enumerate() {
        let m = m as u8;
        assert_eq!(
            &o.bin[start + 4 * i..start + 4 * i + 3],
            &[m * 10, m * 20, 255]
        );
    }
    // The morph target is de-indexed too.
    let t = prim["targets"][0]["POSITION"].as_u64().unwrap() as usize;
    let want_t: Vec<f32> = map
        .iter()
        .flat_map(|&m| [0.0, 0.0, (m + 1) as f32])
        .collect();
    assert_eq!(o.floats(t), want_t);
    assert_eq!(o.json["accessors"][t]["max"], json!([0.0, 0.0, 4.0]));
    let t = prim["targets"][1]["POSITION"].as_u64().unwrap() as usize;
    let want_t: Vec<f32> = map
        .iter()
        .flat_map(|&m| [0.0, 0.0, if m == 2 { 7.0 } else { 0.0 }])
        .collect();
    assert_eq!(o.floats(t), want_t);
    assert!(o.json["accessors"][t].get("sparse").is_none());
    assert_eq!(o.coefficients(0), transfer.coeffs[0]);
    assert_eq!(o.prim(0)["attributes"].as_object().unwrap().len(), 3 + 2);
    validate(&out);
}

#[test]
fn output_is_deterministic() {
    let fx = triangle(2);
    let d = tempdir();
    let asset = materialize(&fx, d.path(), Input::ExternalBin);
    let placements = [placement(0, &fx.positions), placement(1, &fx.positions)];
    let transfer = fake_transfer(3, &[3, 3], 0.0);
    let (a, b) = (tempdir(), tempdir());
    for dir in [a.path(), b.path()] {
        export::write(
            &asset,
            &baked(&placements, &transfer, Packing::Texcoord),
            &dir.join("o.gltf"),
        )
        .unwrap();
        export::write(
            &asset,
            &baked(&placements, &transfer, Packing::Custom),
            &dir.join("o.glb"),
        )
        .unwrap();
    }
    for f in ["o.gltf", "o.bin", "o.glb"] {
        assert_eq!(
            std::fs::read(a.path().join(f)).unwrap(),
            std::fs::read(b.path().join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn input_is_never_overwritten() {
    let fx = triangle(1);
    let placements = [placement(0, &fx.positions)];
    let transfer = fake_transfer(2, &[3], 0.0);
    for input in [Input::ExternalBin, Input::Glb] {
        let d = tempdir();
        let asset = materialize(&fx, d.path(), input);
        let before = list(d.path());
        let bytes = std::fs::read(&asset.path).unwrap();
        let r = export::write(
            &asset,
            &baked(&placements, &transfer, Packing::Texcoord),
            &asset.path,
        );
        assert!(matches!(r, Err(Error::Output { .. })), "{r:?}");
        // Also through another spelling of the same path.
        let other = d.path().join(".").join(asset.path.file_name().unwrap());
        let r = export::write(
            &asset,
            &baked(&placements, &transfer, Packing::Texcoord),
            &other,
        );
        assert!(matches!(r, Err(Error::Output { .. })), "{r:?}");
        assert_eq!(std::fs::read(&asset.path).unwrap(), bytes);
        assert_eq!(list(d.path()), before);
    }
    // input.gltf + input.bin → writing input.glb is fine; writing "input.gltf" elsewhere is too,
    // but a .gltf whose .bin would replace the input's buffer is refused.
    let d = tempdir();
    let asset = materialize(&fx, d.path(), Input::ExternalBin);
    std::fs::rename(d.path().join("input.gltf"), d.path().join("renamed.gltf")).unwrap();
    let asset = SourceAsset {
        path: d.path().join("renamed.gltf"),
        ..asset
    };
    let bin = std::fs::read(d.path().join("input.bin")).unwrap();
    let r = export::write(
        &asset,
        &baked(&placements, &transfer, Packing::Texcoord),
        &d.path().join("input.gltf"),
    );
    assert!(matches!(r, Err(Error::Output { .. })), "{r:?}");
    assert_eq!(std::fs::read(d.path().join("input.bin")).unwrap(), bin);
    assert_eq!(list(d.path()), ["input.bin", "renamed.gltf"]);
}

#[test]
fn failure_leaves_nothing_behind() {
    let fx = triangle(1);
    let placements = [placement(0, &fx.positions)];
    let transfer = fake_transfer(2, &[3], 0.0);
    // An image file that does not exist: embedding into .glb fails, naming the image.
    let mut broken = fx.json.clone();
    broken["images"] = json!([{"uri": "missing.png"}]);
    let d = tempdir();
    let asset = SourceAsset {
        json: broken,
        ..materialize(&fx, d.path(), Input::ExternalBin)
    };
    let out_dir = tempdir();
    let r = export::write(
        &asset,
        &baked(&placements, &transfer, Packing::Texcoord),
        &out_dir.path().join("o.glb"),
    );
    assert!(
        matches!(&r, Err(e @ Error::Invalid { .. }) if e.to_string().contains("/images/0/uri")),
        "{r:?}"
    );
    assert!(list(out_dir.path()).is_empty());
    // Transfer that does not match the placements.
    let bad = fake_transfer(2, &[4], 0.0);
    let r = export::write(
        &asset,
        &baked(&placements, &bad, Packing::Texcoord),
        &out_dir.path().join("o.gltf"),
    );
    assert!(r.is_err());
    assert!(list(out_dir.path()).is_empty());
    // Unknown output extension.
    let r = export::write(
        &asset,
        &baked(&placements, &transfer, Packing::Texcoord),
        &out_dir.path().join("o.obj"),
    );
    assert!(matches!(r, Err(Error::Usage(_))), "{r:?}");
    assert!(list(out_dir.path()).is_empty());
}

fn png(color: [u8; 4]) -> Vec<u8> {
    let img = image::RgbaImage::from_pixel(2, 2, image::Rgba(color));
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png).unwrap();
    bytes.into_inner()
}

/// The triangle with a base-colour texture in `tex/check er.png` (URI-escaped).
fn textured(dir: &Path) -> SourceAsset {
    let fx = triangle(1);
    let mut asset = materialize(&fx, dir, Input::ExternalBin);
    asset.json["images"] = json!([{"uri": "tex/check%20er.png", "name": "checker"}]);
    asset.json["textures"] = json!([{"source": 0, "sampler": 0}]);
    asset.json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] =
        json!({"index": 0, "texCoord": 0});
    std::fs::create_dir(dir.join("tex")).unwrap();
    std::fs::write(dir.join("tex/check er.png"), png([200, 100, 50, 255])).unwrap();
    std::fs::write(&asset.path, serde_json::to_vec_pretty(&asset.json).unwrap()).unwrap();
    asset
}

#[test]
fn images_are_copied_or_embedded() {
    let d = tempdir();
    let asset = textured(d.path());
    let fx = triangle(1);
    let placements = [placement(0, &fx.positions)];
    let transfer = fake_transfer(2, &[3], 0.0);
    let b = baked(&placements, &transfer, Packing::Texcoord);

    // Same folder: the URI keeps working, nothing is copied.
    let s = export::write(&asset, &b, &d.path().join("same.gltf")).unwrap();
    assert_eq!(s.files.len(), 2);
    validate(&d.path().join("same.gltf"));

    // Another folder: the image is copied to the same relative path.
    let out = tempdir();
    let s = export::write(&asset, &b, &out.path().join("o.gltf")).unwrap();
    assert_eq!(s.files[0], out.path().join("tex/check er.png"));
    assert_eq!(
        std::fs::read(out.path().join("tex/check er.png")).unwrap(),
        std::fs::read(d.path().join("tex/check er.png")).unwrap()
    );
    assert_eq!(
        load(&out.path().join("o.gltf")).json["images"],
        asset.json["images"]
    );
    validate(&out.path().join("o.gltf"));
    // Writing again next to an identical copy is fine.
    export::write(&asset, &b, &out.path().join("o.gltf")).unwrap();

    // An unrelated file with different content in the way: error, nothing written.
    let clash = tempdir();
    std::fs::create_dir(clash.path().join("tex")).unwrap();
    std::fs::write(clash.path().join("tex/check er.png"), png([1, 2, 3, 255])).unwrap();
    let r = export::write(&asset, &b, &clash.path().join("o.gltf"));
    assert!(matches!(r, Err(Error::Output { .. })), "{r:?}");
    assert_eq!(list(clash.path()), ["tex"]);
    assert_eq!(
        std::fs::read(clash.path().join("tex/check er.png")).unwrap(),
        png([1, 2, 3, 255])
    );

    // .glb: embedded as a bufferView with its MIME type.
    let s = export::write(&asset, &b, &out.path().join("o.glb")).unwrap();
    assert_eq!(s.files, [out.path().join("o.glb")]);
    let o = load(&out.path().join("o.glb"));
    let img = &o.json["images"][0];
    assert!(img.get("uri").is_none());
    assert_eq!(img["mimeType"], "image/png");
    assert_eq!(img["name"], "checker");
    let view = &o.json["bufferViews"][img["bufferView"].as_u64().unwrap() as usize];
    let (start, len) = (
        view["byteOffset"].as_u64().unwrap() as usize,
        view["byteLength"].as_u64().unwrap() as usize,
    );
    assert_eq!(o.bin[start..start + len], png([200, 100, 50, 255])[..]);
    validate(&out.path().join("o.glb"));
}

/// A `..` image URI names a file shared with other assets: a `.gltf` written elsewhere refers to
/// the same file by a new relative URI (nothing is copied), a `.glb` embeds it, and a root
/// folder that does not hold it refuses it.
#[test]
fn image_uri_outside_the_folder_is_referenced_not_copied() {
    let d = tempdir();
    let sub = d.path().join("in");
    std::fs::create_dir(&sub).unwrap();
    let mut asset = textured(&sub);
    asset.json["images"][0]["uri"] = json!("../shared%20lib/outside.png?v=3");
    std::fs::create_dir(d.path().join("shared lib")).unwrap();
    let shared = d.path().join("shared lib/outside.png");
    std::fs::write(&shared, png([10, 20, 30, 255])).unwrap();
    let fx = triangle(1);
    let placements = [placement(0, &fx.positions)];
    let transfer = fake_transfer(2, &[3], 0.0);
    let b = baked(&placements, &transfer, Packing::Texcoord);
    let out = d.path().join("out/deeper");
    std::fs::create_dir_all(&out).unwrap();
    export::write(&asset, &b, &out.join("o.gltf")).unwrap();
    let o = load(&out.join("o.gltf"));
    assert_eq!(o.json["images"][0]["uri"], "../../shared%20lib/outside.png");
    let mut names = list(&out);
    names.sort();
    assert_eq!(names, ["o.bin", "o.gltf"], "nothing copied");
    validate(&out.join("o.gltf"));
    // Beside the input the URI is left alone.
    export::write(&asset, &b, &sub.join("o.gltf")).unwrap();
    assert_eq!(
        load(&sub.join("o.gltf")).json["images"][0]["uri"],
        "../shared%20lib/outside.png?v=3"
    );
    // A .glb embeds the shared file.
    export::write(&asset, &b, &out.join("o.glb")).unwrap();
    let g = load(&out.join("o.glb"));
    let view = &g.json["bufferViews"][g.json["images"][0]["bufferView"].as_u64().unwrap() as usize];
    let (start, len) = (
        view["byteOffset"].as_u64().unwrap() as usize,
        view["byteLength"].as_u64().unwrap() as usize,
    );
    assert_eq!(
        g.bin[start..start + len],
        std::fs::read(&shared).unwrap()[..]
    );
    // Confined to the input's folder, the shared file is refused before anything is written.
    let confined = SourceAsset {
        root: Some(sub.clone()),
        ..asset.clone()
    };
    let elsewhere = tempdir();
    for name in ["o.gltf", "o.glb"] {
        let r = export::write(&confined, &b, &elsewhere.path().join(name));
        assert!(
            matches!(&r, Err(e @ Error::Invalid { .. }) if e.to_string().contains("outside the root folder")),
            "{r:?}"
        );
    }
    assert!(list(elsewhere.path()).is_empty());
}

#[test]
fn inspect_summarizes_a_baked_file() {
    let (_d, out, _) = bake_triangle(Input::Glb, "baked.glb");
    let o = load(&out);
    let s = shbake::inspect::summarize(&o.json, |i| Ok(o.floats(i)));
    assert!(s.declared);
    assert_eq!(s.environments.len(), 1);
    assert_eq!(s.environments[0].band0(), Some([1.0, 0.5, 0.25]));
    assert_eq!(s.primitives.len(), 1);
    let p = &s.primitives[0];
    assert_eq!((p.mesh, p.primitive, p.vertices, p.bands), (0, 0, 3, 3));
    assert_eq!(p.coefficients.len(), 9);
    // fake_transfer: vertex v coefficient i = v/10 + i/1000 − 0.3 → min at v=0, max at v=2.
    for (i, st) in p.coefficients.iter().enumerate() {
        let at = |v: usize| f64::from(v as f32 / 10.0 + i as f32 / 1000.0 - 0.3);
        assert!(
            (st.min - at(0)).abs() < 1e-6 && (st.max - at(2)).abs() < 1e-6,
            "{i}: {st:?}"
        );
        assert!((st.mean - at(1)).abs() < 1e-6, "{i}: {st:?}");
    }
    let text = s.to_text();
    assert!(text.contains("mesh 0 \"tri\" primitive 0: unshadowed, 3 bands, texcoord [TEXCOORD_1 TEXCOORD_2 TEXCOORD_3 TEXCOORD_4 TEXCOORD_5], 3 vertices"), "{text}");
}

#[test]
fn several_buffers_are_consolidated_at_aligned_offsets() {
    // The triangle's data in buffer 1, behind a 5-byte buffer 0 holding an unrelated view.
    let fx = triangle(1);
    let d = tempdir();
    let mut asset = materialize(&fx, d.path(), Input::ExternalBin);
    for v in asset.json["bufferViews"].as_array_mut().unwrap() {
        v["buffer"] = json!(1);
    }
    asset.json["bufferViews"]
        .as_array_mut()
        .unwrap()
        .push(json!({"buffer": 0, "byteOffset": 1, "byteLength": 4}));
    let main = asset.json["buffers"][0].clone();
    asset.json["buffers"] =
        json!([{"byteLength": 5, "uri": "data:application/octet-stream;base64,AQIDBAU="}, main]);
    asset.buffers = vec![vec![1, 2, 3, 4, 5], fx.bin.clone()];
    let placements = [placement(0, &fx.positions)];
    let transfer = fake_transfer(2, &[3], 0.0);
    let out = d.path().join("merged.glb");
    export::write(
        &asset,
        &baked(&placements, &transfer, Packing::Texcoord),
        &out,
    )
    .unwrap();
    let o = load(&out);
    assert_eq!(o.json["buffers"].as_array().unwrap().len(), 1);
    let views = o.json["bufferViews"].as_array().unwrap();
    let n = fx.json["bufferViews"].as_array().unwrap().len();
    for (k, (view, orig)) in views
        .iter()
        .zip(fx.json["bufferViews"].as_array().unwrap())
        .enumerate()
    {
        let old = orig["byteOffset"].as_u64().unwrap();
        assert_eq!(view["byteOffset"].as_u64().unwrap(), 16 + old, "view {k}");
        assert_eq!(view["buffer"], 0);
    }
    assert_eq!(views[n]["byteOffset"], 1);
    assert_eq!(&o.bin[..5], &[1, 2, 3, 4, 5]);
    assert_eq!(&o.bin[16..16 + fx.bin.len()], &fx.bin[..]);
    assert_eq!(
        o.floats(fx.position_accessor),
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    );
    assert_eq!(o.coefficients(0), transfer.coeffs[0]);
    validate(&out);
}
