//! Project-authored sample assets for samples/: generated meshes (a subdivided ground plane, a sphere
//! resting on it, a box and a torus) written as a plain glTF 2.0 file (.gltf + .bin), so the README's
//! main job runs on something the project made itself. Meshes are built by pure functions; only
//! [`write_sample_scene`] touches the file system.

use crate::error::{Error, Result};
use crate::fsutil::write_bytes_atomically;
use glam::{DVec3, Vec3};
use std::f32::consts::PI;
use std::path::Path;

/// An indexed triangle mesh with per-vertex normals.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshData {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub indices: Vec<u32>,
}

/// A `segments`×`segments` grid of quads spanning [−half, half]² in XZ at height 0, facing +Y.
#[must_use]
pub fn plane(half: f32, segments: u32) -> MeshData {
    let n = segments + 1;
    let mut m = MeshData::default();
    for j in 0..n {
        for i in 0..n {
            let x = -half + 2.0 * half * i as f32 / segments as f32;
            let z = -half + 2.0 * half * j as f32 / segments as f32;
            m.positions.push(Vec3::new(x, 0.0, z));
            m.normals.push(Vec3::Y);
        }
    }
    for j in 0..segments {
        for i in 0..segments {
            let a = j * n + i;
            let (b, c, d) = (a + 1, a + n, a + n + 1);
            // Counter-clockwise seen from +Y.
            m.indices.extend_from_slice(&[a, c, b, b, c, d]);
        }
    }
    m
}

/// A UV sphere of `radius` around `center` with `rings` latitude bands and `2·rings` longitudes.
#[must_use]
pub fn sphere(center: Vec3, radius: f32, rings: u32) -> MeshData {
    let sectors = 2 * rings;
    let mut m = MeshData::default();
    for r in 0..=rings {
        let theta = PI * r as f32 / rings as f32;
        for s in 0..=sectors {
            let phi = 2.0 * PI * s as f32 / sectors as f32;
            let n = Vec3::new(
                theta.sin() * phi.sin(),
                theta.cos(),
                theta.sin() * phi.cos(),
            );
            m.positions.push(center + radius * n);
            m.normals.push(n);
        }
    }
    let w = sectors + 1;
    for r in 0..rings {
        for s in 0..sectors {
            let a = r * w + s;
            let (b, c, d) = (a + 1, a + w, a + w + 1);
            if r > 0 {
                m.indices.extend_from_slice(&[a, c, b]);
            }
            if r + 1 < rings {
                m.indices.extend_from_slice(&[b, c, d]);
            }
        }
    }
    m
}

/// An axis-aligned box from `min` to `max` with flat faces (4 vertices per face).
#[must_use]
pub fn cuboid(min: Vec3, max: Vec3) -> MeshData {
    let mut m = MeshData::default();
    let c = (min + max) * 0.5;
    let h = (max - min) * 0.5;
    for axis in 0..3 {
        for sign in [1.0f32, -1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            let u = Vec3::from_array({
                let mut a = [0.0; 3];
                a[(axis + 1) % 3] = 1.0;
                a
            });
            let v = n.cross(u);
            let base = m.positions.len() as u32;
            for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let p = c + (n + u * su + v * sv) * h;
                m.positions.push(p);
                m.normals.push(n);
            }
            m.indices
                .extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
        }
    }
    m
}

/// A torus around +Y through `center`, with major radius `big_r`, tube radius `small_r`.
#[must_use]
pub fn torus(center: Vec3, big_r: f32, small_r: f32, major: u32, minor: u32) -> MeshData {
    let mut m = MeshData::default();
    for i in 0..=major {
        let u = 2.0 * PI * i as f32 / major as f32;
        let ring = Vec3::new(u.cos(), 0.0, -u.sin());
        for j in 0..=minor {
            let v = 2.0 * PI * j as f32 / minor as f32;
            let n = ring * v.cos() + Vec3::Y * v.sin();
            m.positions.push(center + ring * big_r + n * small_r);
            m.normals.push(n);
        }
    }
    let w = minor + 1;
    for i in 0..major {
        for j in 0..minor {
            let a = i * w + j;
            let (b, c, d) = (a + 1, a + w, a + w + 1);
            m.indices.extend_from_slice(&[a, c, b, b, c, d]);
        }
    }
    m
}

/// A (2,3) torus knot tube with about `triangles` triangles (a self-shadowing closed surface;
/// ray throughput on a convex mesh would only measure misses). Vertices are welded along the tube
/// grid; normals are the analytic tube normals.
#[must_use]
pub fn torus_knot(triangles: usize) -> MeshData {
    let nv = ((triangles as f64 / 16.0).sqrt().round() as usize).max(3);
    let nu = (triangles / (2 * nv)).max(3);
    let curve = |t: f64| {
        let (p, q) = (2.0, 3.0);
        let r = 2.0 + (q * t).cos();
        DVec3::new(r * (p * t).cos(), (q * t).sin(), r * (p * t).sin())
    };
    let radius = 0.45;
    let mut positions = Vec::with_capacity(nu * nv);
    let mut normals = Vec::with_capacity(nu * nv);
    let h = 1e-4;
    for i in 0..nu {
        let t = std::f64::consts::TAU * i as f64 / nu as f64;
        let c = curve(t);
        let tan = curve(t + h) - curve(t - h);
        let acc = curve(t + h) + curve(t - h) - 2.0 * c;
        let b = tan.cross(acc).normalize();
        let n = b.cross(tan).normalize();
        for j in 0..nv {
            let a = std::f64::consts::TAU * j as f64 / nv as f64;
            let dir = n * a.cos() + b * a.sin();
            positions.push((c + dir * radius).as_vec3());
            normals.push(dir.as_vec3());
        }
    }
    let idx = |i: usize, j: usize| ((i % nu) * nv + (j % nv)) as u32;
    let mut tris = Vec::with_capacity(2 * nu * nv);
    for i in 0..nu {
        for j in 0..nv {
            tris.push([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)]);
            tris.push([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]);
        }
    }
    // Make the winding counter-clockwise seen from outside (the normals' side).
    let [a, b, c] = tris[0].map(|k| positions[k as usize]);
    if (b - a).cross(c - a).dot(normals[tris[0][0] as usize]) < 0.0 {
        for t in &mut tris {
            t.swap(1, 2);
        }
    }
    MeshData {
        positions,
        normals,
        indices: tris.into_iter().flatten().collect(),
    }
}

/// The sample scene: (name, mesh, linear base colour) per object.
#[must_use]
pub fn sample_scene() -> Vec<(&'static str, MeshData, [f32; 4])> {
    vec![
        ("ground", plane(2.0, 64), [0.8, 0.8, 0.8, 1.0]),
        (
            "sphere",
            sphere(Vec3::new(-0.6, 0.5, 0.3), 0.5, 32),
            [0.9, 0.3, 0.25, 1.0],
        ),
        (
            "box",
            cuboid(Vec3::new(0.35, 0.0, -0.9), Vec3::new(1.05, 0.9, -0.3)),
            [0.3, 0.5, 0.85, 1.0],
        ),
        (
            "torus",
            torus(Vec3::new(0.7, 0.18, 0.8), 0.4, 0.18, 64, 24),
            [0.9, 0.75, 0.3, 1.0],
        ),
    ]
}

/// Writes the sample scene as `<dir>/<stem>.gltf` + `<dir>/<stem>.bin`.
pub fn write_sample_scene(dir: &Path, stem: &str) -> Result<()> {
    let (json, bin) = scene_gltf(&sample_scene(), Some(&format!("{stem}.bin")));
    std::fs::create_dir_all(dir).map_err(|e| Error::output(dir, e.to_string()))?;
    write_bytes_atomically(&dir.join(format!("{stem}.bin")), &bin)?;
    write_bytes_atomically(&dir.join(format!("{stem}.gltf")), json.as_bytes())
}

/// Writes `objects` (name, mesh, linear base colour) as one .glb file, atomically.
pub fn write_glb(path: &Path, objects: &[(&str, MeshData, [f32; 4])]) -> Result<()> {
    let (json, bin) = scene_gltf(objects, None);
    write_bytes_atomically(path, &crate::export::glb(json.into_bytes(), &bin)?)
}

/// Builds glTF JSON text and the buffer bytes for `objects`, one node and mesh each; the buffer
/// is external at `bin_uri`, or the GLB BIN chunk when `None`.
fn scene_gltf(objects: &[(&str, MeshData, [f32; 4])], bin_uri: Option<&str>) -> (String, Vec<u8>) {
    use serde_json::json;
    let mut bin = Vec::new();
    let (mut views, mut accessors, mut meshes, mut nodes, mut materials) =
        (vec![], vec![], vec![], vec![], vec![]);
    for (k, (name, mesh, colour)) in objects.iter().enumerate() {
        let (lo, hi) = mesh.positions.iter().fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let mut push_view = |bytes: &[u8], target: u32| {
            views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len(), "target": target}));
            bin.extend_from_slice(bytes);
            views.len() - 1
        };
        let f32s = |v: &[Vec3]| -> Vec<u8> {
            v.iter()
                .flat_map(|p| p.to_array())
                .flat_map(f32::to_le_bytes)
                .collect()
        };
        let pos = push_view(&f32s(&mesh.positions), 34962);
        let nrm = push_view(&f32s(&mesh.normals), 34962);
        let idx_bytes: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let idx = push_view(&idx_bytes, 34963);
        let a0 = accessors.len();
        accessors.push(json!({"bufferView": pos, "componentType": 5126, "count": mesh.positions.len(), "type": "VEC3",
            "min": lo.to_array(), "max": hi.to_array()}));
        accessors.push(json!({"bufferView": nrm, "componentType": 5126, "count": mesh.normals.len(), "type": "VEC3"}));
        accessors.push(json!({"bufferView": idx, "componentType": 5125, "count": mesh.indices.len(), "type": "SCALAR"}));
        materials.push(json!({"name": name, "pbrMetallicRoughness": {"baseColorFactor": colour, "metallicFactor": 0.0, "roughnessFactor": 0.8}}));
        meshes.push(json!({"name": name, "primitives": [{"attributes": {"POSITION": a0, "NORMAL": a0 + 1}, "indices": a0 + 2, "material": k}]}));
        nodes.push(json!({"name": name, "mesh": k}));
    }
    let doc = json!({
        "asset": {"version": "2.0", "generator": concat!("shbake ", env!("CARGO_PKG_VERSION"), " samples")},
        "scene": 0,
        "scenes": [{"name": "shbake sample", "nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes, "meshes": meshes, "materials": materials, "accessors": accessors,
        "bufferViews": views,
        "buffers": [match bin_uri {
            Some(uri) => json!({"uri": uri, "byteLength": bin.len()}),
            None => json!({"byteLength": bin.len()}),
        }],
    });
    let mut text = serde_json::to_string_pretty(&doc).unwrap_or_default();
    text.push('\n');
    (text, bin)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every triangle's winding agrees with its vertex normals (front faces outward).
    fn assert_outward(m: &MeshData) {
        for t in m.indices.chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| m.positions[t[k] as usize]);
            let face = (b - a).cross(c - a);
            let n = m.normals[t[0] as usize] + m.normals[t[1] as usize] + m.normals[t[2] as usize];
            assert!(face.dot(n) > 0.0, "inward triangle {t:?}");
        }
    }

    /// The .glb writer round-trips through the importer: same positions, normals, triangles.
    #[test]
    fn glb_round_trips_through_import() {
        let dir = std::env::temp_dir().join(format!("shbake-samples-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("torus.glb");
        let m = torus(Vec3::new(0.5, 1.0, -2.0), 0.4, 0.1, 12, 6);
        write_glb(&path, &[("torus", m.clone(), [1.0; 4])]).unwrap();
        let asset = crate::scene::asset::read(&path).unwrap();
        let scene = crate::scene::import::import(&asset, None).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let p = &scene.placements[0];
        assert_eq!(p.positions, m.positions);
        assert_eq!(p.normals, m.normals);
        let tris: Vec<[u32; 3]> = m.indices.chunks(3).map(|t| [t[0], t[1], t[2]]).collect();
        assert_eq!(p.triangles, tris);
    }

    #[test]
    fn generated_meshes_face_outward() {
        for (name, m, _) in sample_scene() {
            assert!(!m.indices.is_empty(), "{name}");
            assert!(m.indices.iter().all(|&i| (i as usize) < m.positions.len()));
            assert_outward(&m);
        }
    }
}
