//! Helpers shared by the end-to-end tests: running the `shbake` binary, locating the shared
//! corpus, the Khronos glTF-Validator, and an independent reader of baked outputs (the test's
//! own GLB/JSON/accessor decoding, not shbake's).
//!
//! CI policy: when the `CI` environment variable is set (and not "false"/"0"), a missing corpus
//! or validator FAILS the test instead of skipping it, so CI can never pass by skipping.

use base64::Engine as _;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;

/// True when running under CI (`CI` set, not empty, not "false"/"0").
pub fn ci() -> bool {
    std::env::var("CI")
        .map(|v| !v.is_empty() && v != "false" && v != "0")
        .unwrap_or(false)
}

/// Skips (returns `None` after a one-line message) or, under CI, fails.
pub fn skip_or_fail(what: &str) {
    assert!(!ci(), "CI must not skip: {what}");
    eprintln!("skipping: {what}");
}

/// The read-only shared corpus (`../shared/corpus` next to the worktree), if present.
pub fn corpus() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/corpus");
    if dir.join("models").is_dir() {
        Some(dir)
    } else {
        skip_or_fail(&format!("corpus not found at {}", dir.display()));
        None
    }
}

/// A file or folder of the shared corpus by its path below `corpus/` (for example
/// `models/Box/glTF/Box.gltf`), if present; otherwise skips (or, under CI, fails) like
/// [`corpus`].
pub fn corpus_path(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/corpus")
        .join(rel);
    if p.exists() {
        Some(p)
    } else {
        skip_or_fail(&format!("corpus file not found at {}", p.display()));
        None
    }
}

/// A fresh temporary directory, removed when dropped (every test writes below its own).
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("tempdir")
}

// ---------------------------------------------------------------------------------------------
// Running the binary

/// Outcome of one `shbake` run.
#[derive(Debug)]
pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs the `shbake` binary with `args` (no `CI`-dependent behaviour; progress bar hidden
/// because stderr is not a terminal).
pub fn shbake<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Run {
    shbake_in(None, args)
}

/// [`shbake`] with a working directory.
pub fn shbake_in<S: AsRef<std::ffi::OsStr>>(cwd: Option<&Path>, args: &[S]) -> Run {
    shbake_env(cwd, &[], args)
}

/// [`shbake`] with a working directory and extra environment variables.
pub fn shbake_env<S: AsRef<std::ffi::OsStr>>(
    cwd: Option<&Path>,
    env: &[(&str, &str)],
    args: &[S],
) -> Run {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_shbake"));
    cmd.args(args).envs(env.iter().copied());
    if let Some(d) = cwd {
        cmd.current_dir(d);
    }
    let out = cmd.output().expect("run shbake");
    let run = Run {
        // A signal (no code) is reported as -1.
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    };
    assert_no_panic(&run, args);
    run
}

/// A panic is always a bug: never exit code 101 (Rust's), 70 (shbake's internal error, which the
/// binary's panic handler uses) or death by signal, and never "panicked" on stderr.
pub fn assert_no_panic<S: AsRef<std::ffi::OsStr>>(run: &Run, args: &[S]) {
    let args: Vec<String> = args
        .iter()
        .map(|a| a.as_ref().to_string_lossy().into_owned())
        .collect();
    assert!(
        run.code != 101 && run.code != 70 && run.code != -1,
        "shbake {args:?} exited {} (panic/internal error):\n{}",
        run.code,
        run.stderr
    );
    assert!(
        !run.stderr.contains("panicked") && !run.stderr.contains("internal error"),
        "shbake {args:?} panicked:\n{}",
        run.stderr
    );
}

/// Asserts a failure with exit code `code`, a one-line message on stderr that contains each of
/// `needles` (e.g. the file name), and nothing on stdout.
pub fn assert_fails<S: AsRef<std::ffi::OsStr>>(run: &Run, args: &[S], code: i32, needles: &[&str]) {
    let args: Vec<String> = args
        .iter()
        .map(|a| a.as_ref().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        run.code, code,
        "shbake {args:?}: expected exit {code}, got {}; stderr:\n{}",
        run.code, run.stderr
    );
    let lines: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| !l.trim().is_empty())
        .collect();
    assert!(!lines.is_empty(), "shbake {args:?}: no message on stderr");
    // clap's usage errors add a "For more information" hint; shbake's own errors are one line.
    if code != 2 || lines[0].starts_with("shbake: error:") {
        assert_eq!(
            lines.len(),
            1,
            "shbake {args:?}: message is not one line:\n{}",
            run.stderr
        );
    }
    for n in needles {
        assert!(
            run.stderr.contains(n),
            "shbake {args:?}: message does not mention {n:?}:\n{}",
            run.stderr
        );
    }
    assert!(
        run.stdout.is_empty(),
        "shbake {args:?}: stdout not empty on failure:\n{}",
        run.stdout
    );
}

/// Sorted file names in `dir` (recursively, as relative paths).
pub fn list(dir: &Path) -> Vec<String> {
    fn walk(base: &Path, d: &Path, out: &mut Vec<String>) {
        let Ok(rd) = std::fs::read_dir(d) else { return };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                out.push(
                    p.strip_prefix(base)
                        .unwrap_or(&p)
                        .to_string_lossy()
                        .into_owned(),
                );
            }
        }
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v);
    v.sort();
    v
}

// ---------------------------------------------------------------------------------------------
// Test assets

/// One triangle (normal +Z) as (JSON, BIN) with the buffer left for the caller to reference.
pub fn triangle_parts() -> (Value, Vec<u8>) {
    let mut bin = Vec::new();
    for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for _ in 0..3 {
        for c in [0.0f32, 0.0, 1.0] {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0] {
        bin.extend_from_slice(&i.to_le_bytes()); // 3 indices + 2 bytes padding
    }
    let json = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2}]}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36, "target": 34962},
            {"buffer": 0, "byteOffset": 36, "byteLength": 36, "target": 34962},
            {"buffer": 0, "byteOffset": 72, "byteLength": 6, "target": 34963}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR"}
        ]
    });
    (json, bin)
}

// ---------------------------------------------------------------------------------------------
// Node test files (tests/browser, tests/pipeline)

/// Runs `node --test --test-reporter=tap FILE` from the repository root with this build's
/// `shbake` as `SHBAKE_BIN` plus `env`, prints its output (shown with --nocapture, and on
/// failure), and asserts that it passed: exit 0, at least one test passed, none failed.
/// Returns its TAP output, or `None` after [`skip_or_fail`] naming `what` when node cannot run.
pub fn node_test(what: &str, file: &Path, env: &[(&str, &std::ffi::OsStr)]) -> Option<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = match Command::new("node")
        .arg("--test")
        .arg("--test-reporter=tap")
        .arg(file)
        .current_dir(root)
        .env("SHBAKE_BIN", env!("CARGO_BIN_EXE_shbake"))
        .envs(env.iter().copied())
        .output()
    {
        Ok(o) => o,
        Err(e) => {
            skip_or_fail(&format!("{what}: cannot run node ({e})"));
            return None;
        }
    };
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    eprintln!("{stderr}");
    assert!(
        out.status.success(),
        "node --test {} failed ({}):\n{stdout}\n{stderr}",
        file.display(),
        out.status
    );
    assert!(
        stdout
            .lines()
            .any(|l| l.starts_with("# pass ") && l != "# pass 0"),
        "no passing test in the Node run:\n{stdout}"
    );
    assert!(stdout.lines().any(|l| l == "# fail 0"), "{stdout}");
    Some(stdout)
}

// ---------------------------------------------------------------------------------------------
// The Khronos glTF-Validator (tests/validator)

/// Runs tests/validator/validate.mjs on `path` and returns its JSON report; `None` (after a
/// one-line message, or a failure under CI) when node or the npm package is missing.
pub fn validator_report(path: &Path) -> Option<Value> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/validator");
    if !dir.join("node_modules/gltf-validator").exists() {
        skip_or_fail("glTF-Validator not installed: run `npm install` in tests/validator");
        return None;
    }
    let out = match Command::new("node")
        .arg(dir.join("validate.mjs"))
        .arg(path)
        .output()
    {
        Ok(o) => o,
        Err(e) => {
            skip_or_fail(&format!("glTF-Validator: cannot run node ({e})"));
            return None;
        }
    };
    let report: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "validator output for {}: {e}\n{}",
            path.display(),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    Some(report)
}

/// The report's messages of `severity` (0 error, 1 warning, 2 info, 3 hint) as
/// "CODE pointer: message" lines.
pub fn messages(report: &Value, severity: u64) -> Vec<(String, String)> {
    report["issues"]["messages"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter(|m| m["severity"].as_u64() == Some(severity))
                .map(|m| {
                    (
                        m["code"].as_str().unwrap_or("?").to_string(),
                        format!("{} {}: {}", m["code"], m["pointer"], m["message"]),
                    )
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Asserts zero validator errors and no warnings besides unknown extensions; skips (or fails under
/// CI) when the validator is missing.
pub fn validate(path: &Path) {
    let Some(report) = validator_report(path) else {
        return;
    };
    let errors = report["issues"]["numErrors"].as_u64().unwrap_or(u64::MAX);
    let warnings: Vec<String> = messages(&report, 1)
        .into_iter()
        .filter(|(code, _)| code != "UNSUPPORTED_EXTENSION")
        .map(|(_, m)| m)
        .collect();
    let all: Vec<String> = (0..4)
        .flat_map(|s| messages(&report, s))
        .map(|(_, m)| m)
        .collect();
    assert!(
        errors == 0 && warnings.is_empty(),
        "{}: {errors} validator errors, {} warnings:\n{}",
        path.display(),
        warnings.len(),
        all.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// Independent reader of (baked) glTF files

/// A glTF document with its buffers loaded (GLB BIN chunk, external files, data URIs).
pub struct Doc {
    pub json: Value,
    pub buffers: Vec<Vec<u8>>,
}

fn u32_le(b: &[u8], o: usize) -> usize {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as usize
}

/// Reads `path` (.glb or .gltf) with the test's own minimal decoder.
pub fn read_doc(path: &Path) -> Doc {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (json_bytes, bin) = if bytes.starts_with(b"glTF") {
        assert_eq!(u32_le(&bytes, 8), bytes.len(), "GLB length");
        let jlen = u32_le(&bytes, 12);
        assert_eq!(&bytes[16..20], b"JSON");
        let json = bytes[20..20 + jlen].to_vec();
        let bo = 20 + jlen;
        let bin = if bo < bytes.len() {
            let blen = u32_le(&bytes, bo);
            assert_eq!(&bytes[bo + 4..bo + 8], b"BIN\0");
            Some(bytes[bo + 8..bo + 8 + blen].to_vec())
        } else {
            None
        };
        (json, bin)
    } else {
        (bytes, None)
    };
    let json: Value = serde_json::from_slice(&json_bytes).expect("JSON");
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut bin = bin;
    let buffers = json["buffers"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|b| match b["uri"].as_str() {
                    None => bin.take().expect("GLB BIN chunk"),
                    Some(uri) if uri.starts_with("data:") => {
                        let (_, data) = uri.split_once(";base64,").expect("base64 data URI");
                        base64::engine::general_purpose::STANDARD
                            .decode(data)
                            .expect("base64")
                    }
                    Some(uri) => std::fs::read(dir.join(uri))
                        .unwrap_or_else(|e| panic!("{}: {uri}: {e}", path.display())),
                })
                .collect()
        })
        .unwrap_or_default();
    Doc { json, buffers }
}

/// The JSON of a .gltf or .glb (its JSON chunk), decoded by the test itself; unlike
/// [`read_doc`] it loads no buffers.
pub fn json_of(path: &Path) -> Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let json = if bytes.starts_with(b"glTF") {
        let jlen = u32_le(&bytes, 12);
        &bytes[20..20 + jlen]
    } else {
        &bytes[..]
    };
    serde_json::from_slice(json).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

impl Doc {
    /// Float accessor `index` as `count` elements of `comps` f32 (dense or strided, no sparse).
    pub fn floats(&self, index: usize) -> (usize, Vec<f32>) {
        let acc = &self.json["accessors"][index];
        assert_eq!(acc["componentType"], 5126, "accessor {index} is not FLOAT");
        assert!(acc.get("sparse").is_none(), "accessor {index} is sparse");
        let comps = match acc["type"].as_str() {
            Some("SCALAR") => 1,
            Some("VEC2") => 2,
            Some("VEC3") => 3,
            Some("VEC4") => 4,
            t => panic!("accessor {index}: type {t:?}"),
        };
        let count = acc["count"].as_u64().unwrap() as usize;
        let view = &self.json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
        let buf = &self.buffers[view["buffer"].as_u64().unwrap() as usize];
        let start = view["byteOffset"].as_u64().unwrap_or(0) as usize
            + acc["byteOffset"].as_u64().unwrap_or(0) as usize;
        let stride = view["byteStride"]
            .as_u64()
            .map_or(comps * 4, |s| s as usize);
        let mut out = Vec::with_capacity(count * comps);
        for e in 0..count {
            for c in 0..comps {
                let o = start + e * stride + c * 4;
                out.push(f32::from_le_bytes(buf[o..o + 4].try_into().unwrap()));
            }
        }
        (comps, out)
    }

    /// The primitive at JSON pointer `/meshes/m/primitives/p`.
    pub fn prim(&self, mesh: usize, prim: usize) -> &Value {
        &self.json["meshes"][mesh]["primitives"][prim]
    }

    /// Vertex-major SH coefficients of a baked primitive, reassembled from the attributes its
    /// `EXT_sh_radiance_transfer` object lists (n² per vertex; trailing padding must be zero).
    /// (bands, values): `channels`·n² values per vertex, vertex-major, unpacked per the spec.
    pub fn coefficients(&self, mesh: usize, prim: usize) -> (usize, Vec<f32>) {
        let p = self.prim(mesh, prim);
        let ext = &p["extensions"]["EXT_sh_radiance_transfer"];
        let bands = ext["bands"].as_u64().expect("bands") as usize;
        // RGB transfers store 3 values per coefficient (coefficient-major triples).
        let channels = ext["channels"].as_u64().unwrap_or(1) as usize;
        let n2 = bands * bands * channels;
        // Baked lights' values follow the coefficients (spec eq. 24); padding comes after them.
        let lights = ext["lights"].as_array().map_or(0, Vec::len);
        let attrs: Vec<(usize, Vec<f32>)> = ext["attributes"]
            .as_array()
            .expect("attributes")
            .iter()
            .map(|a| {
                let name = a.as_str().unwrap();
                self.floats(p["attributes"][name].as_u64().expect("attribute") as usize)
            })
            .collect();
        let c = attrs[0].0;
        let vertices = attrs[0].1.len() / c;
        let mut out = Vec::with_capacity(vertices * n2);
        for v in 0..vertices {
            for i in 0..n2 {
                out.push(attrs[i / c].1[v * c + i % c]);
            }
            for i in n2 + lights..attrs.len() * c {
                assert_eq!(attrs[i / c].1[v * c + i % c], 0.0, "padding component {i}");
            }
        }
        (bands, out)
    }

    /// (mesh, primitive) of every primitive carrying the extension.
    pub fn baked_primitives(&self) -> Vec<(usize, usize)> {
        let mut v = Vec::new();
        for (m, mesh) in self.json["meshes"]
            .as_array()
            .into_iter()
            .flatten()
            .enumerate()
        {
            for (p, prim) in mesh["primitives"]
                .as_array()
                .into_iter()
                .flatten()
                .enumerate()
            {
                if prim["extensions"].get("EXT_sh_radiance_transfer").is_some() {
                    v.push((m, p));
                }
            }
        }
        v
    }
}

// ---------------------------------------------------------------------------------------------
// Writing small test assets

/// A well-formed GLB container of `json` and `bin`, written by shbake's own GLB writer (the
/// readers' tests corrupt its bytes; outputs are checked by the independent reader above).
pub fn glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    shbake::export::glb(serde_json::to_vec(json).expect("JSON"), bin).expect("GLB")
}

/// Writes a one-mesh .gltf (buffer as a data URI) with float POSITION and NORMAL (optional) and
/// u32 indices, as `path`.
pub fn write_mesh_gltf(
    path: &Path,
    positions: &[[f32; 3]],
    normals: Option<&[[f32; 3]]>,
    indices: &[u32],
) {
    let mut bin = Vec::new();
    for p in positions {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let pos_len = bin.len();
    if let Some(ns) = normals {
        for n in ns {
            for c in n {
                bin.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    let nrm_len = bin.len() - pos_len;
    for i in indices {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let idx_len = bin.len() - pos_len - nrm_len;
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for p in positions {
        for c in 0..3 {
            min[c] = min[c].min(p[c]);
            max[c] = max[c].max(p[c]);
        }
    }
    let mut attributes = serde_json::json!({"POSITION": 0});
    let mut views = vec![
        serde_json::json!({"buffer": 0, "byteOffset": 0, "byteLength": pos_len, "target": 34962}),
    ];
    let mut accessors = vec![serde_json::json!({"bufferView": 0, "componentType": 5126,
        "count": positions.len(), "type": "VEC3", "min": min, "max": max})];
    if normals.is_some() {
        attributes["NORMAL"] = 1.into();
        views.push(serde_json::json!({"buffer": 0, "byteOffset": pos_len, "byteLength": nrm_len, "target": 34962}));
        accessors.push(serde_json::json!({"bufferView": 1, "componentType": 5126,
            "count": positions.len(), "type": "VEC3"}));
    }
    let iv = views.len();
    views.push(serde_json::json!({"buffer": 0, "byteOffset": pos_len + nrm_len, "byteLength": idx_len, "target": 34963}));
    accessors.push(serde_json::json!({"bufferView": iv, "componentType": 5125,
        "count": indices.len(), "type": "SCALAR"}));
    let doc = serde_json::json!({
        "asset": {"version": "2.0", "generator": "shbake tests"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": attributes, "indices": accessors.len() - 1, "mode": 4}]}],
        "buffers": [{"byteLength": bin.len(), "uri": format!("data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&bin))}],
        "bufferViews": views,
        "accessors": accessors,
    });
    std::fs::write(path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
}

/// A world-space placement of a generated mesh (node, mesh and primitive 0, no material).
pub fn placement(m: shbake::samples::MeshData) -> shbake::scene::Placement {
    shbake::scene::Placement {
        node: 0,
        mesh: 0,
        primitive: 0,
        instance: None,
        triangles: m
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect(),
        positions: m.positions,
        normals: m.normals,
        unweld: None,
        material: None,
    }
}

/// A scene of one [`placement`] per mesh.
pub fn scene_of(meshes: Vec<shbake::samples::MeshData>) -> shbake::scene::Scene {
    shbake::scene::Scene {
        placements: meshes.into_iter().map(placement).collect(),
        skipped: Vec::new(),
    }
}
