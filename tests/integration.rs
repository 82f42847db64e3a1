//! The integration tests: one test binary whose modules are the files in tests/, sharing the
//! helpers in tests/common. One binary links shbake and its dependencies once; a binary per file
//! would link them once per file, which dominates a cold `cargo test --release`.
//!
//! Cargo.toml sets `autotests = false`, so a new tests/*.rs file runs only once it is listed
//! here; `every_test_file_is_a_module` fails until it is. Run one file's tests with a filter on
//! its module path: `cargo test --release --test integration cli::`.

mod common;

mod accel;
mod accuracy;
mod adaptive;
mod browser;
mod buried;
mod cli;
mod corpus;
mod engine;
mod env;
mod env_layouts;
mod env_lights;
mod export;
mod fuzz_regressions;
mod gltf_crates;
mod gpu_instancing;
mod hostile;
mod ibl;
mod import;
mod instancing;
mod interreflection;
mod lights;
mod memory;
mod pipeline;
mod quantize;
mod render;
mod ringing;
mod rotation;
mod roundtrip;
mod sampling;
mod sh_basis;
mod shaders;
mod shard;
mod spec_vectors;
mod stability;
mod sun;
mod transfer;
mod truth;

/// Every tests/*.rs file besides this one is a module above (with `autotests = false` Cargo
/// would otherwise skip it without a word).
#[test]
fn every_test_file_is_a_module() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let this = include_str!("integration.rs");
    let mut missing = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("tests/") {
        let path = entry.expect("entry").path();
        let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        if path.extension().is_some_and(|e| e == "rs")
            && stem != "integration"
            && !this.lines().any(|l| l == format!("mod {stem};"))
        {
            missing.push(stem.to_string());
        }
    }
    assert!(
        missing.is_empty(),
        "tests/*.rs not listed as `mod` in tests/integration.rs: {missing:?}"
    );
}
