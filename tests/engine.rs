//! `bake --engine`: each engine bakes the packing it loads, says once per bake when the asset
//! does not fit it, and is recorded in `--report` and the summary (not in the asset).
//!
//! Run: `cargo test --release --test integration engine::`.

use crate::common::{assert_fails, glb, list, read_doc, shbake, tempdir};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

fn scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/scene.gltf")
}

/// What one bake wrote and said.
struct Baked {
    /// Per baked primitive: (packing, attribute names) of its extension object.
    layouts: Vec<(String, Vec<String>)>,
    /// The `--report` JSON.
    report: Value,
    stderr: String,
}

impl Baked {
    /// The stderr lines that are warnings.
    fn warnings(&self) -> Vec<&str> {
        self.stderr
            .lines()
            .filter(|l| l.starts_with("warning:"))
            .collect()
    }
}

/// Bakes `input` with `extra` options into `dir`, with a report; asserts success.
fn bake(dir: &Path, input: &Path, extra: &[&str]) -> Baked {
    let out = dir.join("out.glb");
    let report = dir.join("report.json");
    let mut args: Vec<String> = vec!["bake".into(), input.display().to_string()];
    args.extend(["-o", &out.display().to_string(), "--report"].map(String::from));
    args.push(report.display().to_string());
    args.extend(extra.iter().map(|s| s.to_string()));
    let run = shbake(&args);
    assert_eq!(run.code, 0, "shbake {args:?}: {}", run.stderr);
    let doc = read_doc(&out);
    let layouts = doc
        .baked_primitives()
        .into_iter()
        .map(|(m, p)| {
            let ext = &doc.prim(m, p)["extensions"]["EXT_sh_radiance_transfer"];
            let names = ext["attributes"]
                .as_array()
                .unwrap()
                .iter()
                .map(|a| a.as_str().unwrap().to_string())
                .collect();
            (ext["packing"].as_str().unwrap().to_string(), names)
        })
        .collect();
    let report = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    Baked {
        layouts,
        report,
        stderr: run.stderr,
    }
}

/// Every engine value on the sample scene (four primitives without own UV sets, 3 bands):
/// Bevy gets `_SH_TRANSFER_0..2`, every other engine `TEXCOORD_0..4`; the report and the
/// summary name the engine and packing; only `any` warns about stock loaders' TEXCOORD limits
/// (three.js's stock loader keeps 0..3), and three.js and Babylon.js never do.
#[test]
fn each_engine_bakes_the_packing_it_loads() {
    let d = tempdir();
    let texcoord: Vec<String> = (0..5).map(|k| format!("TEXCOORD_{k}")).collect();
    let custom: Vec<String> = (0..3).map(|k| format!("_SH_TRANSFER_{k}")).collect();
    for (engine, packing, names) in [
        ("three", "texcoord", &texcoord),
        ("babylon", "texcoord", &texcoord),
        ("bevy", "custom", &custom),
        ("godot", "texcoord", &texcoord),
        ("gltfast", "texcoord", &texcoord),
        ("any", "texcoord", &texcoord),
    ] {
        let b = bake(
            d.path(),
            &scene(),
            &["--engine", engine, "--transfer", "unshadowed"],
        );
        assert_eq!(b.layouts.len(), 4, "{engine}");
        for (p, n) in &b.layouts {
            assert_eq!((p.as_str(), n), (packing, names), "--engine {engine}");
        }
        assert_eq!(b.report["engine"], engine);
        assert_eq!(b.report["packing"], packing);
        let first = b.stderr.lines().next().unwrap_or("");
        assert!(
            first.contains(&format!(
                "(engine {engine}, {packing} packing): 4 primitive"
            )),
            "{first}"
        );
        let w = b.warnings();
        if engine == "any" {
            assert_eq!(w.len(), 1, "{}", b.stderr);
            assert!(w[0].contains("up to TEXCOORD_4") && w[0].contains("three.js (TEXCOORD_0..3)"));
        } else {
            // 5 sets fit TEXCOORD_0..7; three.js and Babylon.js read every set.
            assert!(w.is_empty(), "--engine {engine}: {}", b.stderr);
        }
        assert_eq!(b.report["warnings"].as_array().unwrap().len(), w.len());
    }
    // No --engine is --engine any.
    let b = bake(d.path(), &scene(), &["--transfer", "unshadowed"]);
    assert_eq!(b.report["engine"], "any");
    assert_eq!(b.layouts[0], ("texcoord".to_string(), texcoord.clone()));
}

/// 3-band RGB interreflected transfer takes 14 TEXCOORD sets: past Godot's and glTFast's
/// TEXCOORD_0..7. The bake says so once, naming the four primitives and what would fit;
/// three.js and Babylon.js read every set and say nothing about TEXCOORD sets.
#[test]
fn over_the_limit_warns_once_per_bake_naming_the_primitives() {
    let d = tempdir();
    let rgb = [
        "--transfer",
        "interreflected",
        "--samples",
        "16",
        "--bounces",
        "1",
    ];
    for engine in ["godot", "gltfast"] {
        let b = bake(
            d.path(),
            &scene(),
            &[&["--engine", engine][..], &rgb].concat(),
        );
        assert!(b.layouts.iter().all(|(_, n)| n.len() == 14), "RGB transfer");
        let w = b.warnings();
        assert_eq!(w.len(), 1, "--engine {engine}: {}", b.stderr);
        for needle in [
            "warning: 4 primitives (mesh 0 primitive 0 (node 0), mesh 1 primitive 0 (node 1), \
             mesh 2 primitive 0 (node 2) and 1 more): ",
            &format!("--engine {engine}: "),
            "loads TEXCOORD_0..7 only",
            "3-band RGB transfer takes 14 sets after 0 own sets, up to TEXCOORD_13",
            "--bands 2 (6 sets)",
            "one-channel transfer at 3 bands (5 sets",
        ] {
            assert!(w[0].contains(needle), "lacks {needle:?}: {}", w[0]);
        }
        assert!(
            !w[0].contains("--pack custom"),
            "{engine} loads no _ attributes"
        );
        assert_eq!(b.report["warnings"].as_array().unwrap().len(), 1);
    }
    for engine in ["three", "babylon"] {
        let b = bake(
            d.path(),
            &scene(),
            &[&["--engine", engine][..], &rgb].concat(),
        );
        assert!(b.warnings().is_empty(), "--engine {engine}: {}", b.stderr);
    }
}

/// One triangle with `own` TEXCOORD sets of its own, as a .glb in `dir`.
fn triangle_with_uv_sets(dir: &Path, own: usize) -> PathBuf {
    let mut bin = Vec::new();
    for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        bin.extend_from_slice(&v.to_le_bytes());
    }
    for _ in 0..3 {
        for v in [0.0f32, 0.0, 1.0] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    for v in [0.0f32, 0.0, 1.0, 0.0, 0.0, 1.0] {
        bin.extend_from_slice(&v.to_le_bytes());
    }
    let mut attributes = json!({"POSITION": 0, "NORMAL": 1});
    for k in 0..own {
        attributes[format!("TEXCOORD_{k}")] = json!(2);
    }
    let doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": attributes}]}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36, "target": 34962},
            {"buffer": 0, "byteOffset": 36, "byteLength": 36, "target": 34962},
            {"buffer": 0, "byteOffset": 72, "byteLength": 24, "target": 34962}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC2"}
        ]
    });
    let path = dir.join(format!("uv{own}.glb"));
    std::fs::write(&path, glb(&doc, &bin)).unwrap();
    path
}

/// The limit counts the primitive's own sets: 3 bands (5 sets) fit glTFast after 3 own sets
/// (TEXCOORD_3..7), not after 4 (TEXCOORD_4..8), where 2 bands (2 sets) are what fits.
#[test]
fn the_limit_counts_the_primitives_own_uv_sets() {
    let d = tempdir();
    let args = ["--engine", "gltfast", "--transfer", "unshadowed"];
    let b = bake(d.path(), &triangle_with_uv_sets(d.path(), 3), &args);
    assert_eq!(
        b.layouts[0].1.last().map(String::as_str),
        Some("TEXCOORD_7")
    );
    assert!(b.warnings().is_empty(), "{}", b.stderr);
    let b = bake(d.path(), &triangle_with_uv_sets(d.path(), 4), &args);
    let w = b.warnings();
    assert_eq!(w.len(), 1, "{}", b.stderr);
    assert!(
        w[0].starts_with("warning: mesh 0 primitive 0 (node 0): --engine gltfast: Unity glTFast")
            && w[0].contains("3-band transfer takes 5 sets after 4 own sets, up to TEXCOORD_8")
            && w[0].ends_with("fits: --bands 2 (2 sets)"),
        "{}",
        w[0]
    );
    // Bevy's stock loader keeps TEXCOORD_0..1: with a forced texcoord packing, custom fits.
    let b = bake(
        d.path(),
        &triangle_with_uv_sets(d.path(), 1),
        &[
            "--engine",
            "bevy",
            "--pack",
            "texcoord",
            "--transfer",
            "unshadowed",
        ],
    );
    let w = b.warnings();
    assert_eq!(w.len(), 1, "{}", b.stderr);
    assert!(
        w[0].contains("--engine bevy: Bevy's stock GltfPlugin loads TEXCOORD_0..1 only")
            && w[0].contains("takes 5 sets after 1 own set, up to TEXCOORD_5")
            && w[0].ends_with("fits: --bands 1 (1 set), or --pack custom (3 attributes)"),
        "{}",
        w[0]
    );
}

/// An explicit `--pack` wins over the engine's packing; one the engine drops entirely is
/// baked as asked and warned about once.
#[test]
fn an_explicit_pack_overrides_the_engine_with_a_warning_when_it_does_not_load() {
    let d = tempdir();
    let b = bake(
        d.path(),
        &scene(),
        &[
            "--engine",
            "godot",
            "--pack",
            "custom",
            "--transfer",
            "unshadowed",
        ],
    );
    assert!(b.layouts.iter().all(|(p, _)| p == "custom"));
    assert_eq!(b.report["packing"], "custom");
    let w = b.warnings();
    assert_eq!(w.len(), 1, "{}", b.stderr);
    assert!(
        w[0].starts_with("warning: 4 primitives (")
            && w[0].contains("--engine godot: Godot 4's glTF importer loads no _SH_TRANSFER_k")
            && w[0].contains("--pack texcoord (the --engine godot default)"),
        "{}",
        w[0]
    );
    // Three.js loads both packings: no warning.
    let b = bake(
        d.path(),
        &scene(),
        &[
            "--engine",
            "three",
            "--pack",
            "custom",
            "--transfer",
            "unshadowed",
        ],
    );
    assert!(b.layouts.iter().all(|(p, _)| p == "custom"));
    assert!(b.warnings().is_empty(), "{}", b.stderr);
}

#[test]
fn an_unknown_engine_is_a_usage_error() {
    let d = tempdir();
    let out = d.path().join("o.glb");
    let args: Vec<String> = ["bake", &scene().display().to_string(), "-o"]
        .into_iter()
        .map(String::from)
        .chain([
            out.display().to_string(),
            "--engine".into(),
            "unreal".into(),
        ])
        .collect();
    let run = shbake(&args);
    assert_fails(&run, &args, 2, &["unreal", "--engine"]);
    assert!(list(d.path()).is_empty(), "{:?}", list(d.path()));
}
