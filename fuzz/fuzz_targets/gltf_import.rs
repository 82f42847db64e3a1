#![no_main]
//! bytes → `scene::asset::parse` (.glb if the input starts with `glTF`, else .gltf JSON) →
//! `scene::import::import`. Relative buffer URIs resolve against `$SHBAKE_FUZZ_BASE` (the
//! nightly script fills it with the corpus' small .bin files so .gltf seeds load), else against
//! a directory that does not exist, so only embedded (GLB BIN / data: URI) buffers are read.
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;

include!("common.rs");

fuzz_target!(|data: &[u8]| {
    install_hook();
    static BASE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    let base = BASE.get_or_init(|| {
        std::env::var_os("SHBAKE_FUZZ_BASE")
            .map_or_else(|| PathBuf::from("/nonexistent-shbake-fuzz"), PathBuf::from)
    });
    let name = if data.starts_with(b"glTF") {
        "input.glb"
    } else {
        "input.gltf"
    };
    if let Ok(asset) = shbake::scene::asset::parse(&base.join(name), data) {
        let _ = shbake::scene::import::import(&asset, None);
    }
});
