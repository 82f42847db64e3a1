// Shared by the fuzz targets (included with `include!`, not a module crate).
//
// `env::load` runs the image/exr decoders under `catch_unwind` (a decoder panic becomes an
// `Error::Invalid`), so libFuzzer's abort-on-panic hook would flag panics that shbake handles on
// purpose. The hook installed here aborts only on panics raised outside third-party crates
// (i.e. in shbake itself, or in std on behalf of shbake code); set SHBAKE_FUZZ_STRICT=1 to abort
// on every panic, including caught decoder panics (useful for reporting upstream bugs).

use std::sync::Once;

fn install_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let strict = std::env::var_os("SHBAKE_FUZZ_STRICT").is_some();
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let third_party = info
                .location()
                .is_some_and(|l| l.file().contains("/.cargo/registry/"));
            if strict || !third_party {
                default(info);
                std::process::abort();
            }
        }));
    });
}

/// Writes `data` to a per-process scratch file with extension `ext` (the env loader is
/// path-based; tmpfs keeps this cheap) and returns its path.
#[allow(dead_code)] // unused by gltf_import
fn scratch(ext: &str, data: &[u8]) -> std::path::PathBuf {
    let dir = if std::path::Path::new("/dev/shm").is_dir() {
        std::path::PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let p = dir.join(format!("shbake-fuzz-{}.{ext}", std::process::id()));
    std::fs::write(&p, data).expect("write scratch file");
    p
}
