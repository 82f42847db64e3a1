//! Instancing: a mesh placed by several nodes shares one baked copy when the
//! placements' transfers are the same — bit-identical (unshadowed transfer under pure
//! translations), or for ray-traced transfers within `BakeOptions::tolerance` of relative RMS
//! shaded radiance — and is duplicated as a whole otherwise.
//!
//! Run: `cargo test --release --test integration instancing:: -- --nocapture` (prints the
//! measured errors).

use crate::common;

use glam::{DVec3, Quat, Vec3};
use serde_json::{json, Value};
use shbake::bake::{BakeOptions, EnvInput};
use shbake::export::{self, Baked};
use shbake::math::sequence::PointSet;
use shbake::math::sh::{self, Basis};
use shbake::pack::{Packing, Storage};
use shbake::scene::{asset, import};
use shbake::transfer::{self, Importance, Transfer, TransferKind, TransferOptions};
use std::path::{Path, PathBuf};

/// A unit cube (flat faces, 24 vertices) placed by one node per entry of `nodes` (each a node
/// object without `mesh`), with `primitives` copies of its primitive in the mesh.
fn write_instanced(path: &Path, nodes: &[Value], primitives: usize) {
    let cube = shbake::samples::cuboid(Vec3::splat(-0.5), Vec3::splat(0.5));
    let pos: Vec<[f32; 3]> = cube.positions.iter().map(|p| p.to_array()).collect();
    let nrm: Vec<[f32; 3]> = cube.normals.iter().map(|n| n.to_array()).collect();
    common::write_mesh_gltf(path, &pos, Some(&nrm), &cube.indices);
    let mut doc: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    let prim = doc["meshes"][0]["primitives"][0].clone();
    doc["meshes"][0]["primitives"] = Value::Array(vec![prim; primitives]);
    doc["nodes"] = Value::Array(
        nodes
            .iter()
            .map(|n| {
                let mut n = n.clone();
                n["mesh"] = 0.into();
                n
            })
            .collect(),
    );
    doc["scenes"][0]["nodes"] = (0..nodes.len()).collect::<Vec<_>>().into();
    std::fs::write(path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
}

fn env() -> EnvInput {
    EnvInput::default_env(64, 32)
}

fn opts(kind: TransferKind, samples: usize) -> BakeOptions {
    BakeOptions {
        transfer: TransferOptions {
            kind,
            bands: 3,
            samples,
            ..TransferOptions::default()
        },
        // The recorded errors are compared with the SH transfer's own (tests/env_lights.rs shares
        // with baked lights).
        lights: shbake::bake::LightOptions {
            choice: shbake::bake::LightChoice::Off,
            ..Default::default()
        },
        ..BakeOptions::default()
    }
}

/// The per-placement transfer of the unshared bake (the same library call `bake` makes).
fn unshared(input: &Path, o: &BakeOptions) -> (shbake::scene::Scene, Transfer) {
    let a = asset::read(input).unwrap();
    let scene = import::import(&a, None).unwrap();
    let t = transfer::bake(&scene, &o.transfer, &|_| {});
    (scene, t)
}

/// Relative RMS of the shaded radiance r(v) = Σ_i L_i g_i(v) between `a` (reference) and `b`,
/// worst over the RGB channels summed (the test's own sum, spec eq. 9).
fn relative_rms(a: &[Vec<f32>], b: &[Vec<f32>], env: &[[f64; 3]], n2: usize) -> f64 {
    let (mut e2, mut r2) = (0.0f64, 0.0f64);
    for (pa, pb) in a.iter().zip(b) {
        for (va, vb) in pa.chunks(n2).zip(pb.chunks(n2)) {
            for c in 0..3 {
                let ra: f64 = env.iter().zip(va).map(|(l, g)| l[c] * f64::from(*g)).sum();
                let rb: f64 = env.iter().zip(vb).map(|(l, g)| l[c] * f64::from(*g)).sum();
                e2 += (ra - rb) * (ra - rb);
                r2 += ra * ra;
            }
        }
    }
    (e2 / r2).sqrt()
}

fn env_coefficients(doc: &common::Doc) -> Vec<[f64; 3]> {
    let root: shbake::extension::Root =
        serde_json::from_value(doc.json["extensions"][shbake::extension::NAME].clone()).unwrap();
    root.environments[0].coefficients.clone()
}

fn node_meshes(doc: &common::Doc) -> Vec<u64> {
    doc.json["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["mesh"].as_u64().unwrap())
        .collect()
}

fn mesh_count(doc: &common::Doc) -> usize {
    doc.json["meshes"].as_array().unwrap().len()
}

/// Bytes per vertex of 3-band f32 "texcoord" packing: 9 coefficients in 5 VEC2 sets.
const TEXCOORD_F32_BYTES_3_BANDS: u64 = 5 * 2 * 4;

#[test]
fn translated_copies_under_unshadowed_share_one_mesh() {
    let d = common::tempdir();
    let input = d.path().join("three.gltf");
    write_instanced(
        &input,
        &[
            json!({}),
            json!({"translation": [3.0, 0.0, 0.0]}),
            json!({"translation": [0.25, -7.0, 5.5]}),
        ],
        1,
    );
    let out = d.path().join("three.baked.gltf");
    let o = opts(TransferKind::Unshadowed, 0);
    let report = shbake::bake::bake(&input, &out, &[env()], &o, &|_, _| {}).unwrap();
    let w = &report.write;
    assert_eq!((w.shared_meshes, w.duplicated_meshes), (2, 0), "{w:?}");
    assert_eq!(w.bytes_saved, 2 * 24 * TEXCOORD_F32_BYTES_3_BANDS);
    assert!(w.shared.iter().all(|s| s.error == 0.0 && s.with_node == 0));
    assert_eq!(w.shared.iter().map(|s| s.node).collect::<Vec<_>>(), [1, 2]);
    common::validate(&out);

    let doc = common::read_doc(&out);
    assert_eq!(mesh_count(&doc), 1);
    assert_eq!(node_meshes(&doc), [0, 0, 0]);
    let (bands, stored) = doc.coefficients(0, 0);
    assert_eq!(bands, 3);
    // The unshared bake gives every placement exactly the stored coefficients...
    let (scene, t) = unshared(&input, &o);
    assert_eq!(t.coeffs.len(), 3);
    for c in &t.coeffs {
        assert_eq!(c, &stored);
    }
    // ...which are the closed form (1/π)·Â_l·y_lm(n) of the (untranslated) normals.
    let basis = Basis::new(3);
    let mut g = vec![0.0; 9];
    let mut worst = 0.0f64;
    for (v, n) in scene.placements[0].normals.iter().enumerate() {
        sh::unshadowed_transfer(&basis, n.as_dvec3(), &mut g);
        for i in 0..9 {
            worst = worst.max((g[i] - f64::from(stored[v * 9 + i])).abs());
        }
    }
    eprintln!("unshadowed shared copy: max |g − closed form| = {worst:.2e}");
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn rotated_copy_is_duplicated() {
    let d = common::tempdir();
    let input = d.path().join("rot.gltf");
    let q = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2 * 0.5);
    write_instanced(
        &input,
        &[
            json!({}),
            json!({"rotation": q.to_array(), "translation": [4.0, 0.0, 0.0]}),
            json!({"translation": [-4.0, 0.0, 0.0]}),
        ],
        1,
    );
    let out = d.path().join("rot.baked.glb");
    let o = opts(TransferKind::Unshadowed, 0);
    let report = shbake::bake::bake(&input, &out, &[env()], &o, &|_, _| {}).unwrap();
    let w = &report.write;
    assert_eq!((w.shared_meshes, w.duplicated_meshes), (1, 1), "{w:?}");
    assert_eq!(w.bytes_saved, 24 * TEXCOORD_F32_BYTES_3_BANDS);
    common::validate(&out);

    let doc = common::read_doc(&out);
    assert_eq!(mesh_count(&doc), 2);
    // The rotated node got the copy; the translated one shares the original.
    assert_eq!(node_meshes(&doc), [0, 1, 0]);
    let basis = Basis::new(3);
    let mut g = vec![0.0; 9];
    let cube = shbake::samples::cuboid(Vec3::splat(-0.5), Vec3::splat(0.5));
    for (mesh, rot) in [(0, Quat::IDENTITY), (1, q)] {
        let (_, stored) = doc.coefficients(mesh, 0);
        for (v, n) in cube.normals.iter().enumerate() {
            let n: DVec3 = (rot * *n).as_dvec3().normalize();
            sh::unshadowed_transfer(&basis, n, &mut g);
            for i in 0..9 {
                assert!(
                    (g[i] - f64::from(stored[v * 9 + i])).abs() < 1e-6,
                    "mesh {mesh} vertex {v} coefficient {i}"
                );
            }
        }
    }
}

/// Writes `transfer` for the placements of `input` with export::write directly.
fn write_direct(
    input: &Path,
    kind: &str,
    transfer: &Transfer,
    tolerance: f64,
    out: &Path,
) -> export::WriteSummary {
    let a = asset::read(input).unwrap();
    let scene = import::import(&a, None).unwrap();
    let baked = Baked {
        placements: &scene.placements,
        transfer,
        kind: match kind {
            "unshadowed" => TransferKind::Unshadowed,
            _ => TransferKind::Shadowed,
        },
        samples: if kind == "unshadowed" { 0 } else { 64 },
        sampler: (kind != "unshadowed").then_some(PointSet::Fibonacci),
        importance: (kind != "unshadowed").then_some(Importance::Cosine),
        seed: (kind != "unshadowed").then_some(1),
        environments: vec![env().project(3).unwrap()],
        default_environment: 0,
        light_slots: Vec::new(),
        packing: Packing::Texcoord,
        engine: shbake::pack::Engine::Any,
        storage: Storage::F32,
        in_place: false,
        tolerance,
    };
    export::write(&a, &baked, out).unwrap()
}

#[test]
fn a_mesh_is_shared_or_duplicated_as_a_whole() {
    let d = common::tempdir();
    let input = d.path().join("two_prims.gltf");
    write_instanced(
        &input,
        &[json!({}), json!({"translation": [10.0, 0.0, 0.0]})],
        2,
    );
    let o = opts(TransferKind::Unshadowed, 0);
    let (scene, t) = unshared(&input, &o);
    let order: Vec<(usize, usize)> = scene
        .placements
        .iter()
        .map(|p| (p.node, p.primitive))
        .collect();
    let of = |node, prim| order.iter().position(|&x| x == (node, prim)).unwrap();

    // Identical transfers: one mesh, both nodes on it.
    let out = d.path().join("same.gltf");
    let s = write_direct(&input, "unshadowed", &t, 0.01, &out);
    assert_eq!((s.shared_meshes, s.duplicated_meshes), (1, 0));
    assert_eq!(s.bytes_saved, 2 * 24 * TEXCOORD_F32_BYTES_3_BANDS);
    let doc = common::read_doc(&out);
    assert_eq!((mesh_count(&doc), node_meshes(&doc)), (1, vec![0, 0]));
    common::validate(&out);

    // Node 1's primitive 1 differs by one ulp-scale change: unshadowed transfer is exact, so
    // any difference duplicates, and the whole mesh (both primitives) is copied.
    let mut t1 = t.clone();
    let k = of(1, 1);
    t1.coeffs[k][0] = f32::from_bits(t1.coeffs[k][0].to_bits() + 1);
    let out = d.path().join("differs.gltf");
    let s = write_direct(&input, "unshadowed", &t1, 0.01, &out);
    assert_eq!((s.shared_meshes, s.duplicated_meshes), (0, 1));
    let doc = common::read_doc(&out);
    assert_eq!((mesh_count(&doc), node_meshes(&doc)), (2, vec![0, 1]));
    for prim in 0..2 {
        assert_eq!(doc.coefficients(0, prim).1, t1.coeffs[of(0, prim)]);
        assert_eq!(doc.coefficients(1, prim).1, t1.coeffs[of(1, prim)]);
    }
    common::validate(&out);

    // A ray-traced transfer shares within the tolerance, recording the measured difference:
    // scale node 1's primitive 1 by (1 + δ); the shaded radiance of that primitive then differs
    // by δ, and over the whole mesh (two equal primitives) by δ/√2.
    let delta = 0.004f32;
    let mut t2 = t.clone();
    for g in &mut t2.coeffs[k] {
        *g *= 1.0 + delta;
    }
    let out = d.path().join("near.gltf");
    let s = write_direct(&input, "shadowed", &t2, 0.01, &out);
    assert_eq!((s.shared_meshes, s.duplicated_meshes), (1, 0));
    let e = s.shared[0].error;
    let expect = f64::from(delta) / 2f64.sqrt();
    eprintln!("scaled primitive: recorded error {e:.6}, expected δ/√2 = {expect:.6}");
    assert!((e - expect).abs() < 1e-4 * expect, "{e} vs {expect}");
    let doc = common::read_doc(&out);
    assert_eq!(mesh_count(&doc), 1);
    // The stored data are the first node's.
    assert_eq!(doc.coefficients(0, 1).1, t2.coeffs[of(0, 1)]);
    common::validate(&out);
    // ...and not with a tolerance below the difference.
    let out = d.path().join("strict.gltf");
    let s = write_direct(&input, "shadowed", &t2, 0.5 * expect, &out);
    assert_eq!((s.shared_meshes, s.duplicated_meshes), (0, 1));
}

/// Cube at the origin and a copy translated by `offset`, shadowed transfer.
fn shadowed_pair(dir: &Path, name: &str, offset: [f64; 3]) -> (PathBuf, BakeOptions) {
    let input = dir.join(format!("{name}.gltf"));
    write_instanced(&input, &[json!({}), json!({ "translation": offset })], 1);
    (input, opts(TransferKind::Shadowed, 128))
}

#[test]
fn far_apart_shadowed_copies_share_within_tolerance() {
    let d = common::tempdir();
    let (input, o) = shadowed_pair(d.path(), "far", [60.0, 0.0, 0.0]);
    let out = d.path().join("far.baked.gltf");
    let report = shbake::bake::bake(&input, &out, &[env()], &o, &|_, _| {}).unwrap();
    let w = &report.write;
    assert_eq!((w.shared_meshes, w.duplicated_meshes), (1, 0), "{w:?}");
    common::validate(&out);
    let doc = common::read_doc(&out);
    assert_eq!((mesh_count(&doc), node_meshes(&doc)), (1, vec![0, 0]));

    // The recorded error is the measured difference of the two unshared transfers.
    let (_, t) = unshared(&input, &o);
    assert!(t.rays > 0, "the copies see each other: rays are traced");
    assert_eq!(doc.coefficients(0, 0).1, t.coeffs[0]);
    let measured = relative_rms(&t.coeffs[..1], &t.coeffs[1..], &env_coefficients(&doc), 9);
    let e = w.shared[0].error;
    eprintln!("far-apart shadowed copies: recorded {e:.3e}, measured {measured:.3e}");
    assert!(e > 0.0, "the two copies' transfers are not bit-identical");
    assert!(e <= o.tolerance);
    assert!((e - measured).abs() <= 1e-6 * measured, "{e} vs {measured}");
}

#[test]
fn a_copy_that_shadows_the_other_is_duplicated() {
    let d = common::tempdir();
    let (input, o) = shadowed_pair(d.path(), "stack", [0.0, 1.25, 0.0]);
    let out = d.path().join("stack.baked.gltf");
    let report = shbake::bake::bake(&input, &out, &[env()], &o, &|_, _| {}).unwrap();
    let w = &report.write;
    assert_eq!((w.shared_meshes, w.duplicated_meshes), (0, 1), "{w:?}");
    assert_eq!(w.bytes_saved, 0);
    common::validate(&out);
    let doc = common::read_doc(&out);
    assert_eq!((mesh_count(&doc), node_meshes(&doc)), (2, vec![0, 1]));
    let (_, t) = unshared(&input, &o);
    assert_eq!(doc.coefficients(0, 0).1, t.coeffs[0]);
    assert_eq!(doc.coefficients(1, 0).1, t.coeffs[1]);
    let measured = relative_rms(&t.coeffs[..1], &t.coeffs[1..], &env_coefficients(&doc), 9);
    eprintln!("stacked shadowed copies: difference {measured:.3e}");
    assert!(measured > o.tolerance);
}

#[test]
fn instanced_output_is_byte_identical_at_1_and_2_threads() {
    let d = common::tempdir();
    let (input, _) = shadowed_pair(d.path(), "far", [60.0, 0.0, 0.0]);
    let mut outputs = Vec::new();
    for threads in ["1", "2"] {
        let out = d.path().join(format!("t{threads}.glb"));
        let args = [
            "bake",
            input.to_str().unwrap(),
            "--transfer",
            "shadowed",
            "--samples",
            "128",
            "--threads",
            threads,
            "-o",
            out.to_str().unwrap(),
        ];
        let run = common::shbake(&args);
        assert_eq!(run.code, 0, "{}", run.stderr);
        assert!(run.stdout.contains("share") || run.stderr.contains("share"));
        outputs.push(std::fs::read(&out).unwrap());
    }
    assert!(
        outputs[0] == outputs[1],
        "outputs differ between 1 and 2 threads"
    );
    let doc = common::read_doc(&d.path().join("t1.glb"));
    assert_eq!(mesh_count(&doc), 1);
}
