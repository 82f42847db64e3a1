//! Regression tests for inputs found by the fuzz targets in `fuzz/` (run by `.ci/fuzz`), plus the
//! hand-written edge cases the targets were first checked against. Every input is built here from a
//! short byte description (our own minimised artefacts, not third-party files). Each must come back
//! as a typed input error naming the file — never a panic, never a silent success.

use crate::common::tempdir;
use shbake::env::load::{load_env, load_with_report, LoadOptions};
use shbake::scene::{asset, import};
use shbake::ErrorClass;
use std::path::Path;

/// Runs both env entry points on `bytes` saved as `name`; both must fail with an input (or
/// unsupported, e.g. over the size limit) error whose message names the file.
fn env_must_reject(name: &str, bytes: &[u8]) -> String {
    let dir = tempdir();
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    let a = load_with_report(&p).map(|_| ()).unwrap_err();
    let b = load_env(&p, &LoadOptions::default())
        .map(|_| ())
        .unwrap_err();
    for e in [&a, &b] {
        assert!(
            matches!(e.class(), ErrorClass::Input | ErrorClass::Unsupported),
            "{e}"
        );
        assert!(
            e.to_string().contains(name),
            "error does not name the file: {e}"
        );
    }
    a.to_string()
}

/// Parses `bytes` as the asset `name` and imports it; the first failing step must be an input
/// (or unsupported) error naming the file.
fn gltf_must_reject(name: &str, bytes: &[u8]) -> String {
    let path = Path::new("/nonexistent-shbake-fuzz").join(name);
    let e = match asset::parse(&path, bytes) {
        Err(e) => e,
        Ok(a) => match import::import(&a, None) {
            Err(e) => e,
            Ok(_) => panic!("{name}: malformed asset was accepted"),
        },
    };
    assert!(
        matches!(e.class(), ErrorClass::Input | ErrorClass::Unsupported),
        "{e}"
    );
    assert!(
        e.to_string().contains(name),
        "error does not name the file: {e}"
    );
    e.to_string()
}

/// A GLB container: 12-byte header, then (length, type, payload) chunks, lengths as given.
/// Deliberately not shbake's `export::glb`: it writes chunk lengths that contradict their
/// payloads, the malformed containers these tests need.
fn glb(chunks: &[(u32, u32, &[u8])]) -> Vec<u8> {
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend(0u32.to_le_bytes()); // patched below
    for (len, ty, data) in chunks {
        out.extend(len.to_le_bytes());
        out.extend(ty.to_le_bytes());
        out.extend(*data);
    }
    let n = out.len() as u32;
    out[8..12].copy_from_slice(&n.to_le_bytes());
    out
}

const JSON: u32 = 0x4E4F_534A;
const BIN: u32 = 0x004E_4942;

#[test]
fn glb_chunk_length_past_end_is_rejected() {
    let m = gltf_must_reject("a.glb", &glb(&[(u32::MAX, JSON, b"{}  ")]));
    assert!(m.contains("runs past the end"), "{m}");
}

#[test]
fn glb_truncated_chunk_header_is_rejected() {
    let mut b = glb(&[(4, JSON, br#"{}  "#)]);
    b.extend([1, 2, 3]);
    let n = b.len() as u32;
    b[8..12].copy_from_slice(&n.to_le_bytes());
    gltf_must_reject("b.glb", &b);
}

#[test]
fn gltf_accessor_past_buffer_end_is_rejected() {
    // One triangle whose POSITION accessor claims 1000 vertices of a 36-byte buffer.
    let json = br#"{"asset":{"version":"2.0"},
        "buffers":[{"byteLength":36}],
        "bufferViews":[{"buffer":0,"byteLength":36}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":1000,"type":"VEC3"}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
        "nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}],"scene":0}"#;
    let mut j = json.to_vec();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let b = glb(&[(j.len() as u32, JSON, &j), (36, BIN, &[0u8; 36])]);
    gltf_must_reject("c.glb", &b);
}

#[test]
fn hdr_header_claiming_huge_image_is_rejected_before_decoding() {
    // 2^29 pixels > MAX_PIXELS: refused from the header alone (no allocation, no pixel data).
    let m = env_must_reject(
        "huge.hdr",
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 16384 +X 32768\n",
    );
    assert!(!m.is_empty());
}

#[test]
fn hdr_truncated_pixel_data_is_rejected() {
    let mut b = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 8\n".to_vec();
    b.extend([128, 128, 128, 129].repeat(5)); // 5 of 32 pixels
    env_must_reject("trunc.hdr", &b);
}

#[test]
fn exr_magic_then_garbage_is_rejected() {
    let mut b = vec![0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0];
    b.extend(b"channels\0chlist\0\xff\xff\xff\x7f");
    env_must_reject("garbage.exr", &b);
}
