//! The `shbake` binary's behaviour on good and bad input, corpus-independent: every failure has
//! its exit-code class (src/error.rs: Usage 2, Input 3, Unsupported 4, Output 5), a one-line
//! message naming the file, nothing on stdout, no panic, and leaves no output or temporary file.
//!
//! Run: `cargo test --release --test integration cli::`.

use crate::common::{
    assert_fails, glb, list, read_doc, shbake, shbake_env, shbake_in, tempdir, triangle_parts,
    write_mesh_gltf,
};
use serde_json::{json, Value};
use shbake::env::EnvMap;
use std::path::{Path, PathBuf};

const USAGE: i32 = 2;
const INPUT: i32 = 3;
const UNSUPPORTED: i32 = 4;
const OUTPUT: i32 = 5;

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Runs `args`, asserts the failure class and message, and that `dir` holds exactly the files it
/// held before (no output, no temporary file).
fn fails_cleanly(dir: &Path, args: &[String], code: i32, needles: &[&str]) -> String {
    let before = list(dir);
    let run = shbake(args);
    assert_fails(&run, args, code, needles);
    assert_eq!(list(dir), before, "shbake {args:?} left files behind");
    run.stderr
}

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|x| x.to_string()).collect()
}

// ---------------------------------------------------------------------------------------------
// Test assets

/// Writes a valid triangle .glb at `path`.
fn write_triangle_glb(path: &Path) {
    let (json, bin) = triangle_parts();
    std::fs::write(path, glb(&json, &bin)).unwrap();
}

/// Writes a triangle .gltf at `dir/name` whose buffer URI is `uri`; writes the BIN to
/// `dir/bin_at` when given.
fn write_triangle_gltf(dir: &Path, name: &str, uri: &str, bin_at: Option<&str>) -> PathBuf {
    let (mut json, bin) = triangle_parts();
    json["buffers"][0]["uri"] = uri.into();
    if let Some(b) = bin_at {
        let p = dir.join(b);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, &bin).unwrap();
    }
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_vec_pretty(&json).unwrap()).unwrap();
    path
}

// ---------------------------------------------------------------------------------------------
// shbake env

fn write_exr(path: &Path, map: &EnvMap) {
    shbake::env::load::write_exr(path, map).unwrap();
}

/// `SHBAKE_SIMD` naming an unknown path, or one this CPU cannot run, is a usage error that
/// names the variable and the paths this CPU has; nothing is written. A path it can run bakes.
#[test]
fn simd_override_is_checked() {
    let d = tempdir();
    let input = d.path().join("tri.glb");
    write_triangle_glb(&input);
    let out = d.path().join("out.glb");
    let a = args(&["bake", &s(&input), "-o", &s(&out), "--samples", "8"]);
    let mut refused = vec!["sse9".to_string()];
    refused.extend(
        shbake::accel::Simd::ALL
            .iter()
            .filter(|p| !p.is_available())
            .map(|p| p.name().to_string()),
    );
    for bad in &refused {
        let before = list(d.path());
        let run = shbake_env(None, &[("SHBAKE_SIMD", bad)], &a);
        assert_fails(&run, &a, USAGE, &["SHBAKE_SIMD", bad, "scalar"]);
        assert_eq!(
            list(d.path()),
            before,
            "SHBAKE_SIMD={bad} left files behind"
        );
    }
    for ok in shbake::accel::Simd::available() {
        let run = shbake_env(None, &[("SHBAKE_SIMD", ok.name())], &a);
        assert_eq!(run.code, 0, "SHBAKE_SIMD={ok}: {}", run.stderr);
    }
}

#[test]
fn env_missing_file() {
    let d = tempdir();
    let f = d.path().join("nowhere.hdr");
    fails_cleanly(d.path(), &args(&["env", &s(&f)]), INPUT, &["nowhere.hdr"]);
}

#[test]
fn env_truncated_hdr() {
    let d = tempdir();
    let good = d.path().join("good.hdr");
    let map = EnvMap::from_fn(64, 32, |dir| [dir.y as f32 + 1.5, 0.5, 0.25]);
    shbake::env::load::write_hdr(&good, &map).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    // Header only, half the pixels, and all but one byte.
    let header_end = bytes.windows(2).position(|w| w == b"\n-").unwrap() + 10;
    for (name, len) in [
        ("header.hdr", header_end),
        ("half.hdr", bytes.len() / 2),
        ("minus1.hdr", bytes.len() - 1),
    ] {
        let f = d.path().join(name);
        std::fs::write(&f, &bytes[..len]).unwrap();
        fails_cleanly(d.path(), &args(&["env", &s(&f)]), INPUT, &[name]);
    }
    // The untruncated file works.
    let run = shbake(&args(&["env", &s(&good)]));
    assert_eq!(run.code, 0, "{}", run.stderr);
}

#[test]
fn env_exr_without_rgb_channels() {
    use exr::prelude::*;
    let d = tempdir();
    let f = d.path().join("depth.exr");
    let z = AnyChannel::new("Z", FlatSamples::F32(vec![0.5f32; 8 * 4]));
    let layer = Layer::new(
        (8, 4),
        LayerAttributes::default(),
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(vec![z])),
    );
    Image::from_layer(layer).write().to_file(&f).unwrap();
    let err = fails_cleanly(d.path(), &args(&["env", &s(&f)]), INPUT, &["depth.exr"]);
    assert!(
        err.contains('Z') || err.contains("RGB") || err.contains("channel"),
        "{err}"
    );
}

#[test]
fn env_zero_sized_image() {
    let d = tempdir();
    let f = d.path().join("empty.hdr");
    std::fs::write(&f, b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 0 +X 0\n").unwrap();
    fails_cleanly(d.path(), &args(&["env", &s(&f)]), INPUT, &["empty.hdr"]);
    let f = d.path().join("empty.exr");
    std::fs::write(&f, []).unwrap();
    fails_cleanly(d.path(), &args(&["env", &s(&f)]), INPUT, &["empty.exr"]);
}

#[test]
fn env_nan_and_inf_pixels() {
    let d = tempdir();
    for (name, bad) in [
        ("nan.exr", f32::NAN),
        ("inf.exr", f32::INFINITY),
        ("ninf.exr", f32::NEG_INFINITY),
    ] {
        let mut map = EnvMap::constant(16, 8, [1.0, 1.0, 1.0]);
        map.data[8 * 16 + 3 - 16][1] = bad; // column 3, row 7
        let f = d.path().join(name);
        write_exr(&f, &map);
        let err = fails_cleanly(d.path(), &args(&["env", &s(&f)]), INPUT, &[name]);
        assert!(err.contains("column 3, row 7"), "{err}");
    }
}

#[test]
fn bands_out_of_range_is_usage() {
    let d = tempdir();
    for b in ["0", "99"] {
        fails_cleanly(d.path(), &args(&["env", "--bands", b]), USAGE, &["--bands"]);
    }
    let input = d.path().join("t.glb");
    write_triangle_glb(&input);
    for b in ["0", "99"] {
        let out = d.path().join("o.glb");
        fails_cleanly(
            d.path(),
            &args(&["bake", &s(&input), "-o", &s(&out), "--bands", b]),
            USAGE,
            &["--bands"],
        );
    }
}

/// Checks every JSON number token of `text` is the shortest round-trip form of its f64.
fn numbers_round_trip(v: &Value) {
    match v {
        Value::Number(n) => {
            let text = n.to_string();
            let x: f64 = text.parse().unwrap();
            assert!(x.is_finite());
            let back = serde_json::Number::from_f64(x).unwrap().to_string();
            let back_int = n.as_u64().map(|u| u.to_string());
            assert!(
                back == text || back_int.as_deref() == Some(text.as_str()),
                "{text} is not printed as its shortest round-trip form {back}"
            );
        }
        Value::Array(a) => a.iter().for_each(numbers_round_trip),
        Value::Object(o) => o.values().for_each(numbers_round_trip),
        _ => {}
    }
}

#[test]
fn env_json_is_stable_and_correct() {
    use std::f64::consts::PI;
    let d = tempdir();
    let f = d.path().join("const.exr");
    let rgb = [0.25f32, 1.0, 4.0];
    write_exr(&f, &EnvMap::constant(512, 256, rgb));
    let run = shbake(&args(&["env", &s(&f), "--json", "--bands", "3"]));
    assert_eq!(run.code, 0, "{}", run.stderr);
    let v: Value = serde_json::from_str(&run.stdout).expect("valid JSON");
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "source",
            "width",
            "height",
            "layout",
            "rotation",
            "scale",
            "window",
            "basis",
            "bands",
            "coefficients"
        ]
    );
    assert_eq!(v["width"], 512);
    assert_eq!(v["height"], 256);
    assert_eq!(v["bands"], 3);
    assert_eq!(v["basis"], shbake::extension::BASIS);
    numbers_round_trip(&v);
    // Parse → re-serialize reproduces the output exactly (fixed key order, stable numbers).
    assert_eq!(
        serde_json::to_string_pretty(&v).unwrap(),
        run.stdout.trim_end()
    );
    // A constant radiance c projects to L_0 = c·∫y_00 dω = 2√π·c and nothing else. (Each pixel's
    // basis value is taken at its centre, so band 2 has an O(Δθ²) midpoint error: measured 9e-4
    // of L_0 at 32 rows, so ≤ 2e-5 at 256 rows; 1e-4 of L_0 is the bound.)
    let c = v["coefficients"].as_array().unwrap();
    assert_eq!(c.len(), 9);
    for (i, coeff) in c.iter().enumerate() {
        for k in 0..3 {
            let got = coeff[k].as_f64().unwrap();
            let want = if i == 0 {
                2.0 * PI.sqrt() * f64::from(rgb[k])
            } else {
                0.0
            };
            let l0 = 2.0 * PI.sqrt() * f64::from(rgb[k]);
            let tol = if i == 0 { 1e-6 * l0 } else { 1e-4 * l0 };
            assert!((got - want).abs() < tol, "L_{i}[{k}] = {got}, want {want}");
        }
    }
    // Same run twice: identical bytes.
    let again = shbake(&args(&["env", &s(&f), "--json", "--bands", "3"]));
    assert_eq!(again.stdout, run.stdout);
}

#[test]
fn env_text_prints_a_table() {
    let d = tempdir();
    let f = d.path().join("const.exr");
    write_exr(&f, &EnvMap::constant(32, 16, [1.0, 1.0, 1.0]));
    let run = shbake(&args(&["env", &s(&f), "--bands", "2"]));
    assert_eq!(run.code, 0, "{}", run.stderr);
    let lines: Vec<&str> = run.stdout.lines().collect();
    assert!(
        lines[0].contains("const.exr") && lines[0].contains("32x16"),
        "{}",
        lines[0]
    );
    let header: Vec<&str> = lines[1].split_whitespace().collect();
    assert_eq!(header, ["i", "l", "m", "R", "G", "B"]);
    assert_eq!(lines.len(), 2 + 4, "{}", run.stdout);
    for (i, row) in lines[2..].iter().enumerate() {
        let cells: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(cells.len(), 6, "{row}");
        assert_eq!(cells[0], i.to_string());
        for c in &cells[3..] {
            c.parse::<f64>().unwrap_or_else(|e| panic!("{c}: {e}"));
        }
    }
}

#[test]
fn env_without_file_uses_the_default_environment() {
    let run = shbake(&args(&["env", "--json"]));
    assert_eq!(run.code, 0, "{}", run.stderr);
    let v: Value = serde_json::from_str(&run.stdout).unwrap();
    assert_eq!(v["source"], "default");
    // The sky is brighter above than below: L_1^0 (index 2, ∝ Y) is positive in every channel.
    for k in 0..3 {
        assert!(v["coefficients"][0][k].as_f64().unwrap() > 0.0);
        assert!(
            v["coefficients"][2][k].as_f64().unwrap() > 0.0,
            "{}",
            v["coefficients"][2]
        );
    }
    let text = shbake(&args(&["env"]));
    assert_eq!(text.code, 0);
    assert!(text.stdout.starts_with("default: "), "{}", text.stdout);
}

// ---------------------------------------------------------------------------------------------
// shbake bake: files and options

#[test]
fn bake_missing_input() {
    let d = tempdir();
    let out = d.path().join("o.glb");
    fails_cleanly(
        d.path(),
        &args(&["bake", &s(&d.path().join("absent.gltf")), "-o", &s(&out)]),
        INPUT,
        &["absent.gltf"],
    );
}

#[test]
fn bake_bad_json() {
    let d = tempdir();
    for (name, content) in [
        ("bad.gltf", &b"{\"asset\": "[..]),
        ("array.gltf", &b"[1, 2]"[..]),
        ("noversion.gltf", &b"{\"asset\": {}}"[..]),
        ("empty.gltf", &b""[..]),
    ] {
        let f = d.path().join(name);
        std::fs::write(&f, content).unwrap();
        let out = d.path().join("o.glb");
        fails_cleanly(
            d.path(),
            &args(&["bake", &s(&f), "-o", &s(&out)]),
            INPUT,
            &[name],
        );
    }
}

#[test]
fn bake_refuses_to_overwrite_its_input() {
    let d = tempdir();
    let input = d.path().join("in.glb");
    write_triangle_glb(&input);
    let original = std::fs::read(&input).unwrap();
    let sub = d.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    for spelled in [
        s(&input),
        "in.glb".into(),
        "./in.glb".into(),
        "sub/../in.glb".into(),
    ] {
        let a = args(&["bake", "in.glb", "-o", &spelled]);
        let before = list(d.path());
        let run = shbake_in(Some(d.path()), &a);
        assert_fails(&run, &a, OUTPUT, &["in.glb"]);
        assert_eq!(list(d.path()), before);
        assert_eq!(std::fs::read(&input).unwrap(), original, "input modified");
    }
    // A .gltf output whose .bin would replace the input's external buffer.
    let g = write_triangle_gltf(d.path(), "m.gltf", "n.bin", Some("n.bin"));
    let bin = std::fs::read(d.path().join("n.bin")).unwrap();
    fails_cleanly(
        d.path(),
        &args(&["bake", &s(&g), "-o", &s(&d.path().join("n.gltf"))]),
        OUTPUT,
        &["n."],
    );
    assert_eq!(std::fs::read(d.path().join("n.bin")).unwrap(), bin);
}

/// `--in-place` replaces the input atomically with exactly what a bake to another file writes,
/// and leaves no temporary file.
#[test]
fn in_place_replaces_the_input_with_the_same_bytes_as_a_normal_bake() {
    let d = tempdir();
    let input = d.path().join("in.glb");
    write_triangle_glb(&input);
    let copy = d.path().join("copy.glb");
    let run = shbake(&args(&[
        "bake",
        &s(&input),
        "-o",
        &s(&copy),
        "--samples",
        "16",
    ]));
    assert_eq!(run.code, 0, "{}", run.stderr);
    let run = shbake(&args(&[
        "bake",
        &s(&input),
        "--in-place",
        "--samples",
        "16",
    ]));
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert_eq!(
        std::fs::read(&input).unwrap(),
        std::fs::read(&copy).unwrap()
    );
    assert_eq!(list(d.path()), ["copy.glb", "in.glb"]);
}

#[test]
fn bake_into_unwritable_locations() {
    let d = tempdir();
    let input = d.path().join("in.glb");
    write_triangle_glb(&input);
    let file = d.path().join("plain.txt");
    std::fs::write(&file, b"x").unwrap();
    let folder = d.path().join("folder.glb");
    std::fs::create_dir(&folder).unwrap();
    for (out, needle) in [
        (file.join("o.glb"), "plain.txt"),            // parent is a file
        (folder.clone(), "folder.glb"),               // output is a folder
        (PathBuf::from("/proc/self/o.glb"), "o.glb"), // not writable even as root
    ] {
        let err = fails_cleanly(
            d.path(),
            &args(&["bake", &s(&input), "-o", &s(&out)]),
            OUTPUT,
            &[needle],
        );
        // The message names the requested output, not a temporary file.
        assert!(!err.contains(".shbake-"), "{err}");
    }
    assert!(folder.is_dir() && list(&folder).is_empty());
    // An output name that is neither .gltf nor .glb is a usage error.
    fails_cleanly(
        d.path(),
        &args(&["bake", &s(&input), "-o", &s(&d.path().join("o.obj"))]),
        USAGE,
        &["o.obj"],
    );
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
}

#[test]
fn bake_unknown_transfer_is_usage() {
    let d = tempdir();
    let input = d.path().join("in.glb");
    write_triangle_glb(&input);
    let out = d.path().join("o.glb");
    fails_cleanly(
        d.path(),
        &args(&["bake", &s(&input), "-o", &s(&out), "--transfer", "glossy"]),
        USAGE,
        &["glossy", "--transfer"],
    );
    fails_cleanly(
        d.path(),
        &args(&["bake", &s(&input), "-o", &s(&out), "--samples", "0"]),
        USAGE,
        &["--samples"],
    );
}

#[test]
fn bake_with_bad_environment_fails_before_writing() {
    let d = tempdir();
    let input = d.path().join("in.glb");
    write_triangle_glb(&input);
    let env = d.path().join("bad.hdr");
    std::fs::write(
        &env,
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 8\n\x02\x02",
    )
    .unwrap();
    let out = d.path().join("new").join("o.glb");
    fails_cleanly(
        d.path(),
        &args(&["bake", &s(&input), "-o", &s(&out), "--env", &s(&env)]),
        INPUT,
        &["bad.hdr"],
    );
}

// ---------------------------------------------------------------------------------------------
// shbake bake: malformed glTF

#[test]
fn truncated_and_wrong_magic_glb() {
    let d = tempdir();
    let (json, bin) = triangle_parts();
    let good = glb(&json, &bin);
    let out = d.path().join("o.glb");
    let mut cases: Vec<(String, Vec<u8>)> = vec![
        ("empty.glb".into(), Vec::new()),
        ("header.glb".into(), good[..12].to_vec()),
        ("half.glb".into(), good[..good.len() / 2].to_vec()),
        ("minus1.glb".into(), good[..good.len() - 1].to_vec()),
    ];
    let mut magic = good.clone();
    magic[..4].copy_from_slice(b"glTf");
    cases.push(("magic.glb".into(), magic));
    let mut version = good.clone();
    version[4] = 1;
    cases.push(("version1.glb".into(), version));
    let mut chunk = good.clone();
    chunk[12..16].copy_from_slice(&u32::MAX.to_le_bytes()); // JSON chunk longer than the file
    cases.push(("chunklen.glb".into(), chunk));
    for (name, bytes) in &cases {
        let f = d.path().join(name);
        std::fs::write(&f, bytes).unwrap();
        fails_cleanly(
            d.path(),
            &args(&["bake", &s(&f), "-o", &s(&out)]),
            INPUT,
            &[name],
        );
    }
}

/// Writes `json` (modified from the triangle) with its BIN as a GLB named `name`, bakes it and
/// asserts an Input failure mentioning `needles`.
fn malformed(d: &Path, name: &str, json: &Value, needles: &[&str]) {
    let (_, bin) = triangle_parts();
    let f = d.join(name);
    std::fs::write(&f, glb(json, &bin)).unwrap();
    let out = d.join("o.glb");
    let mut n = vec![name];
    n.extend_from_slice(needles);
    fails_cleanly(d, &args(&["bake", &s(&f), "-o", &s(&out)]), INPUT, &n);
}

#[test]
fn accessor_past_the_buffer() {
    let d = tempdir();
    let (mut json, _) = triangle_parts();
    json["accessors"][0]["count"] = 1000.into();
    malformed(d.path(), "count.glb", &json, &["/accessors/0"]);
    let (mut json, _) = triangle_parts();
    json["bufferViews"][1]["byteOffset"] = 4096.into();
    malformed(d.path(), "view.glb", &json, &["/bufferViews/1"]);
    let (mut json, _) = triangle_parts();
    json["accessors"][1]["byteOffset"] = u64::MAX.into();
    malformed(d.path(), "offset.glb", &json, &["/accessors/1"]);
}

#[test]
fn index_out_of_range() {
    let d = tempdir();
    let (json, mut bin) = triangle_parts();
    bin[72 + 2..72 + 4].copy_from_slice(&7u16.to_le_bytes()); // second index = 7 of 3 vertices
    let f = d.path().join("index.glb");
    std::fs::write(&f, glb(&json, &bin)).unwrap();
    let out = d.path().join("o.glb");
    let err = fails_cleanly(
        d.path(),
        &args(&["bake", &s(&f), "-o", &s(&out)]),
        INPUT,
        &["index.glb"],
    );
    assert!(err.contains('7'), "{err}");
    // A JSON index to a missing object.
    let (mut json, _) = triangle_parts();
    json["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = 9.into();
    malformed(
        d.path(),
        "dangling.glb",
        &json,
        &["/meshes/0/primitives/0/attributes/NORMAL", "accessors[9]"],
    );
    let (mut json, _) = triangle_parts();
    json["meshes"][0]["primitives"][0]["indices"] = 5.into();
    malformed(
        d.path(),
        "noindices.glb",
        &json,
        &["/meshes/0/primitives/0/indices", "accessors[5]"],
    );
}

#[test]
fn cyclic_nodes() {
    let d = tempdir();
    let (mut json, _) = triangle_parts();
    json["nodes"] = json!([{"mesh": 0, "children": [1]}, {"children": [0]}]);
    malformed(d.path(), "cycle.glb", &json, &["/nodes/"]);
    let (mut json, _) = triangle_parts();
    json["nodes"] = json!([{"mesh": 0, "children": [0]}]);
    malformed(d.path(), "self.glb", &json, &["/nodes/0"]);
}

/// `..` URIs are legal glTF and are followed; `--root DIR` confines every read to DIR (untrusted
/// input), whether the escape is spelled `..`, `%2e%2e` or a symbolic link. Absolute paths and
/// schemes are refused either way.
#[test]
fn dotdot_uris_are_read_unless_root_confines_them() {
    let d = tempdir();
    let deep = d.path().join("a").join("b");
    std::fs::create_dir_all(&deep).unwrap();
    // A valid buffer IS at ../../secret.bin.
    let g = write_triangle_gltf(
        &deep,
        "in.gltf",
        "../../secret.bin",
        Some("../../secret.bin"),
    );
    assert!(d.path().join("secret.bin").is_file());
    let out = deep.join("o.glb");
    let bake = |g: &Path, extra: &[&str]| {
        let mut a = args(&["bake", &s(g), "-o", &s(&out), "--samples", "16"]);
        a.extend(extra.iter().map(|x| x.to_string()));
        a
    };
    let ok = shbake(&bake(&g, &[]));
    assert_eq!(ok.code, 0, "{}", ok.stderr);
    std::fs::remove_file(&out).unwrap();
    let root = s(&deep);
    let err = fails_cleanly(
        d.path(),
        &bake(&g, &["--root", &root]),
        INPUT,
        &["in.gltf", "/buffers/0", "outside the root folder"],
    );
    assert!(err.contains("../../secret.bin"), "{err}");
    // A root that holds the shared file admits it.
    let ok = shbake(&bake(&g, &["--root", &s(d.path())]));
    assert_eq!(ok.code, 0, "{}", ok.stderr);
    std::fs::remove_file(&out).unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(d.path().join("secret.bin"), deep.join("link.bin")).unwrap();
    for (uri, rooted) in [
        ("%2e%2e/%2e%2e/secret.bin", "outside the root folder"),
        ("sub/..%2F..%2F../secret.bin", "outside the root folder"),
        #[cfg(unix)]
        ("link.bin", "outside the root folder"),
        ("/etc/passwd", "absolute"),
        ("file:///etc/passwd", "scheme"),
        ("../../etc/passwd", "cannot read"),
    ] {
        let g = write_triangle_gltf(&deep, "evil.gltf", uri, None);
        fails_cleanly(
            d.path(),
            &bake(&g, &["--root", &root]),
            INPUT,
            &["evil.gltf", "/buffers/0", rooted],
        );
    }
}

/// An image URI with a query and a fragment (`tex.png?v=1#x`) names `tex.png` at import (the
/// albedo of an interreflected bake) and at export alike: baked to a `.gltf` elsewhere (the
/// image is copied and its URI names the copy) and to a `.glb` (embedded), both valid.
#[test]
fn query_and_fragment_uris_are_read_the_same_at_import_and_export() {
    let d = tempdir();
    let (mut json, mut bin) = triangle_parts();
    let uv_at = bin.len();
    for c in [0.0f32, 0.0, 1.0, 0.0, 0.0, 1.0] {
        bin.extend_from_slice(&c.to_le_bytes());
    }
    json["buffers"][0] = json!({"uri": "in.bin", "byteLength": bin.len()});
    json["bufferViews"]
        .as_array_mut()
        .unwrap()
        .push(json!({"buffer": 0, "byteOffset": uv_at, "byteLength": 24, "target": 34962}));
    json["accessors"]
        .as_array_mut()
        .unwrap()
        .push(json!({"bufferView": 3, "componentType": 5126, "count": 3, "type": "VEC2"}));
    json["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(3);
    json["meshes"][0]["primitives"][0]["material"] = json!(0);
    json["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]);
    json["textures"] = json!([{"source": 0}]);
    json["images"] = json!([{"uri": "tex/a%20b.png?v=1#x"}]);
    std::fs::write(d.path().join("in.bin"), &bin).unwrap();
    std::fs::create_dir(d.path().join("tex")).unwrap();
    let img = image::RgbaImage::from_pixel(2, 2, image::Rgba([200, 50, 20, 255]));
    img.save(d.path().join("tex/a b.png")).unwrap();
    let input = d.path().join("in.gltf");
    std::fs::write(&input, serde_json::to_vec(&json).unwrap()).unwrap();
    let out = d.path().join("out");
    std::fs::create_dir(&out).unwrap();
    for name in ["o.gltf", "o.glb"] {
        let o = out.join(name);
        let r = shbake(&args(&[
            "bake",
            &s(&input),
            "-o",
            &s(&o),
            "--transfer",
            "interreflected",
            "--samples",
            "16",
        ]));
        assert_eq!(r.code, 0, "{name}: {}", r.stderr);
        crate::common::validate(&o);
    }
    assert!(out.join("tex/a b.png").is_file(), "{:?}", list(&out));
    assert_eq!(
        read_doc(&out.join("o.gltf")).json["images"][0]["uri"],
        "tex/a%20b.png"
    );
}

#[test]
fn missing_bin() {
    let d = tempdir();
    let g = write_triangle_gltf(d.path(), "in.gltf", "gone.bin", None);
    let out = d.path().join("o.glb");
    fails_cleanly(
        d.path(),
        &args(&["bake", &s(&g), "-o", &s(&out)]),
        INPUT,
        &["in.gltf", "gone.bin"],
    );
    // A .bin shorter than its declared byteLength.
    let g = write_triangle_gltf(d.path(), "short.gltf", "short.bin", None);
    std::fs::write(d.path().join("short.bin"), [0u8; 10]).unwrap();
    fails_cleanly(
        d.path(),
        &args(&["bake", &s(&g), "-o", &s(&out)]),
        INPUT,
        &["short.gltf", "/buffers/0"],
    );
}

#[test]
fn compressed_extension_is_unsupported() {
    let d = tempdir();
    for ext in ["KHR_draco_mesh_compression", "EXT_meshopt_compression"] {
        let (mut json, _) = triangle_parts();
        json["extensionsUsed"] = json!([ext]);
        json["extensionsRequired"] = json!([ext]);
        let (_, bin) = triangle_parts();
        let f = d.path().join("c.glb");
        std::fs::write(&f, glb(&json, &bin)).unwrap();
        let out = d.path().join("o.glb");
        fails_cleanly(
            d.path(),
            &args(&["bake", &s(&f), "-o", &s(&out)]),
            UNSUPPORTED,
            &["c.glb", ext],
        );
    }
}

// ---------------------------------------------------------------------------------------------
// shbake bake: success

#[test]
fn bake_prints_a_summary_on_stderr_and_nothing_on_stdout() {
    let d = tempdir();
    let input = d.path().join("quad.gltf");
    let p = [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 0.0, -1.0],
        [0.0, 0.0, -1.0],
    ];
    write_mesh_gltf(&input, &p, Some(&[[0.0, 1.0, 0.0]; 4]), &[0, 1, 2, 0, 2, 3]);
    let out = d.path().join("nested/dir/quad.glb");
    let run = shbake(&args(&[
        "bake",
        &s(&input),
        "-o",
        &s(&out),
        "--samples",
        "16",
    ]));
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(run.stdout.is_empty(), "{}", run.stdout);
    let para = run.stderr.trim_end();
    assert!(!para.contains("\n\n"), "one paragraph: {para}");
    for needle in [
        "quad.gltf",
        "quad.glb",
        "1 primitive placements",
        "4 vertices",
        "2 triangles",
        // A lone quad's hemispheres are clear: exact unshadowed transfer, no rays.
        "0 rays in ",
        "4 vertices clear",
        " Mrays/s",
        "total ",
    ] {
        assert!(para.contains(needle), "summary lacks {needle:?}: {para}");
    }
    // The default output name, beside the input.
    let run = shbake(&args(&["bake", &s(&input), "--samples", "4"]));
    assert_eq!(run.code, 0, "{}", run.stderr);
    let default = d.path().join("quad.baked.glb");
    assert!(default.is_file());
    let doc = read_doc(&default);
    assert_eq!(doc.baked_primitives(), [(0, 0)]);
    // No temporary files anywhere.
    assert!(
        list(d.path()).iter().all(|f| !f.contains(".tmp")),
        "{:?}",
        list(d.path())
    );
}

/// `bake --shard K/N` + `merge` writes exactly the bytes of a single-machine bake; a missing
/// shard is a usage error and leaves no output.
#[test]
fn sharded_bake_merged_equals_the_unsharded_bake_byte_for_byte() {
    let d = tempdir();
    shbake::samples::write_sample_scene(d.path(), "scene").unwrap();
    let input = s(&d.path().join("scene.gltf"));
    let full = d.path().join("full.glb");
    let run = shbake(&args(&["bake", &input, "--samples", "32", "-o", &s(&full)]));
    assert_eq!(run.code, 0, "{}", run.stderr);
    let parts: Vec<String> = (0..3)
        .map(|k| s(&d.path().join(format!("p{k}.shpart"))))
        .collect();
    for (k, p) in parts.iter().enumerate() {
        let shard = format!("{k}/3");
        let run = shbake(&args(&[
            "bake",
            &input,
            "--samples",
            "32",
            "--shard",
            &shard,
            "-o",
            p,
        ]));
        assert_eq!(run.code, 0, "{}", run.stderr);
    }
    let merged = d.path().join("merged.glb");
    let run = shbake(&args(&[
        "merge",
        &input,
        "--samples",
        "32",
        "-o",
        &s(&merged),
        "--part",
        &parts[2],
        &parts[0],
        &parts[1],
    ]));
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        std::fs::read(&full).unwrap()
    );
    let partial = d.path().join("partial.glb");
    let a = args(&[
        "merge",
        &input,
        "--samples",
        "32",
        "-o",
        &s(&partial),
        "--part",
        &parts[0],
        &parts[1],
    ]);
    let run = shbake(&a);
    assert_fails(&run, &a, 2, &["missing shard"]);
    assert!(!partial.exists());
}

/// `shbake inspect` as a git textconv: a pure re-bake gives the same text; a change of the
/// environment's rotation shows in the rotation and coefficient lines; a change the summary
/// does not itemise (a material's baseColorFactor) still shows, in the content hash line.
#[test]
fn inspect_text_shows_every_change_and_no_rebake_noise() {
    let dir = tempdir();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/scene.gltf");
    let bake = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut a = vec!["bake".to_string(), s(&scene), "-o".into(), s(&out)];
        a.extend(
            ["--samples", "16"]
                .iter()
                .chain(extra)
                .map(|x| x.to_string()),
        );
        let run = shbake(&a);
        assert_eq!(run.code, 0, "{}", run.stderr);
        out
    };
    let inspect = |p: &Path| {
        let run = shbake(&["inspect".to_string(), s(p)]);
        assert_eq!(run.code, 0, "{}", run.stderr);
        run.stdout
    };
    let a = inspect(&bake("a.glb", &[]));
    let b = inspect(&bake("b.glb", &[]));
    assert_eq!(a, b, "a pure re-bake changes the textconv");
    assert!(
        a.contains("rotation 0.000000 0.000000 0.000000 1.000000, window none"),
        "{a}"
    );
    assert!(
        a.contains("      L   8  2   2 "),
        "every coefficient is listed:\n{a}"
    );
    assert!(
        a.contains("sampler fibonacci, importance cosine, seed 0,"),
        "{a}"
    );
    let seeded = inspect(&bake("s.glb", &["--seed", "7"]));
    assert!(seeded.contains(", seed 7,"), "{seeded}");

    let r = inspect(&bake("r.glb", &["--rotate-y", "30"]));
    let changed: Vec<&str> = r.lines().filter(|l| !a.lines().any(|x| x == *l)).collect();
    assert!(
        changed
            .iter()
            .any(|l| l.contains("rotation 0.000000 0.258819")),
        "{changed:?}"
    );
    assert!(
        changed.iter().any(|l| l.trim_start().starts_with("L ")),
        "{changed:?}"
    );

    let out = dir.path().join("a.glb");
    let asset = shbake::scene::asset::read(&out).expect("read");
    let mut json = asset.json.clone();
    json["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"] = json!([0.5, 0.5, 0.5, 1.0]);
    let edited = dir.path().join("edited.glb");
    std::fs::write(&edited, glb(&json, &asset.buffers[0])).expect("write");
    let e = inspect(&edited);
    let diff: Vec<&str> = e.lines().filter(|l| !a.lines().any(|x| x == *l)).collect();
    assert_eq!(diff.len(), 1, "{diff:?}");
    assert!(diff[0].starts_with("content: fnv1a-64 "), "{diff:?}");
}

/// A baked asset whose extension a tool dropped keeps its coefficient sets as anonymous
/// TEXCOORD (or `_SH_TRANSFER_`) attributes. `inspect` names them and exits 3; a bake replaces
/// them (and says so) instead of stacking new sets beside them.
#[test]
fn orphaned_coefficient_sets_are_named_and_replaced() {
    let dir = tempdir();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/scene.gltf");
    let bake = |input: &Path, name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut a = vec!["bake".to_string(), s(input), "-o".into(), s(&out)];
        a.extend(
            ["--samples", "16"]
                .iter()
                .chain(extra)
                .map(|x| x.to_string()),
        );
        let run = shbake(&a);
        assert_eq!(run.code, 0, "{}", run.stderr);
        (out, run.stderr)
    };
    // What a tool that does not know the extension writes: the same file without it.
    let strip = |baked: &Path, name: &str| {
        let asset = shbake::scene::asset::read(baked).expect("read");
        let mut json = asset.json.clone();
        json["extensions"]
            .as_object_mut()
            .unwrap()
            .remove(shbake::extension::NAME);
        json.as_object_mut().unwrap().remove("extensionsUsed");
        for mesh in json["meshes"].as_array_mut().unwrap() {
            for prim in mesh["primitives"].as_array_mut().unwrap() {
                prim.as_object_mut().unwrap().remove("extensions");
            }
        }
        let p = dir.path().join(name);
        std::fs::write(&p, glb(&json, &asset.buffers[0])).expect("write");
        p
    };
    let attrs = |p: &Path| -> Vec<Vec<String>> {
        let json = crate::common::json_of(p);
        json["meshes"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|m| m["primitives"].as_array().unwrap().iter())
            .map(|p| {
                p["attributes"]
                    .as_object()
                    .unwrap()
                    .keys()
                    .cloned()
                    .collect()
            })
            .collect()
    };
    for (packing, set) in [("texcoord", "TEXCOORD_4"), ("custom", "_SH_TRANSFER_2")] {
        let (baked, _) = bake(&scene, &format!("{packing}.glb"), &["--pack", packing]);
        let stripped = strip(&baked, &format!("{packing}-stripped.glb"));
        let run = shbake(&["inspect".to_string(), s(&stripped)]);
        assert_eq!(run.code, 3, "{}{}", run.stdout, run.stderr);
        assert!(
            run.stdout
                .contains("orphaned coefficient sets (no EXT_sh_radiance_transfer object): 4"),
            "{}",
            run.stdout
        );
        assert!(
            run.stderr.contains(&format!("{packing}-stripped.glb"))
                && run.stderr.contains("mesh 0 primitive 0: ")
                && run.stderr.contains(set),
            "{}",
            run.stderr
        );
        // Re-baked with the same options: the same attribute names as the first bake.
        let (again, stderr) = bake(
            &stripped,
            &format!("{packing}-again.glb"),
            &["--pack", packing],
        );
        assert!(
            stderr.contains("4 primitives (") && stderr.contains("replaced coefficient sets"),
            "{stderr}"
        );
        assert_eq!(attrs(&again), attrs(&baked), "{packing}: sets stacked");
        let run = shbake(&["inspect".to_string(), s(&again)]);
        assert_eq!(run.code, 0, "{}", run.stderr);
        crate::common::validate(&again);
    }
    // Custom sets re-baked with texcoord packing: the old sets go, the new ones start at 0.
    let stripped = dir.path().join("custom-stripped.glb");
    let (mixed, _) = bake(&stripped, "mixed.glb", &[]);
    let texcoord = dir.path().join("texcoord.glb");
    assert_eq!(attrs(&mixed), attrs(&texcoord));
    // A plain asset has none.
    let run = shbake(&["inspect".to_string(), s(&scene)]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(!run.stdout.contains("orphaned"), "{}", run.stdout);
}

/// `render` options that shape the `--env` map are refused without `--env`: the stored lighting
/// would be drawn as if the rotation had been applied. With `--env` they apply.
#[test]
fn render_refuses_map_options_without_a_map() {
    let dir = tempdir();
    let glb_in = dir.path().join("t.glb");
    write_triangle_glb(&glb_in);
    let baked = dir.path().join("b.glb");
    let run = shbake(&args(&[
        "bake",
        &s(&glb_in),
        "-o",
        &s(&baked),
        "--transfer",
        "unshadowed",
    ]));
    assert_eq!(run.code, 0, "{}", run.stderr);
    let png = dir.path().join("p.png");
    for flag in [
        &["--rotate-y", "90"][..],
        &["--env-intensity", "2"],
        &["--window", "hann"],
    ] {
        let mut a = args(&["render", &s(&baked), "-o", &s(&png)]);
        a.extend(flag.iter().map(|x| x.to_string()));
        let run = shbake(&a);
        assert_eq!(run.code, 2, "{flag:?}: {}", run.stderr);
        assert!(
            run.stderr.contains(flag[0]) && run.stderr.contains("--env"),
            "{}",
            run.stderr
        );
        assert!(!png.exists());
    }
    let env = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/default_env.hdr");
    let run = shbake(&args(&[
        "render",
        &s(&baked),
        "-o",
        &s(&png),
        "--env",
        &s(&env),
        "--rotate-y",
        "90",
    ]));
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(png.is_file());
}

/// An asset with nothing to bake (no scene; a scene whose only primitive is POINTS) is refused
/// with exit 3 at the scene's JSON pointer, and no output is written.
#[test]
fn nothing_to_bake_is_refused_with_the_scene_pointer() {
    let dir = tempdir();
    let none = dir.path().join("none.gltf");
    std::fs::write(&none, r#"{"asset":{"version":"2.0"}}"#).unwrap();
    let (mut points, bin) = triangle_parts();
    points["meshes"][0]["primitives"][0]["mode"] = json!(0);
    let points_path = dir.path().join("points.glb");
    std::fs::write(&points_path, glb(&points, &bin)).unwrap();
    for (input, needles) in [
        (&none, ["nothing to bake", "/scenes: "]),
        (&points_path, ["places no triangle primitive", "POINTS"]),
    ] {
        let out = dir.path().join("out.glb");
        let a = ["bake".to_string(), s(input), "-o".into(), s(&out)];
        let run = shbake(&a);
        assert_fails(&run, &a, 3, &needles);
        assert!(!out.exists(), "{} wrote an output", input.display());
    }
}

/// Empty top-level arrays of the input (invalid glTF: EMPTY_ENTITY) are not written: the output
/// has no empty `images`, `samplers`, `textures`, `animations` or `extensionsRequired`, and the
/// Khronos validator finds no error in it.
#[test]
fn empty_arrays_of_the_input_are_not_written() {
    let dir = tempdir();
    let (mut json, bin) = triangle_parts();
    for key in [
        "images",
        "samplers",
        "textures",
        "animations",
        "extensionsRequired",
    ] {
        json[key] = json!([]);
    }
    let input = dir.path().join("empty.glb");
    std::fs::write(&input, glb(&json, &bin)).unwrap();
    for name in ["out.glb", "out.gltf"] {
        let out = dir.path().join(name);
        let a = [
            "bake".to_string(),
            s(&input),
            "-o".into(),
            s(&out),
            "--samples".into(),
            "8".into(),
        ];
        let run = shbake(&a);
        assert_eq!(run.code, 0, "{}", run.stderr);
        let doc = crate::common::json_of(&out);
        for (k, v) in doc.as_object().expect("object") {
            assert!(
                v.as_array().is_none_or(|a| !a.is_empty()),
                "{name}: empty {k}"
            );
        }
        crate::common::validate(&out);
    }
}

/// An engine limit is said once per bake, naming the primitives it concerns: the sample
/// scene's four primitives all reach TEXCOORD_4 with 3 bands.
#[test]
fn engine_limit_warning_is_said_once_per_bake() {
    let dir = tempdir();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/scene.gltf");
    let out = dir.path().join("scene.glb");
    let a = [
        "bake".to_string(),
        s(&scene),
        "-o".into(),
        s(&out),
        "--transfer".into(),
        "unshadowed".into(),
    ];
    let run = shbake(&a);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let texcoord: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| l.starts_with("warning:") && l.contains("TEXCOORD sets"))
        .collect();
    assert_eq!(texcoord.len(), 1, "{}", run.stderr);
    assert!(
        texcoord[0].starts_with("warning: 4 primitives (mesh 0 primitive 0 (node 0), "),
        "{}",
        texcoord[0]
    );
    assert!(
        texcoord[0].contains(" and 1 more): uses TEXCOORD sets up to TEXCOORD_4"),
        "{}",
        texcoord[0]
    );
    assert!(
        texcoord[0].contains("the three.js and Babylon.js integrations in spec/ read every set"),
        "{}",
        texcoord[0]
    );
}
