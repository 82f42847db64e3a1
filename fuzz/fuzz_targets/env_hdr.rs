#![no_main]
//! bytes → temp file `*.hdr` → `env::load_with_report` and `env::load_env` (layout detection).
use libfuzzer_sys::fuzz_target;

include!("common.rs");

fuzz_target!(|data: &[u8]| {
    install_hook();
    let p = scratch("hdr", data);
    let _ = shbake::env::load::load_with_report(&p);
    let _ = shbake::env::load::load_env(&p, &Default::default());
});
