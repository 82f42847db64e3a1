//! `EXT_mesh_gpu_instancing`: every instance is placed (and occludes every other and the rest of
//! the scene); instances whose transfers agree within `--tolerance` share one instanced node,
//! the others become instance groups of their own, with the instancing attributes split.
//!
//! Run: `cargo test --release --test integration gpu_instancing::`

use crate::common::{self, read_doc, shbake, tempdir};
use glam::{Quat, Vec3};
use serde_json::{json, Value};
use shbake::samples::{cuboid, plane, MeshData};
use shbake::scene::{asset, import};
use shbake::transfer::{self, TransferKind, TransferOptions};
use std::path::Path;

/// x of each box of the row.
const ROW: [f32; 4] = [-3.0, -1.0, 1.0, 3.0];

/// Appends `data` as a bufferView + accessor of `type_name` (FLOAT); returns the accessor.
fn push(doc: &mut Value, bin: &mut Vec<u8>, data: &[f32], type_name: &str, count: usize) -> usize {
    let offset = bin.len();
    for x in data {
        bin.extend_from_slice(&x.to_le_bytes());
    }
    let views = doc["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": data.len() * 4}));
    let view = views.len() - 1;
    let accessors = doc["accessors"].as_array_mut().unwrap();
    accessors.push(json!({"bufferView": view, "componentType": 5126,
                          "count": count, "type": type_name}));
    let a = accessors.len() - 1;
    if type_name == "VEC3" {
        // POSITION needs min/max; harmless elsewhere.
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for v in data.chunks(3) {
            for c in 0..3 {
                lo[c] = lo[c].min(v[c]);
                hi[c] = hi[c].max(v[c]);
            }
        }
        doc["accessors"][a]["min"] = json!(lo);
        doc["accessors"][a]["max"] = json!(hi);
    }
    a
}

fn push_mesh(doc: &mut Value, bin: &mut Vec<u8>, m: &MeshData) {
    let flat = |v: &[Vec3]| v.iter().flat_map(|p| p.to_array()).collect::<Vec<f32>>();
    let p = push(doc, bin, &flat(&m.positions), "VEC3", m.positions.len());
    let n = push(doc, bin, &flat(&m.normals), "VEC3", m.normals.len());
    let offset = bin.len();
    for i in &m.indices {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let views = doc["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": m.indices.len() * 4}));
    let v = views.len() - 1;
    let accessors = doc["accessors"].as_array_mut().unwrap();
    accessors.push(json!({"bufferView": v, "componentType": 5125,
                          "count": m.indices.len(), "type": "SCALAR"}));
    let i = accessors.len() - 1;
    doc["meshes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"primitives": [{"attributes": {"POSITION": p, "NORMAL": n}, "indices": i}]}));
}

/// A 10×10 plane (mesh 0, node 0) and a unit box (mesh 1) resting on it, placed by node 1 at
/// each of `translations` with `rotations` (`EXT_mesh_gpu_instancing`); with `instanced` false
/// node 1 places the box once, at its own transform, and carries no extension.
fn write_row(path: &Path, translations: &[Vec3], rotations: &[Quat], instanced: bool) {
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"mesh": 0, "name": "floor"}, {"mesh": 1, "name": "boxes"}],
        "meshes": [], "accessors": [], "bufferViews": [],
    });
    let mut bin = Vec::new();
    push_mesh(&mut doc, &mut bin, &plane(5.0, 40));
    push_mesh(
        &mut doc,
        &mut bin,
        &cuboid(Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 1.0, 0.5)),
    );
    if instanced {
        let t: Vec<f32> = translations.iter().flat_map(|t| t.to_array()).collect();
        let r: Vec<f32> = rotations.iter().flat_map(|q| q.to_array()).collect();
        let n = translations.len();
        let ta = push(&mut doc, &mut bin, &t, "VEC3", n);
        let ra = push(&mut doc, &mut bin, &r, "VEC4", rotations.len());
        doc["nodes"][1]["extensions"] =
            json!({"EXT_mesh_gpu_instancing": {"attributes": {"TRANSLATION": ta, "ROTATION": ra}}});
        doc["extensionsUsed"] = json!(["EXT_mesh_gpu_instancing"]);
    }
    doc["buffers"] = json!([{"uri": "row.bin", "byteLength": bin.len()}]);
    std::fs::write(path.with_file_name("row.bin"), &bin).unwrap();
    std::fs::write(path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
}

fn row() -> Vec<Vec3> {
    ROW.iter().map(|&x| Vec3::new(x, 0.0, 0.0)).collect()
}

/// Band-0 shadowed transfer of the floor vertex nearest `at`.
fn floor_g0(scene: &shbake::scene::Scene, t: &transfer::Transfer, at: Vec3) -> f32 {
    let floor = &scene.placements[0];
    let (v, _) = floor
        .positions
        .iter()
        .enumerate()
        .map(|(i, p)| (i, p.distance(at)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    t.coeffs[0][v * t.bands * t.bands]
}

#[test]
fn every_instance_shadows_the_floor() {
    let d = tempdir();
    let opts = TransferOptions {
        kind: TransferKind::Shadowed,
        bands: 3,
        samples: 256,
        ..TransferOptions::default()
    };
    let mut near = Vec::new();
    for instanced in [true, false] {
        let input = d.path().join("row.gltf");
        write_row(&input, &row(), &[Quat::IDENTITY; 4], instanced);
        let a = asset::read(&input).unwrap();
        let scene = import::import(&a, None).unwrap();
        let boxes: Vec<_> = scene.placements[1..].iter().collect();
        if instanced {
            assert_eq!(
                boxes.len(),
                4,
                "one placement per instance, none at the node"
            );
            for (k, b) in boxes.iter().enumerate() {
                assert_eq!((b.node, b.instance), (1, Some(k)));
                let centre = b.positions.iter().sum::<Vec3>() / b.positions.len() as f32;
                assert!(
                    centre.distance(Vec3::new(ROW[k], 0.5, 0.0)) < 1e-5,
                    "{centre}"
                );
            }
        } else {
            assert_eq!(boxes.len(), 1);
        }
        let t = transfer::bake(&scene, &opts, &|_| {});
        // Beside each box's +Z face (0.25 from it) against the open floor at the same x.
        let open = |x: f32| floor_g0(&scene, &t, Vec3::new(x, 0.0, 4.0));
        let beside = |x: f32| floor_g0(&scene, &t, Vec3::new(x, 0.0, 0.75));
        near.push(ROW.map(|x| beside(x) / open(x)));
    }
    println!(
        "floor beside each box / open floor: instanced {:?}, plain {:?}",
        near[0], near[1]
    );
    for k in 0..4 {
        assert!(
            near[0][k] < 0.85,
            "box {k} casts no contact shadow: {:?}",
            near[0]
        );
        // Without the extension no box stands there (the node's one box is at x = 0).
        assert!(near[1][k] > 0.9, "a shadow without a box: {:?}", near[1]);
    }
}

/// The instance groups of `doc`: per node with the extension, its TRANSLATION x values.
fn groups(doc: &common::Doc) -> Vec<(usize, u64, Vec<f32>)> {
    let mut out = Vec::new();
    for (i, n) in doc.json["nodes"].as_array().unwrap().iter().enumerate() {
        if let Some(a) = n.pointer("/extensions/EXT_mesh_gpu_instancing/attributes/TRANSLATION") {
            let (_, t) = doc.floats(a.as_u64().unwrap() as usize);
            out.push((
                i,
                n["mesh"].as_u64().unwrap(),
                t.chunks(3).map(|v| v[0]).collect(),
            ));
        }
    }
    out
}

fn bake(input: &Path, out: &Path, extra: &[&str]) -> common::Run {
    let mut a = vec![
        "bake".to_string(),
        input.display().to_string(),
        "-o".into(),
        out.display().to_string(),
        "--samples".into(),
        "64".into(),
    ];
    a.extend(extra.iter().map(|s| s.to_string()));
    let r = shbake(&a);
    assert_eq!(r.code, 0, "{}", r.stderr);
    r
}

/// Unshadowed transfer depends only on the world normals: translated instances are
/// bit-identical and share, the one turned by 45° is a group of its own (a new child node that
/// places a copy of the mesh), and the split keeps every instance where it was.
#[test]
fn instances_share_when_equal_and_split_where_not() {
    let d = tempdir();
    let input = d.path().join("row.gltf");
    let mut rot = [Quat::IDENTITY; 4];
    rot[2] = Quat::from_rotation_y(std::f32::consts::FRAC_PI_4);
    write_row(&input, &row(), &rot, true);
    let out = d.path().join("o.gltf");
    let report = d.path().join("r.json");
    let r = bake(
        &input,
        &out,
        &[
            "--transfer",
            "unshadowed",
            "--report",
            &report.display().to_string(),
        ],
    );
    assert!(
        r.stderr.contains("node 1: 4 instances in 2 groups"),
        "{}",
        r.stderr
    );
    let doc = read_doc(&out);
    let g = groups(&doc);
    assert_eq!(g.len(), 2, "{g:?}");
    assert_eq!(
        (g[0].0, g[0].1, &g[0].2[..]),
        (1, 1, &[-3.0, -1.0, 3.0][..])
    );
    assert_eq!(&g[1].2[..], [1.0]);
    let child = g[1].0;
    assert_eq!(doc.json["nodes"][1]["children"], json!([child]));
    assert_ne!(
        g[1].1, 1,
        "the turned instance places its own copy of the mesh"
    );
    assert!(doc.json["nodes"][child].get("translation").is_none());
    // Both meshes carry their coefficients; the copy's differ from the original's.
    let (_, a) = doc.coefficients(1, 0);
    let (_, b) = doc.coefficients(g[1].1 as usize, 0);
    assert_ne!(a, b);
    let rep: Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(
        rep["instance_groups"],
        json!([{"node": 1, "instances": 4, "groups": 2, "nodes_added": [child]}])
    );
    assert!(rep["instancing_bytes_saved"].as_u64().unwrap() > 0);
    common::validate(&out);
    // The output places the same boxes in the same places.
    let placed = |p: &Path| {
        let a = asset::read(p).unwrap();
        let mut boxes: Vec<Vec<[i64; 3]>> = import::import(&a, None).unwrap().placements[1..]
            .iter()
            .map(|pl| {
                let mut v: Vec<[i64; 3]> = pl
                    .positions
                    .iter()
                    .map(|p| (*p * 1e4).round().as_i64vec3().to_array())
                    .collect();
                v.sort();
                v
            })
            .collect();
        boxes.sort();
        boxes
    };
    assert_eq!(placed(&input), placed(&out));
    let inspect = shbake(&["inspect", &out.display().to_string()]);
    assert_eq!(inspect.code, 0, "{}", inspect.stderr);
}

/// Shadowed: the boxes shade each other differently, so with `--tolerance 0` each instance is
/// its own group; a tolerance above their measured difference puts all four in one group and
/// keeps the input's instancing accessors. The output is the same at 1 and 2 threads.
#[test]
fn shadowed_instances_group_by_tolerance() {
    let d = tempdir();
    let input = d.path().join("row.gltf");
    write_row(&input, &row(), &[Quat::IDENTITY; 4], true);
    let strict = d.path().join("strict.glb");
    bake(&input, &strict, &["--tolerance", "0", "--threads", "1"]);
    let doc = read_doc(&strict);
    let g = groups(&doc);
    assert_eq!(g.len(), 4, "{g:?}");
    let meshes: std::collections::BTreeSet<u64> = g.iter().map(|x| x.1).collect();
    assert_eq!(meshes.len(), 4);
    common::validate(&strict);
    let again = d.path().join("again.glb");
    bake(&input, &again, &["--tolerance", "0", "--threads", "2"]);
    assert_eq!(
        std::fs::read(&strict).unwrap(),
        std::fs::read(&again).unwrap()
    );

    let loose = d.path().join("loose.gltf");
    let r = bake(&input, &loose, &["--tolerance", "0.5"]);
    assert!(r.stderr.contains("4 instances in 1 group "), "{}", r.stderr);
    let doc = read_doc(&loose);
    let g = groups(&doc);
    assert_eq!(g.len(), 1);
    let input_doc = common::json_of(&input);
    assert_eq!(
        doc.json["nodes"][1]["extensions"], input_doc["nodes"][1]["extensions"],
        "one group keeps the input's accessors"
    );
    common::validate(&loose);
}

#[test]
fn instancing_attributes_of_different_counts_are_refused() {
    let d = tempdir();
    let input = d.path().join("row.gltf");
    write_row(&input, &row(), &[Quat::IDENTITY; 3], true);
    let out = d.path().join("o.glb");
    let r = shbake(&[
        "bake",
        &input.display().to_string(),
        "-o",
        &out.display().to_string(),
    ]);
    common::assert_fails(
        &r,
        &["bake"],
        3,
        &[
            "row.gltf",
            "/nodes/1/extensions/EXT_mesh_gpu_instancing/attributes",
            "elements",
        ],
    );
    assert!(!out.exists());
}
