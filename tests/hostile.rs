//! An output is never worse than its input: hostile inputs written here (faults in parts a bake
//! reads, faults in parts it does not, empty documents, a BOM) are either refused (exit 3, the
//! message naming the file and the JSON pointer, nothing written) or baked with the faulty part
//! passed through, and then the Khronos glTF-Validator finds at most as many errors in the
//! output as in the input. Which rule applies to which fault is pinned per case and stated in
//! the README ("Faults in the input").
//!
//! Run: `cargo test --release --test integration hostile:: -- --nocapture` (prints the table of
//! input and output error counts).

use crate::common::{self, glb, shbake, tempdir, triangle_parts};
use serde_json::{json, Value};
use std::path::Path;

/// A second mesh that no node places, with its own accessors (3 and 4) and views (3 and 4).
fn with_unplaced_mesh(json: &mut Value) {
    json["meshes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"primitives": [{"attributes": {"POSITION": 3}, "indices": 4}]}));
    let views = json["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": 0, "byteOffset": 0, "byteLength": 36, "target": 34962}));
    views.push(json!({"buffer": 0, "byteOffset": 72, "byteLength": 6, "target": 34963}));
    let acc = json["accessors"].as_array_mut().unwrap();
    acc.push(
        json!({"bufferView": 3, "componentType": 5126, "count": 3, "type": "VEC3",
                    "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]}),
    );
    acc.push(json!({"bufferView": 4, "componentType": 5123, "count": 3, "type": "SCALAR"}));
}

/// What shbake must do with a case.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rule {
    /// Bake; the faulty part passes through untouched.
    PassThrough,
    /// Exit 3, the message naming this JSON pointer.
    Refuse(&'static str),
}

struct Case {
    name: &'static str,
    /// File bytes and extension (`glb` or `gltf`).
    bytes: Vec<u8>,
    ext: &'static str,
    rule: Rule,
}

fn glb_case(name: &'static str, rule: Rule, edit: impl FnOnce(&mut Value, &mut Vec<u8>)) -> Case {
    let (mut json, mut bin) = triangle_parts();
    edit(&mut json, &mut bin);
    Case {
        name,
        bytes: glb(&json, &bin),
        ext: "glb",
        rule,
    }
}

fn cases() -> Vec<Case> {
    use Rule::*;
    let mut v = vec![
        Case {
            name: "empty document",
            bytes: br#"{"asset":{"version":"2.0"}}"#.to_vec(),
            ext: "gltf",
            rule: Refuse("/scenes"),
        },
        Case {
            name: "empty scene",
            bytes: br#"{"asset":{"version":"2.0"},"scenes":[{}],"scene":0}"#.to_vec(),
            ext: "gltf",
            rule: Refuse("/scenes/0"),
        },
        glb_case("empty arrays", PassThrough, |j, _| {
            for k in [
                "images",
                "textures",
                "materials",
                "samplers",
                "skins",
                "cameras",
            ] {
                j[k] = json!([]);
            }
        }),
        glb_case(
            "unplaced mesh, accessor past its view",
            PassThrough,
            |j, _| {
                with_unplaced_mesh(j);
                j["accessors"][3]["count"] = json!(30);
            },
        ),
        glb_case("unplaced mesh, index out of range", PassThrough, |j, b| {
            with_unplaced_mesh(j);
            j["bufferViews"][4]["byteOffset"] = json!(b.len());
            for i in [0u16, 1, 7, 0] {
                b.extend_from_slice(&i.to_le_bytes());
            }
            j["buffers"][0]["byteLength"] = json!(b.len());
        }),
        glb_case(
            "unplaced mesh, view past its buffer",
            PassThrough,
            |j, _| {
                with_unplaced_mesh(j);
                j["bufferViews"][3]["byteLength"] = json!(4000);
                j["accessors"][3]["count"] = json!(300);
            },
        ),
        glb_case(
            "unplaced mesh, unsorted sparse indices",
            PassThrough,
            |j, b| {
                with_unplaced_mesh(j);
                let at = b.len();
                for i in [2u16, 1] {
                    b.extend_from_slice(&i.to_le_bytes());
                }
                for c in [5.0f32; 6] {
                    b.extend_from_slice(&c.to_le_bytes());
                }
                j["buffers"][0]["byteLength"] = json!(b.len());
                let views = j["bufferViews"].as_array_mut().unwrap();
                views.push(json!({"buffer": 0, "byteOffset": at, "byteLength": 4}));
                views.push(json!({"buffer": 0, "byteOffset": at + 4, "byteLength": 24}));
                j["accessors"][3]["sparse"] = json!({"count": 2,
                "indices": {"bufferView": 5, "componentType": 5123},
                "values": {"bufferView": 6}});
            },
        ),
        glb_case(
            "unused texture with a dangling image",
            PassThrough,
            |j, _| {
                j["textures"] = json!([{"source": 5}]);
            },
        ),
        glb_case("wrong POSITION bounds", PassThrough, |j, _| {
            j["accessors"][0]["max"] = json!([9.0, 9.0, 9.0]);
        }),
        glb_case("duplicate extensionsUsed", PassThrough, |j, _| {
            j["extensionsUsed"] = json!(["KHR_materials_unlit", "KHR_materials_unlit"]);
        }),
        glb_case(
            "placed POSITION past its view",
            Refuse("/accessors/0"),
            |j, _| {
                j["accessors"][0]["count"] = json!(30);
            },
        ),
        glb_case(
            "placed index out of range",
            Refuse("/meshes/0/primitives/0/indices"),
            |_, b| {
                b.truncate(72);
                for i in [0u16, 1, 9, 0] {
                    b.extend_from_slice(&i.to_le_bytes());
                }
            },
        ),
        glb_case(
            "node with matrix and translation",
            Refuse("/nodes/0"),
            |j, _| {
                j["nodes"][0]["matrix"] = json!([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
                j["nodes"][0]["translation"] = json!([1, 0, 0]);
            },
        ),
        glb_case(
            "scene root that is a child",
            Refuse("/scenes/0/nodes/1"),
            |j, _| {
                j["nodes"] = json!([{"mesh": 0, "children": [1]}, {"mesh": 0}]);
                j["scenes"][0]["nodes"] = json!([0, 1]);
            },
        ),
    ];
    // A UTF-8 BOM before the JSON (the glTF spec forbids it; some exporters write it).
    let (json, bin) = triangle_parts();
    let mut bytes = b"\xEF\xBB\xBF".to_vec();
    let mut json = json;
    use base64::Engine as _;
    json["buffers"][0]["uri"] = json!(format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    ));
    bytes.extend(serde_json::to_vec(&json).unwrap());
    v.push(Case {
        name: "BOM before the JSON",
        bytes,
        ext: "gltf",
        rule: Rule::PassThrough,
    });
    v
}

fn errors(path: &Path) -> Option<(u64, Vec<String>)> {
    let report = common::validator_report(path)?;
    let n = report["issues"]["numErrors"].as_u64().unwrap_or(u64::MAX);
    let codes = common::messages(&report, 0)
        .into_iter()
        .map(|(c, _)| c)
        .collect();
    Some((n, codes))
}

#[test]
fn no_output_has_more_validator_errors_than_its_input() {
    let d = tempdir();
    let mut table = Vec::new();
    for (k, case) in cases().into_iter().enumerate() {
        let input = d.path().join(format!("in{k}.{}", case.ext));
        std::fs::write(&input, &case.bytes).unwrap();
        let out = d.path().join(format!("out{k}.glb"));
        let args = [
            "bake".to_string(),
            input.display().to_string(),
            "-o".into(),
            out.display().to_string(),
            "--samples".into(),
            "8".into(),
        ];
        let run = shbake(&args);
        match case.rule {
            Rule::Refuse(ptr) => {
                common::assert_fails(&run, &args, 3, &[&format!("in{k}.{}", case.ext), ptr]);
                assert!(!out.exists(), "{}: output written", case.name);
                table.push(format!("{:<42} refused at {ptr}", case.name));
            }
            Rule::PassThrough => {
                assert_eq!(run.code, 0, "{}: {}", case.name, run.stderr);
                let Some((before, codes_in)) = errors(&input) else {
                    return;
                };
                let (after, codes_out) = errors(&out).unwrap();
                table.push(format!(
                    "{:<42} baked; validator errors {before} → {after} {codes_in:?} → {codes_out:?}",
                    case.name
                ));
                assert!(
                    after <= before,
                    "{}: {after} validator errors in the output, {before} in the input:\n\
                     in {codes_in:?}\nout {codes_out:?}",
                    case.name
                );
            }
        }
    }
    println!("{}", table.join("\n"));
}
