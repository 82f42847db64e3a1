//! Writes the conformance test vectors of EXT_sh_radiance_transfer:
//! `spec/EXT_sh_radiance_transfer/test-vectors/tetrahedron.gltf` (a tiny input asset with a
//! data-URI buffer) and `spec/EXT_sh_radiance_transfer/test-vectors.json` (environment, exact
//! unshadowed transfer per vertex, spec eq. 6, and vertex radiance Σ L_i g_i, spec eq. 9).
//!
//! Run: `cargo run --example gen_test_vectors`. `tests/spec_vectors.rs` recomputes both files'
//! numbers from the library, so they cannot drift silently.

use base64::Engine as _;
use glam::DVec3;
use serde_json::{json, Value};
use shbake::math::sh::{unshadowed_transfer, Basis};
use std::path::PathBuf;

const BANDS: usize = 3;

/// A deliberately asymmetric 3-band RGB environment: every coefficient non-zero, channels differ,
/// brighter above (+Y) than below, so every basis function and every channel matters.
const ENVIRONMENT: [[f64; 3]; 9] = [
    [1.20, 1.05, 0.90],
    [0.35, -0.10, 0.22],
    [0.80, 0.70, 0.95],
    [-0.25, 0.15, 0.05],
    [0.12, -0.08, 0.03],
    [-0.06, 0.09, -0.11],
    [0.18, 0.07, -0.04],
    [0.065, -0.13, 0.08],
    [-0.09, 0.02, 0.14],
];

/// An irregular tetrahedron, so the smooth vertex normals are generic directions (a regular one
/// would make e.g. y_2^0 = 0.315392·(3Y² − 1) vanish at every vertex).
const POSITIONS: [[f32; 3]; 4] = [
    [0.9, 0.1, 0.2],
    [-0.4, 0.8, -0.3],
    [-0.3, -0.6, 0.7],
    [0.2, -0.5, -0.9],
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("spec/EXT_sh_radiance_transfer");
    let p: Vec<DVec3> = POSITIONS
        .iter()
        .map(|v| DVec3::new(v[0].into(), v[1].into(), v[2].into()))
        .collect();
    let centroid = p.iter().copied().sum::<DVec3>() / p.len() as f64;

    // Smooth normals: from the centroid through the vertex, stored as f32 like any glTF NORMAL.
    let normals: Vec<[f32; 3]> = p
        .iter()
        .map(|&v| {
            let n = (v - centroid).normalize();
            [n.x as f32, n.y as f32, n.z as f32]
        })
        .collect();

    // Faces wound counter-clockwise seen from outside (glTF front faces).
    let mut indices: Vec<u16> = Vec::new();
    for (a, b, c, d) in [(0, 1, 2, 3), (0, 1, 3, 2), (0, 2, 3, 1), (1, 2, 3, 0)] {
        let outward = (p[b] - p[a]).cross(p[c] - p[a]).dot(p[a] - p[d]) > 0.0;
        let tri = if outward { [a, b, c] } else { [a, c, b] };
        indices.extend(tri.iter().map(|&i| i as u16));
    }

    let mut bytes: Vec<u8> = Vec::new();
    for v in POSITIONS.iter().chain(normals.iter()) {
        for c in v {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in &indices {
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    let (mut min, mut max) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for v in &POSITIONS {
        for k in 0..3 {
            min[k] = min[k].min(v[k]);
            max[k] = max[k].max(v[k]);
        }
    }
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bytes)
    );
    let gltf = json!({
        "asset": {"version": "2.0", "generator": "shbake examples/gen_test_vectors.rs"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "tetrahedron"}],
        "meshes": [{"name": "tetrahedron", "primitives": [{
            "attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "material": 0, "mode": 4
        }]}],
        "materials": [{"name": "white", "pbrMetallicRoughness": {
            "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0
        }}],
        "buffers": [{"byteLength": bytes.len(), "uri": uri}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48, "target": 34962},
            {"buffer": 0, "byteOffset": 48, "byteLength": 48, "target": 34962},
            {"buffer": 0, "byteOffset": 96, "byteLength": 2 * indices.len(), "target": 34963}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": min.map(f64::from), "max": max.map(f64::from)},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5123, "count": indices.len(), "type": "SCALAR"}
        ]
    });

    let basis = Basis::new(BANDS);
    let mut g = vec![0.0; basis.len()];
    let vertices: Vec<Value> = POSITIONS
        .iter()
        .zip(&normals)
        .map(|(pos, n)| {
            let nd = DVec3::new(n[0].into(), n[1].into(), n[2].into()).normalize();
            unshadowed_transfer(&basis, nd, &mut g);
            let radiance: Vec<f64> = (0..3)
                .map(|ch| ENVIRONMENT.iter().zip(&g).map(|(l, gi)| l[ch] * gi).sum())
                .collect();
            json!({
                "position": pos.map(f64::from),
                "normal": n.map(f64::from),
                "transfer": g,
                "radiance": radiance,
            })
        })
        .collect();
    let vectors = json!({
        "asset": "test-vectors/tetrahedron.gltf",
        "bands": BANDS,
        "environment": ENVIRONMENT,
        "vertices": vertices,
    });

    std::fs::create_dir_all(root.join("test-vectors"))?;
    let gltf_path = root.join("test-vectors/tetrahedron.gltf");
    std::fs::write(&gltf_path, to_json(&gltf))?;
    let vec_path = root.join("test-vectors.json");
    std::fs::write(&vec_path, to_json(&vectors))?;
    println!("wrote {} and {}", gltf_path.display(), vec_path.display());
    Ok(())
}

/// Pretty JSON with arrays of scalars kept on one line (readable vectors, small diffs).
fn to_json(v: &Value) -> String {
    fn scalar(v: &Value) -> bool {
        !matches!(v, Value::Array(_) | Value::Object(_))
    }
    fn write(v: &Value, indent: usize, out: &mut String) {
        let pad = |n: usize| "  ".repeat(n);
        match v {
            Value::Array(items) if items.iter().all(scalar) => {
                let parts: Vec<String> = items.iter().map(Value::to_string).collect();
                out.push('[');
                out.push_str(&parts.join(", "));
                out.push(']');
            }
            Value::Array(items) => {
                out.push_str("[\n");
                for (k, item) in items.iter().enumerate() {
                    out.push_str(&pad(indent + 1));
                    write(item, indent + 1, out);
                    out.push_str(if k + 1 < items.len() { ",\n" } else { "\n" });
                }
                out.push_str(&pad(indent));
                out.push(']');
            }
            Value::Object(map) => {
                out.push_str("{\n");
                for (k, (key, item)) in map.iter().enumerate() {
                    out.push_str(&pad(indent + 1));
                    out.push_str(&Value::String(key.clone()).to_string());
                    out.push_str(": ");
                    write(item, indent + 1, out);
                    out.push_str(if k + 1 < map.len() { ",\n" } else { "\n" });
                }
                out.push_str(&pad(indent));
                out.push('}');
            }
            _ => out.push_str(&v.to_string()),
        }
    }
    let mut out = String::new();
    write(v, 0, &mut out);
    out.push('\n');
    out
}
