//! glTF reading, accessor decoding and world-space import: synthetic assets built here (JSON +
//! bytes in a temp dir) with independently computed expectations, and the shared corpus.

use crate::common;

use glam::{Mat4, Quat, Vec3};
use serde_json::{json, Value};
use shbake::scene::accessor::{read_f32, read_indices};
use shbake::scene::asset::{parse, read, SourceAsset};
use shbake::scene::import::import;
use shbake::scene::{Placement, Scene};
use shbake::ErrorClass;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------- helpers

fn corpus() -> Option<PathBuf> {
    common::corpus_path("models")
}

macro_rules! corpus_or_skip {
    () => {
        match corpus() {
            Some(c) => c,
            None => return,
        }
    };
}

fn load(c: &Path, rel: &str) -> (SourceAsset, Scene) {
    let a = read(&c.join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"));
    let s = import(&a, None).unwrap_or_else(|e| panic!("{rel}: {e}"));
    (a, s)
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}
fn u16_bytes(v: &[u16]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Pads `b` with zeros to a multiple of 4 and returns the offset where the next block starts.
fn pad4(b: &mut Vec<u8>) -> usize {
    while b.len() % 4 != 0 {
        b.push(0);
    }
    b.len()
}

/// Writes `json` (whose buffers[0] gets uri "a.bin" and byteLength) and `bin` into `dir`.
fn write_gltf(dir: &Path, mut json: Value, bin: &[u8]) -> PathBuf {
    json["asset"] = json!({"version": "2.0"});
    json["buffers"] = json!([{"uri": "a.bin", "byteLength": bin.len()}]);
    std::fs::write(dir.join("a.bin"), bin).unwrap();
    let p = dir.join("a.gltf");
    std::fs::write(&p, serde_json::to_vec(&json).unwrap()).unwrap();
    p
}

/// GLB bytes with `json` (buffers[0] without uri) and `bin` as the BIN chunk.
fn glb_bytes(mut json: Value, bin: &[u8]) -> Vec<u8> {
    json["asset"] = json!({"version": "2.0"});
    json["buffers"] = json!([{"byteLength": bin.len()}]);
    common::glb(&json, bin)
}

/// A unit right triangle in the XY plane (CCW seen from +Z), indexed, no normals, as JSON + bin.
fn triangle_asset(nodes: Value, scene_nodes: Value) -> (Value, Vec<u8>) {
    let mut bin = f32_bytes(&[0., 0., 0., 1., 0., 0., 0., 1., 0.]);
    let off = pad4(&mut bin);
    bin.extend(u16_bytes(&[0, 1, 2]));
    let json = json!({
        "scene": 0,
        "scenes": [{"nodes": scene_nodes}],
        "nodes": nodes,
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": off, "byteLength": 6}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}
        ]
    });
    (json, bin)
}

fn face_normal(p: &Placement, t: [u32; 3]) -> Vec3 {
    let [a, b, c] = t.map(|i| p.positions[i as usize]);
    (b - a).cross(c - a)
}

/// Invariants every placement must satisfy.
fn check_invariants(name: &str, s: &Scene) {
    for p in &s.placements {
        assert_eq!(p.positions.len(), p.normals.len(), "{name}");
        for (i, n) in p.normals.iter().enumerate() {
            assert!(
                (n.length() - 1.0).abs() < 1e-4,
                "{name}: normal {i} of node {} is {n}",
                p.node
            );
        }
        assert!(p.positions.iter().all(|v| v.is_finite()), "{name}");
        let nv = p.positions.len() as u32;
        assert!(p.triangles.iter().flatten().all(|&i| i < nv), "{name}");
        if let Some(map) = &p.unweld {
            assert_eq!(map.len(), p.positions.len(), "{name}");
            for (k, t) in p.triangles.iter().enumerate() {
                let k = k as u32;
                assert_eq!(*t, [3 * k, 3 * k + 1, 3 * k + 2], "{name}");
            }
        }
    }
}

fn expect_err(p: &Path, needle: &str) -> shbake::Error {
    let r = read(p).and_then(|a| import(&a, None));
    match r {
        Ok(_) => panic!("{}: expected an error containing {needle:?}", p.display()),
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.contains(needle), "error {msg:?} lacks {needle:?}");
            assert!(
                msg.contains(&p.file_name().unwrap().to_string_lossy().to_string()),
                "error {msg:?} does not name the file"
            );
            e
        }
    }
}

// ---------------------------------------------------------------- synthetic: accessors

#[test]
fn normalized_and_integer_components_follow_the_spec_formulas() {
    let dir = common::tempdir();
    let mut bin: Vec<u8> = vec![0x80, 0x81, 0x00, 0x7f]; // i8: -128 -127 0 127
    bin.extend([0u8, 51, 255, 0]); // u8: 0 51 255 (+pad)
    let o16 = bin.len();
    bin.extend((-32768i16).to_le_bytes());
    bin.extend((-16384i16).to_le_bytes());
    bin.extend(32767i16.to_le_bytes());
    bin.extend([0, 0]);
    let ou16 = bin.len();
    bin.extend(u16_bytes(&[0, 13107, 65535, 0]));
    let ou32 = bin.len();
    bin.extend(70000u32.to_le_bytes());
    let json = json!({
        "bufferViews": [{"buffer": 0, "byteLength": bin.len()}],
        "accessors": [
            {"bufferView": 0, "componentType": 5120, "normalized": true, "count": 4, "type": "SCALAR"},
            {"bufferView": 0, "byteOffset": 4, "componentType": 5121, "normalized": true, "count": 3, "type": "SCALAR"},
            {"bufferView": 0, "byteOffset": o16, "componentType": 5122, "normalized": true, "count": 3, "type": "SCALAR"},
            {"bufferView": 0, "byteOffset": ou16, "componentType": 5123, "normalized": true, "count": 3, "type": "SCALAR"},
            {"bufferView": 0, "componentType": 5120, "count": 4, "type": "SCALAR"},
            {"bufferView": 0, "byteOffset": ou16, "componentType": 5123, "count": 3, "type": "SCALAR"},
            {"bufferView": 0, "byteOffset": ou32, "componentType": 5125, "count": 1, "type": "SCALAR"},
            {"bufferView": 0, "byteOffset": 4, "componentType": 5121, "count": 3, "type": "SCALAR"}
        ]
    });
    let a = read(&write_gltf(dir.path(), json, &bin)).unwrap();
    let d = |i| read_f32(&a, i).unwrap().data;
    assert_eq!(d(0), vec![-1.0, -1.0, 0.0, 1.0]); // max(-128/127, -1) = -1
    assert_eq!(d(1), vec![0.0, 51.0 / 255.0, 1.0]);
    assert_eq!(d(2), vec![-1.0, -16384.0 / 32767.0, 1.0]);
    assert_eq!(d(3), vec![0.0, 0.2, 1.0]);
    assert_eq!(d(4), vec![-128.0, -127.0, 0.0, 127.0]);
    assert_eq!(d(5), vec![0.0, 13107.0, 65535.0]);
    assert_eq!(d(6), vec![70000.0]);
    assert_eq!(read_indices(&a, 6).unwrap(), vec![70000]);
    assert_eq!(read_indices(&a, 7).unwrap(), vec![0, 51, 255]);
    assert_eq!(read_indices(&a, 5).unwrap(), vec![0, 13107, 65535]);
    // Index accessors must be unsigned, unnormalized scalars.
    assert!(read_indices(&a, 4).is_err());
    assert!(read_indices(&a, 3).is_err());
}

#[test]
fn strided_views_zero_accessors_sparse_and_matrices() {
    let dir = common::tempdir();
    // Interleaved: [pos.xyz f32][u8 x4] per vertex, stride 16, 3 vertices.
    let mut bin = Vec::new();
    for v in 0..3u8 {
        bin.extend(f32_bytes(&[
            f32::from(v),
            10.0 + f32::from(v),
            -f32::from(v),
        ]));
        bin.extend([v, v + 1, v + 2, 255]);
    }
    // Sparse: indices u8 [0, 2] and values VEC2 f32.
    let si = bin.len();
    bin.extend([0u8, 2, 0, 0]);
    let sv = bin.len();
    bin.extend(f32_bytes(&[5., 6., 7., 8.]));
    // MAT2 of u8: each 2-byte column padded to 4 bytes.
    let m2 = bin.len();
    bin.extend([1u8, 2, 0xAA, 0xAA, 3, 4, 0xBB, 0xBB]);
    let json = json!({
        "bufferViews": [
            {"buffer": 0, "byteLength": 48, "byteStride": 16},
            {"buffer": 0, "byteOffset": si, "byteLength": 4},
            {"buffer": 0, "byteOffset": sv, "byteLength": 16},
            {"buffer": 0, "byteOffset": m2, "byteLength": 8}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 0, "byteOffset": 12, "componentType": 5121, "count": 3, "type": "VEC4"},
            {"componentType": 5126, "count": 4, "type": "VEC2"},
            {"componentType": 5126, "count": 3, "type": "VEC2",
             "sparse": {"count": 2, "indices": {"bufferView": 1, "componentType": 5121},
                        "values": {"bufferView": 2}}},
            {"bufferView": 3, "componentType": 5121, "count": 1, "type": "MAT2"}
        ]
    });
    let a = read(&write_gltf(dir.path(), json, &bin)).unwrap();
    let p = read_f32(&a, 0).unwrap();
    assert_eq!((p.count, p.components), (3, 3));
    assert_eq!(p.data, vec![0., 10., 0., 1., 11., -1., 2., 12., -2.]);
    let c = read_f32(&a, 1).unwrap();
    assert_eq!(
        c.data,
        vec![0., 1., 2., 255., 1., 2., 3., 255., 2., 3., 4., 255.]
    );
    assert_eq!(read_f32(&a, 2).unwrap().data, vec![0.0; 8]);
    assert_eq!(read_f32(&a, 3).unwrap().data, vec![5., 6., 0., 0., 7., 8.]);
    assert_eq!(read_f32(&a, 4).unwrap().data, vec![1., 2., 3., 4.]);
}

#[test]
fn accessor_bounds_are_checked_before_reading() {
    let dir = common::tempdir();
    let bin = f32_bytes(&[0.0; 12]); // 48 bytes
    let json = json!({
        "bufferViews": [
            {"buffer": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 40, "byteLength": 16},
            {"buffer": 0, "byteLength": 48, "byteStride": 2},
            {"buffer": 0, "byteLength": 48, "byteStride": 8}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 0, "componentType": 5126, "count": 5, "type": "VEC3"},
            {"bufferView": 0, "byteOffset": 4, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 0, "componentType": 5126, "count": 4294967295u64, "type": "VEC3"},
            {"bufferView": 0, "componentType": 5126, "count": 18446744073709551615u64, "type": "VEC3"},
            {"componentType": 5126, "count": 4294967295u64, "type": "VEC4"},
            {"bufferView": 1, "componentType": 5126, "count": 1, "type": "SCALAR"},
            {"bufferView": 0, "byteOffset": 2, "componentType": 5126, "count": 1, "type": "SCALAR"},
            {"bufferView": 2, "componentType": 5126, "count": 1, "type": "SCALAR"},
            {"bufferView": 3, "componentType": 5126, "count": 2, "type": "VEC3"},
            {"bufferView": 9, "componentType": 5126, "count": 1, "type": "SCALAR"},
            {"bufferView": 0, "componentType": 5124, "count": 1, "type": "SCALAR"},
            {"bufferView": 0, "componentType": 5126, "count": 1, "type": "VEC5"},
            {"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR",
             "sparse": {"count": 1, "indices": {"bufferView": 0, "componentType": 5125},
                        "values": {"bufferView": 0}}},
            {"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR",
             "sparse": {"count": 3, "indices": {"bufferView": 0, "componentType": 5125},
                        "values": {"bufferView": 0}}}
        ]
    });
    let a = read(&write_gltf(dir.path(), json, &bin)).unwrap();
    assert!(read_f32(&a, 0).is_ok());
    let msg = |i| read_f32(&a, i).unwrap_err().to_string();
    assert!(msg(1).contains("/accessors/1: count 5 exceeds buffer view length"));
    assert!(msg(2).contains("/accessors/2: count 4 exceeds buffer view length"));
    assert!(msg(3).contains("/accessors/3: count 4294967295 exceeds buffer view length"));
    assert!(msg(4).contains("/accessors/4:"), "{}", msg(4));
    assert!(msg(5).contains("/accessors/5:") && msg(5).contains("limit"));
    assert!(msg(6).contains("/bufferViews/1:"), "{}", msg(6));
    assert!(msg(7).contains("not a multiple"), "{}", msg(7));
    assert!(msg(8).contains("/bufferViews/2/byteStride"), "{}", msg(8));
    assert!(
        msg(9).contains("smaller than the element size"),
        "{}",
        msg(9)
    );
    assert!(msg(10).contains("/accessors/10/bufferView"), "{}", msg(10));
    assert!(msg(11).contains("componentType 5124"), "{}", msg(11));
    assert!(msg(12).contains("VEC5"), "{}", msg(12));
    // Sparse index 0 (the first u32 of an all-zero buffer) is fine; count > accessor count is not.
    assert!(read_f32(&a, 13).is_ok());
    assert!(
        msg(14).contains("/accessors/14/sparse/count"),
        "{}",
        msg(14)
    );
    assert!(msg(99).contains("accessors[99]"), "{}", msg(99));
}

// ---------------------------------------------------------------- synthetic: import

#[test]
fn trs_matches_matrix_and_hierarchy_composes() {
    let dir = common::tempdir();
    let q = Quat::from_axis_angle(Vec3::new(1.0, 2.0, 3.0).normalize(), 0.7);
    let (t, s) = (Vec3::new(1.0, -2.0, 0.5), Vec3::new(2.0, 0.5, 3.0));
    let m = Mat4::from_scale_rotation_translation(s, q, t);
    let parent = Mat4::from_translation(Vec3::new(0.0, 10.0, 0.0));
    let nodes = json!([
        {"mesh": 0, "translation": t.to_array(), "rotation": q.to_array(), "scale": s.to_array()},
        {"mesh": 0, "matrix": m.to_cols_array()},
        {"children": [3], "translation": [0.0, 10.0, 0.0]},
        {"mesh": 0, "matrix": m.to_cols_array()}
    ]);
    let (json, bin) = triangle_asset(nodes, json!([0, 1, 2]));
    let a = read(&write_gltf(dir.path(), json, &bin)).unwrap();
    let s = import(&a, None).unwrap();
    assert_eq!(s.placements.len(), 3);
    let local = [Vec3::ZERO, Vec3::X, Vec3::Y];
    for (p, w) in s.placements.iter().zip([m, m, parent * m]) {
        for (got, l) in p.positions.iter().zip(local) {
            let want = w.transform_point3(l);
            assert!((*got - want).length() < 1e-5, "{got} vs {want}");
        }
    }
    assert_eq!(
        s.placements.iter().map(|p| p.node).collect::<Vec<_>>(),
        vec![0, 1, 3]
    );
    // Flat normal of the world triangle, independently: the rotated and scaled +Z face normal is
    // the inverse transpose of the 3×3 applied to +Z.
    let n_want = (m.inverse().transpose().transform_vector3(Vec3::Z)).normalize();
    for n in &s.placements[0].normals {
        assert!((*n - n_want).length() < 1e-5, "{n} vs {n_want}");
    }
    check_invariants("trs", &s);
}

#[test]
fn negative_scale_flips_winding_and_normals_stay_consistent() {
    let dir = common::tempdir();
    // Triangle with file normals +Z, mirrored in X by the node.
    let mut bin = f32_bytes(&[0., 0., 0., 1., 0., 0., 0., 1., 0.]);
    bin.extend(f32_bytes(&[0., 0., 1., 0., 0., 1., 0., 0., 0.])); // last normal zero-length
    let json = json!({
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"mesh": 0, "scale": [-1.0, 1.0, 1.0]}, {"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}}]}],
        "bufferViews": [{"buffer": 0, "byteLength": 72}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 0, "byteOffset": 36, "componentType": 5126, "count": 3, "type": "VEC3"}
        ]
    });
    let a = read(&write_gltf(dir.path(), json, &bin)).unwrap();
    let s = import(&a, None).unwrap();
    let (mirrored, plain) = (&s.placements[0], &s.placements[1]);
    assert_eq!(plain.triangles, vec![[0, 1, 2]]);
    assert_eq!(mirrored.triangles, vec![[0, 2, 1]]);
    for p in [mirrored, plain] {
        let f = face_normal(p, p.triangles[0]).normalize();
        // Mirroring X of a +Z normal leaves +Z (inverse transpose of diag(-1,1,1)).
        assert!((f - Vec3::Z).length() < 1e-6, "{f}");
        for n in &p.normals {
            assert!(
                (*n - Vec3::Z).length() < 1e-6,
                "{n}: zero normal sanitised to the face"
            );
        }
    }
    check_invariants("mirror", &s);
}

#[test]
fn strip_fan_winding_and_flat_normal_unwelding() {
    let dir = common::tempdir();
    // A 2×3 grid of vertices in the XY plane, CCW strip order seen from +Z.
    let verts = [
        0., 0., 0., 0., 1., 0., 1., 0., 0., 1., 1., 0., 2., 0., 0., 2., 1., 0.,
    ];
    let mut bin = f32_bytes(&verts);
    let json = |mode: u32| {
        json!({
            "scenes": [{"nodes": [0]}],
            "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "mode": mode}]}],
            "bufferViews": [{"buffer": 0, "byteLength": 72}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": 6, "type": "VEC3"}]
        })
    };
    pad4(&mut bin);
    // Strip 0,1,2,3,4,5 (non-indexed): 4 triangles, all facing -Z? Compute: (0,0)->(0,1)->(1,0)
    // is clockwise seen from +Z, so every strip triangle faces -Z when winding alternates right.
    let a = read(&write_gltf(dir.path(), json(5), &bin)).unwrap();
    let s = import(&a, None).unwrap();
    let p = &s.placements[0];
    assert_eq!(p.triangles.len(), 4);
    let map = p.unweld.as_ref().expect("strip shares vertices: unwelded");
    // glTF §3.7.2.1: p_i = {v_i, v_(i+1+i%2), v_(i+2-i%2)}.
    assert_eq!(map, &vec![0, 1, 2, 1, 3, 2, 2, 3, 4, 3, 5, 4]);
    for t in &p.triangles {
        let f = face_normal(p, *t);
        assert!(f.z < 0.0, "strip winding must be consistent: {f}");
        for &v in t {
            assert!((p.normals[v as usize] - Vec3::NEG_Z).length() < 1e-6);
        }
    }
    check_invariants("strip", &s);
    // Fan around vertex 0: (1,2,0), (2,3,0), ... — 4 triangles with consistent sign too.
    let a = read(&write_gltf(dir.path(), json(6), &bin)).unwrap();
    let s = import(&a, None).unwrap();
    let p = &s.placements[0];
    assert_eq!(p.triangles.len(), 4);
    assert_eq!(&p.unweld.as_ref().unwrap()[..6], &[1, 2, 0, 2, 3, 0]);
    // Non-indexed TRIANGLES: each vertex used once, so no unwelding.
    let a = read(&write_gltf(dir.path(), json(4), &bin)).unwrap();
    let s = import(&a, None).unwrap();
    assert!(s.placements[0].unweld.is_none());
    assert_eq!(s.placements[0].triangles, vec![[0, 1, 2], [3, 4, 5]]);
    // POINTS and LINES are skipped, once per primitive.
    let mut j = json(0);
    j["nodes"] = json!([{"mesh": 0}, {"mesh": 0}]);
    j["scenes"] = json!([{"nodes": [0, 1]}]);
    let a = read(&write_gltf(dir.path(), j, &bin)).unwrap();
    let s = import(&a, None).unwrap();
    assert!(s.placements.is_empty());
    assert_eq!(s.skipped.len(), 1);
    assert_eq!(s.skipped[0].mode, "POINTS");
}

#[test]
fn scene_selection_and_sceneless_assets() {
    let dir = common::tempdir();
    let nodes = json!([{"mesh": 0}, {"mesh": 0, "translation": [5, 0, 0]}, {"children": [1]}]);
    let (mut json, bin) = triangle_asset(nodes, json!([0]));
    json["scenes"] = json!([{"nodes": [0]}, {"nodes": [2]}]);
    json["scene"] = json!(1);
    let a = read(&write_gltf(dir.path(), json.clone(), &bin)).unwrap();
    assert_eq!(import(&a, None).unwrap().placements[0].node, 1);
    assert_eq!(import(&a, Some(0)).unwrap().placements[0].node, 0);
    assert!(import(&a, Some(2)).is_err());
    json.as_object_mut().unwrap().remove("scenes");
    json.as_object_mut().unwrap().remove("scene");
    let a = read(&write_gltf(dir.path(), json, &bin)).unwrap();
    let nodes: Vec<usize> = import(&a, None)
        .unwrap()
        .placements
        .iter()
        .map(|p| p.node)
        .collect();
    assert_eq!(nodes, vec![0, 1], "all parentless nodes, depth first");
}

#[test]
fn glb_round_trip_and_malformed_containers() {
    let dir = common::tempdir();
    let (json, bin) = triangle_asset(json!([{"mesh": 0}]), json!([0]));
    let glb = glb_bytes(json.clone(), &bin);
    let good = dir.path().join("t.glb");
    std::fs::write(&good, &glb).unwrap();
    let a = read(&good).unwrap();
    assert!(a.is_glb);
    assert_eq!(a.buffers[0], bin, "BIN chunk padding is cut to byteLength");
    assert_eq!(
        import(&a, None).unwrap().placements[0].positions[1],
        Vec3::X
    );

    let write = |name: &str, bytes: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    expect_err(&write("trunc.glb", &glb[..glb.len() - 5]), "header length");
    expect_err(&write("short.glb", &glb[..7]), "12-byte header");
    let mut bad = glb.clone();
    bad[0] = b'x';
    expect_err(&write("magic.glb", &bad), "magic");
    let mut bad = glb.clone();
    bad[4] = 1;
    expect_err(&write("version.glb", &bad), "version 1");
    let mut bad = glb.clone();
    bad[12..16].copy_from_slice(&100_000u32.to_le_bytes());
    expect_err(&write("chunk.glb", &bad), "runs past the end");
    let mut bad = glb.clone();
    bad[20] = b'#';
    expect_err(&write("json.glb", &bad), "invalid JSON");
    expect_err(&write("bad.gltf", b"{\"asset\": "), "invalid JSON");
    expect_err(
        &write("v1.gltf", br#"{"asset": {"version": "1.0"}}"#),
        "1.0",
    );
    // byteLength larger than the BIN chunk.
    let mut j = json.clone();
    j["asset"] = json!({"version": "2.0"});
    j["buffers"] = json!([{"byteLength": 4096}]);
    expect_err(
        &write("biglen.glb", &common::glb(&j, &bin)),
        "/buffers/0: byteLength 4096",
    );
    j["buffers"] = json!([{"byteLength": 8}, {"byteLength": 8}]);
    expect_err(&write("nouri.glb", &common::glb(&j, &bin)), "/buffers/1");
}

#[test]
fn malformed_graphs_and_indices_are_errors() {
    let dir = common::tempdir();
    let case = |nodes: Value, roots: Value, needle: &str| {
        let (json, bin) = triangle_asset(nodes, roots);
        expect_err(&write_gltf(dir.path(), json, &bin), needle);
    };
    case(
        json!([{"children": [1]}, {"children": [0], "mesh": 0}]),
        json!([]),
        "cycle",
    );
    case(json!([{"children": [0]}]), json!([0]), "cycle");
    case(
        json!([{"children": [2]}, {"children": [2]}, {"mesh": 0}]),
        json!([0, 1]),
        "/nodes/1/children/0: node 2 has more than one parent",
    );
    case(
        json!([{"children": [1]}, {"mesh": 0}]),
        json!([1]),
        "not a root node",
    );
    case(json!([{"mesh": 0}]), json!([0, 0]), "listed twice");
    case(json!([{"mesh": 3}]), json!([0]), "/nodes/0/mesh");
    case(
        json!([{"mesh": 0, "children": [7]}]),
        json!([0]),
        "/nodes/0/children/0",
    );
    case(
        json!([{"mesh": 0, "rotation": [0, 0, 0, 0]}]),
        json!([0]),
        "/nodes/0/rotation",
    );
    case(
        json!([{"mesh": 0, "matrix": [1, 0, 0]}]),
        json!([0]),
        "/nodes/0/matrix",
    );

    // Index out of range.
    let (mut json, mut bin) = triangle_asset(json!([{"mesh": 0}]), json!([0]));
    bin.truncate(bin.len() - 6);
    bin.extend(u16_bytes(&[0, 1, 3]));
    let p = write_gltf(dir.path(), json.clone(), &bin);
    expect_err(&p, "/meshes/0/primitives/0/indices: index 3");
    // Missing POSITION.
    json["meshes"][0]["primitives"][0]["attributes"] = json!({"NORMAL": 0});
    expect_err(&write_gltf(dir.path(), json.clone(), &bin), "POSITION");
    // Non-finite positions.
    let (json, mut bin) = triangle_asset(json!([{"mesh": 0}]), json!([0]));
    bin[0..4].copy_from_slice(&f32::NAN.to_le_bytes());
    expect_err(&write_gltf(dir.path(), json, &bin), "not finite");
}

/// Relative URIs may leave the asset's folder with `..` (asset libraries share files between
/// models); with a root folder (`--root`) every read must stay inside it, whichever way the
/// URI spells the escape. Absolute paths and schemes are refused either way.
#[test]
fn buffer_uris_follow_dotdot_and_the_root_rule() {
    let dir = common::tempdir();
    let sub = dir.path().join("asset");
    std::fs::create_dir(&sub).unwrap();
    let (json, bin) = triangle_asset(json!([{"mesh": 0}]), json!([0]));
    std::fs::write(dir.path().join("shared.bin"), &bin).unwrap();
    let with_uri = |uri: &str, name: &str| {
        let mut j = json.clone();
        j["asset"] = json!({"version": "2.0"});
        j["buffers"] = json!([{"uri": uri, "byteLength": bin.len()}]);
        let p = sub.join(name);
        std::fs::write(&p, serde_json::to_vec(&j).unwrap()).unwrap();
        p
    };
    let within = |p: &Path, root: &Path| {
        shbake::scene::asset::read_within(p, Some(root)).and_then(|a| import(&a, None))
    };
    let refused = |p: &Path, root: &Path, needle: &str| {
        let e = within(p, root).expect_err(needle);
        let msg = e.to_string();
        assert!(msg.contains(needle), "{msg:?} lacks {needle:?}");
        assert!(msg.contains("/buffers/0/uri"), "{msg:?}");
        assert_eq!(e.class(), ErrorClass::Input);
    };
    std::fs::write(sub.join("data file.bin"), &bin).unwrap();
    std::fs::create_dir(sub.join("d")).unwrap();
    assert!(read(&with_uri("data%20file.bin", "ok1.gltf")).is_ok());
    assert!(read(&with_uri("d/../data%20file.bin", "ok2.gltf")).is_ok());
    assert!(within(&with_uri("d/../data%20file.bin", "ok3.gltf"), &sub).is_ok());
    for (i, up) in [
        "../shared.bin",
        "%2e%2e/shared.bin",
        "d/../../shared.bin",
        "..%2Fshared.bin",
    ]
    .into_iter()
    .enumerate()
    {
        let p = with_uri(up, &format!("up{i}.gltf"));
        let a = read(&p).unwrap_or_else(|e| panic!("{up}: {e}"));
        assert_eq!(a.buffers[0], bin, "{up}");
        refused(&p, &sub, "outside the root folder");
        // A root above both files admits them.
        assert!(within(&p, dir.path()).is_ok(), "{up}");
    }
    expect_err(&with_uri("../missing.bin", "t0.gltf"), "missing.bin");
    expect_err(&with_uri("/etc/passwd", "t4.gltf"), "absolute");
    expect_err(&with_uri("file:///etc/passwd", "t5.gltf"), "scheme");
    expect_err(&with_uri("https://example.com/a.bin", "t6.gltf"), "scheme");
    let e = expect_err(&with_uri("missing.bin", "t7.gltf"), "missing.bin");
    assert_eq!(e.class(), ErrorClass::Input);
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(dir.path().join("shared.bin"), sub.join("link.bin")).unwrap();
        let p = with_uri("link.bin", "t8.gltf");
        assert!(read(&p).is_ok());
        refused(&p, &sub, "outside the root folder");
    }
    // Data URI, base64.
    use base64::Engine as _;
    let b64 = base64::engine::general_purpose::STANDARD.encode(&bin);
    let a = read(&with_uri(
        &format!("data:application/octet-stream;base64,{b64}"),
        "d.gltf",
    ))
    .unwrap();
    assert_eq!(a.buffers[0], bin);
    expect_err(
        &with_uri("data:application/octet-stream;base64,@@@", "d2.gltf"),
        "base64",
    );
    // A buffer shorter than its byteLength.
    expect_err(
        &with_uri("data:application/octet-stream;base64,AAAA", "d3.gltf"),
        "/buffers/0: byteLength",
    );
}

#[test]
fn draco_and_meshopt_in_use_are_refused_by_name() {
    let dir = common::tempdir();
    let (mut json, bin) = triangle_asset(json!([{"mesh": 0}]), json!([0]));
    json["meshes"][0]["primitives"][0]["extensions"] =
        json!({"KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}});
    let e = expect_err(
        &write_gltf(dir.path(), json, &bin),
        "KHR_draco_mesh_compression",
    );
    assert_eq!(e.class(), ErrorClass::Unsupported);
    let (mut json, bin) = triangle_asset(json!([{"mesh": 0}]), json!([0]));
    json["extensionsRequired"] = json!(["KHR_mesh_quantization"]);
    assert!(read(&write_gltf(dir.path(), json.clone(), &bin)).is_ok());
    json["bufferViews"][0]["extensions"] = json!({"EXT_meshopt_compression": {}});
    expect_err(
        &write_gltf(dir.path(), json, &bin),
        "EXT_meshopt_compression",
    );
}

// ---------------------------------------------------------------- corpus

#[test]
fn corpus_embedded_triangle_and_flat_normals() {
    let c = corpus_or_skip!();
    let (_, s) = load(&c, "Triangle/glTF-Embedded/Triangle.gltf");
    assert_eq!(s.placements.len(), 1);
    let p = &s.placements[0];
    // The Khronos "Triangle" is (0,0,0), (1,0,0), (0,1,0), CCW seen from +Z, no NORMAL.
    assert_eq!(p.positions, vec![Vec3::ZERO, Vec3::X, Vec3::Y]);
    assert_eq!(p.triangles, vec![[0, 1, 2]]);
    assert!(p.unweld.is_none());
    assert!(p.normals.iter().all(|n| (*n - Vec3::Z).length() < 1e-6));
    check_invariants("Triangle", &s);
}

#[test]
fn corpus_box_variants_agree() {
    let c = corpus_or_skip!();
    let (glb_a, glb) = load(&c, "Box/glTF-Binary/Box.glb");
    let (_, ext) = load(&c, "Box/glTF/Box.gltf");
    let (_, il) = load(&c, "BoxInterleaved/glTF/BoxInterleaved.gltf");
    assert!(glb_a.is_glb);
    let p = &glb.placements[0];
    assert_eq!((p.positions.len(), p.triangles.len()), (24, 12));
    // Box's root node matrix maps local (x, y, z) → (x, -z, y)... read the column-major matrix.
    let m: Vec<f32> = glb_a.json["nodes"][0]["matrix"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap() as f32)
        .collect();
    let m = Mat4::from_cols_slice(&m);
    let pos_acc = glb_a.json["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
        .as_u64()
        .unwrap() as usize;
    let local = read_f32(&glb_a, pos_acc).unwrap();
    for (i, w) in p.positions.iter().enumerate() {
        let l = Vec3::from_slice(&local.data[3 * i..3 * i + 3]);
        assert!((*w - m.transform_point3(l)).length() < 1e-6);
    }
    for other in [&ext, &il] {
        let q = &other.placements[0];
        assert_eq!(q.positions, p.positions);
        assert_eq!(q.normals, p.normals);
        assert_eq!(q.triangles, p.triangles);
    }
    // A convex box: every face normal agrees with its vertices' normals and points outward.
    for t in &p.triangles {
        let f = face_normal(p, *t).normalize();
        for &v in t {
            assert!(f.dot(p.normals[v as usize]) > 0.999);
        }
        let centre = t.iter().map(|&v| p.positions[v as usize]).sum::<Vec3>() / 3.0;
        assert!(f.dot(centre) > 0.0);
    }
    check_invariants("Box", &glb);
}

#[test]
fn corpus_duck_embedded_glb_and_quantized_agree() {
    let c = corpus_or_skip!();
    let (_, glb) = load(&c, "Duck/glTF-Binary/Duck.glb");
    let (_, emb) = load(&c, "Duck/glTF-Embedded/Duck.gltf");
    let (qa, q) = load(&c, "Duck/glTF-Quantized/Duck.gltf");
    assert_eq!(qa.json["extensionsRequired"][0], "KHR_mesh_quantization");
    let (p, e, q) = (&glb.placements[0], &emb.placements[0], &q.placements[0]);
    assert_eq!(p.triangles.len(), 4212);
    assert_eq!(p.positions, e.positions);
    assert_eq!(p.triangles, e.triangles);
    // Quantization step in world units: u16 positions × node scale 1.01e-4 (mesh node is a root).
    let step = 0.000_101_006_16_f32;
    compare_quantized("Duck", p, q, step);
    check_invariants("Duck", &glb);
}

/// The quantized `q` must match `p` (same mesh, float attributes) to within half a quantization
/// `step` per axis (+ f32 slack). The quantizer reorders vertices, so each quantized vertex is
/// matched to the float vertex with the nearest position (and, among coincident ones, the nearest
/// normal), and each quantized triangle to the float triangle with the nearest corners.
fn compare_quantized(name: &str, p: &Placement, q: &Placement, step: f32) {
    assert_eq!(p.positions.len(), q.positions.len(), "{name}");
    assert_eq!(p.triangles.len(), q.triangles.len(), "{name}");
    let tol = step * 0.5 * 3f32.sqrt() + 1e-5;
    // Candidates within `tol` of a point, found through a sort on x (keeps debug runs fast).
    let near = |keys: &[(f32, usize)], x: f32| -> std::ops::Range<usize> {
        let lo = keys.partition_point(|k| k.0 < x - tol);
        let hi = keys.partition_point(|k| k.0 <= x + tol);
        lo..hi
    };
    let mut vkeys: Vec<(f32, usize)> = p
        .positions
        .iter()
        .enumerate()
        .map(|(i, v)| (v.x, i))
        .collect();
    vkeys.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut max_err, mut max_nerr) = (0f32, 0f32);
    for (a, an) in q.positions.iter().zip(&q.normals) {
        let (mut d, mut nd) = (f32::INFINITY, f32::INFINITY);
        for &(_, j) in &vkeys[near(&vkeys, a.x)] {
            let e = (*a - p.positions[j]).length();
            d = d.min(e);
            if e <= tol {
                nd = nd.min((*an - p.normals[j]).length());
            }
        }
        max_err = max_err.max(d);
        max_nerr = max_nerr.max(nd);
    }
    let corners = |pl: &Placement, t: &[u32; 3]| t.map(|i| pl.positions[i as usize]);
    let centroid = |c: [Vec3; 3]| (c[0] + c[1] + c[2]) / 3.0;
    let mut tkeys: Vec<(f32, usize)> = p
        .triangles
        .iter()
        .enumerate()
        .map(|(i, t)| (centroid(corners(p, t)).x, i))
        .collect();
    tkeys.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut max_terr = 0f32;
    for t in &q.triangles {
        let [a, b, c] = corners(q, t);
        let mut d = f32::INFINITY;
        for &(_, j) in &tkeys[near(&tkeys, centroid([a, b, c]).x)] {
            let [x, y, z] = corners(p, &p.triangles[j]);
            // Same triangle up to rotation of the corners (the winding must be preserved).
            for (x, y, z) in [(x, y, z), (y, z, x), (z, x, y)] {
                d = d.min((a - x).length().max((b - y).length()).max((c - z).length()));
            }
        }
        max_terr = max_terr.max(d);
    }
    eprintln!(
        "{name}: quantized max position error {max_err:e}, triangle corner error {max_terr:e} \
         (tolerance {tol:e}), normal error {max_nerr:e}"
    );
    assert!(max_err <= tol, "{name}: {max_err} > {tol}");
    assert!(max_terr <= tol, "{name}: triangles {max_terr} > {tol}");
    // i8 normals: about 1/127 per component (plus the float file's own rounding).
    assert!(max_nerr < 0.02, "{name}: normal error {max_nerr}");
}

#[test]
fn corpus_morph_cube_quantized_matches() {
    let c = corpus_or_skip!();
    let (_, f) = load(&c, "AnimatedMorphCube/glTF/AnimatedMorphCube.gltf");
    let (_, q) = load(
        &c,
        "AnimatedMorphCube/glTF-Quantized/AnimatedMorphCube.gltf",
    );
    // Step: node scale 3.649e-6 × parent scale 100.
    compare_quantized(
        "AnimatedMorphCube",
        &f.placements[0],
        &q.placements[0],
        3.649_006_9e-6 * 100.0,
    );
}

#[test]
fn corpus_sparse_accessor_substitutes_values() {
    let c = corpus_or_skip!();
    let (a, s) = load(&c, "SimpleSparseAccessor/glTF/SimpleSparseAccessor.gltf");
    // Independent decode of the .bin with the offsets from the file's JSON: positions at 72
    // (14 × VEC3 f32), sparse indices at 240 (3 × u16), values at 248 (3 × VEC3 f32).
    let bin = std::fs::read(c.join("SimpleSparseAccessor/glTF/SimpleSparseAccessor.bin")).unwrap();
    let f = |off: usize| f32::from_le_bytes(bin[off..off + 4].try_into().unwrap());
    let mut want: Vec<Vec3> = (0..14)
        .map(|i| Vec3::new(f(72 + 12 * i), f(76 + 12 * i), f(80 + 12 * i)))
        .collect();
    let base = want.clone();
    for k in 0..3 {
        let idx = u16::from_le_bytes([bin[240 + 2 * k], bin[241 + 2 * k]]) as usize;
        want[idx] = Vec3::new(f(248 + 12 * k), f(252 + 12 * k), f(256 + 12 * k));
    }
    assert_ne!(want, base, "the sparse values change something");
    let d = read_f32(&a, 1).unwrap();
    let got: Vec<Vec3> = d.data.chunks(3).map(Vec3::from_slice).collect();
    assert_eq!(got, want);
    // No NORMAL and shared indexed vertices → unwelded, flat.
    let p = &s.placements[0];
    let map = p.unweld.as_ref().expect("shared vertices are unwelded");
    assert_eq!(map.len(), 36);
    assert_eq!(read_indices(&a, 0).unwrap(), *map);
    for (i, &v) in map.iter().enumerate() {
        assert_eq!(p.positions[i], want[v as usize]);
    }
    for t in &p.triangles {
        let f = face_normal(p, *t).normalize();
        for &v in t {
            assert!((p.normals[v as usize] - f).length() < 1e-6);
        }
    }
    check_invariants("SimpleSparseAccessor", &s);
}

#[test]
fn corpus_fox_non_indexed_keeps_vertices_with_face_normals() {
    let c = corpus_or_skip!();
    for rel in ["Fox/glTF/Fox.gltf", "Fox/glTF-Binary/Fox.glb"] {
        let (_, s) = load(&c, rel);
        let p = &s.placements[0];
        assert!(p.unweld.is_none());
        assert_eq!((p.positions.len(), p.triangles.len()), (1728, 576));
        for t in &p.triangles {
            let f = face_normal(p, *t);
            if f.length() > 0.0 {
                for &v in t {
                    assert!((p.normals[v as usize] - f.normalize()).length() < 1e-5);
                }
            }
        }
        check_invariants(rel, &s);
    }
}

#[test]
fn corpus_primitive_modes() {
    let c = corpus_or_skip!();
    let (a, s) = load(&c, "MeshPrimitiveModes/glTF/MeshPrimitiveModes.gltf");
    let modes: Vec<&str> = s.skipped.iter().map(|k| k.mode).collect();
    assert_eq!(modes, vec!["POINTS", "LINES", "LINE_LOOP", "LINE_STRIP"]);
    assert_eq!(s.placements.len(), 3);
    for p in &s.placements {
        let prim = &a.json["meshes"][p.mesh]["primitives"][0];
        let mode = prim["mode"].as_u64().unwrap();
        let n = a.json["accessors"][prim["indices"].as_u64().unwrap() as usize]["count"]
            .as_u64()
            .unwrap() as usize;
        let want = if mode == 4 { n / 3 } else { n - 2 };
        assert_eq!(p.triangles.len(), want, "mode {mode}");
        // The model lies in the XY plane facing the viewer (+Z): consistent winding everywhere.
        for t in &p.triangles {
            assert!(
                face_normal(p, *t).z > 0.0,
                "mode {mode}: triangle {t:?} faces away"
            );
        }
    }
    check_invariants("MeshPrimitiveModes", &s);
}

#[test]
fn corpus_instancing_gives_two_placements() {
    let c = corpus_or_skip!();
    let (_, s) = load(&c, "SimpleMeshes/glTF/SimpleMeshes.gltf");
    assert_eq!(s.placements.len(), 2);
    let (p, q) = (&s.placements[0], &s.placements[1]);
    assert_eq!((p.mesh, q.mesh), (0, 0));
    assert_ne!(p.node, q.node);
    for (a, b) in p.positions.iter().zip(&q.positions) {
        assert!(
            (*b - *a - Vec3::X).length() < 1e-6,
            "second node is translated by +X"
        );
    }
}

#[test]
fn corpus_negative_scale_keeps_front_faces_consistent() {
    let c = corpus_or_skip!();
    let (_, s) = load(&c, "NegativeScaleTest/glTF-Binary/NegativeScaleTest.glb");
    let (mut agree, mut total) = (0usize, 0usize);
    for p in &s.placements {
        for t in &p.triangles {
            let f = face_normal(p, *t);
            if f.length() < 1e-12 {
                continue;
            }
            let mean: Vec3 = t.iter().map(|&v| p.normals[v as usize]).sum();
            total += 1;
            agree += usize::from(f.dot(mean) > 0.0);
        }
    }
    let frac = agree as f64 / total as f64;
    eprintln!("NegativeScaleTest: {agree}/{total} triangles agree ({frac:.5})");
    assert!(frac > 0.99, "{agree}/{total}");
    check_invariants("NegativeScaleTest", &s);
}

#[test]
fn corpus_compressed_assets_are_refused_by_name() {
    let c = corpus_or_skip!();
    for (rel, ext) in [
        ("Box/glTF-Draco/Box.gltf", "KHR_draco_mesh_compression"),
        ("Duck/glTF-Draco/Duck.gltf", "KHR_draco_mesh_compression"),
        ("gltf-transform/BoxMeshopt.glb", "EXT_meshopt_compression"),
        ("gltf-transform/BoxMeshopt.gltf", "EXT_meshopt_compression"),
    ] {
        let e = read(&c.join(rel)).unwrap_err();
        assert_eq!(e.class(), ErrorClass::Unsupported, "{rel}");
        assert!(e.to_string().contains(ext), "{rel}: {e}");
    }
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            walk(&p, out);
        } else if p.extension().is_some_and(|x| x == "gltf" || x == "glb") {
            out.push(p);
        }
    }
}

#[test]
fn corpus_every_other_model_imports() {
    let c = corpus_or_skip!();
    let mut files = Vec::new();
    walk(&c, &mut files);
    files.sort();
    let mut n = 0;
    for f in files {
        let s = f.to_string_lossy();
        if s.contains("Draco") || s.contains("Meshopt") {
            continue;
        }
        let a = read(&f).unwrap_or_else(|e| panic!("{e}"));
        let scene = import(&a, None).unwrap_or_else(|e| panic!("{e}"));
        assert!(!scene.placements.is_empty(), "{s}");
        check_invariants(&s, &scene);
        n += 1;
    }
    assert!(n >= 25, "only {n} models found");
}

// ---------------------------------------------------------------- robustness

/// Deterministic xorshift for the mutation loop.
struct Xs(u64);
impl Xs {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// Replaces one random number in `v` by an interesting value; returns whether it found one.
fn mutate_number(v: &mut Value, pick: &mut u64, repl: &Value) -> bool {
    match v {
        Value::Number(_) => {
            if *pick == 0 {
                *v = repl.clone();
                return true;
            }
            *pick -= 1;
            false
        }
        Value::Array(a) => a.iter_mut().any(|x| mutate_number(x, pick, repl)),
        Value::Object(o) => o.values_mut().any(|x| mutate_number(x, pick, repl)),
        _ => false,
    }
}

#[test]
fn random_mutations_never_panic() {
    let c = corpus_or_skip!();
    let src = std::fs::read(c.join("Box/glTF-Binary/Box.glb")).unwrap();
    // In memory (writing a file per case costs milliseconds); the path only names the asset.
    let p = c.join("Box/glTF-Binary/mutated.glb");
    let mut rng = Xs(0x9E37_79B9_7F4A_7C15);
    let mut outcomes = [0usize; 2];
    // Byte mutations anywhere (header, chunk lengths, JSON text, BIN).
    for _ in 0..3000 {
        let mut b = src.clone();
        for _ in 0..1 + rng.next() % 4 {
            let i = (rng.next() as usize) % b.len();
            b[i] = rng.next() as u8;
        }
        if rng.next() % 8 == 0 {
            b.truncate((rng.next() as usize) % b.len());
        }
        let ok = parse(&p, &b).and_then(|a| import(&a, None)).is_ok();
        outcomes[usize::from(ok)] += 1;
    }
    // Structured mutations: one JSON number replaced by an edge value (parses, then must be checked).
    let jl = u32::from_le_bytes(src[12..16].try_into().unwrap()) as usize;
    let json: Value = serde_json::from_slice(&src[20..20 + jl]).unwrap();
    let bl = u32::from_le_bytes(src[20 + jl..24 + jl].try_into().unwrap()) as usize;
    let bin = &src[28 + jl..28 + jl + bl];
    let edges = [
        json!(0),
        json!(1),
        json!(3),
        json!(-1),
        json!(4294967295u64),
        json!(18446744073709551615u64),
        json!(2147483648u64),
        json!(1.5),
        json!(65535),
        json!(5124),
        json!(1e300),
    ];
    for _ in 0..3000 {
        let mut j = json.clone();
        let mut pick = rng.next() % 64;
        let repl = &edges[(rng.next() as usize) % edges.len()];
        mutate_number(&mut j, &mut pick, repl);
        let g = if rng.next() % 4 == 0 {
            common::glb(&j, &bin[..bin.len() / 2])
        } else {
            common::glb(&j, bin)
        };
        let ok = parse(&p, &g).and_then(|a| import(&a, None)).is_ok();

        outcomes[usize::from(ok)] += 1;
    }
    eprintln!("mutations: {} errors, {} ok", outcomes[0], outcomes[1]);
    assert!(outcomes[0] > 0 && outcomes[1] > 0);
}

#[test]
fn overflowing_world_transform_is_an_error() {
    let dir = common::tempdir();
    let (json, bin) = triangle_asset(
        json!([{"children": [1], "scale": [1e300, 1, 1]}, {"mesh": 0, "scale": [1e300, 1, 1]}]),
        json!([0]),
    );
    expect_err(
        &write_gltf(dir.path(), json, &bin),
        "/nodes/1: the world transform",
    );
}

#[test]
fn json_with_bom_and_nul_padding_is_read() {
    let dir = common::tempdir();
    let (json, bin) = triangle_asset(json!([{"mesh": 0}]), json!([0]));
    let p = write_gltf(dir.path(), json, &bin);
    let mut text = b"\xEF\xBB\xBF".to_vec();
    text.extend(std::fs::read(&p).unwrap());
    text.extend([0, 0, 0]);
    std::fs::write(&p, text).unwrap();
    assert_eq!(
        import(&read(&p).unwrap(), None).unwrap().placements.len(),
        1
    );
}
