//! The three.js plugin (spec/EXT_sh_radiance_transfer/three) and the Babylon.js loader extension
//! (spec/EXT_sh_radiance_transfer/babylon) in headless Chromium, compared with shbake's CPU
//! preview: runs `node --test tests/browser/test.mjs` with this build's `shbake` binary (see that
//! file for what it checks; it prints the measured differences).
//!
//! Needs `node`, `npm ci` in tests/browser (three, @babylonjs/core, @babylonjs/loaders,
//! playwright-core) and tests/validator, and
//! `/usr/bin/chromium` (Debian's `chromium`). Without them the test skips with a message, unless
//! under CI ([`common::ci`]), where it fails; the Node test reads `CI` by the same rule and fails
//! on a missing browser there too.

use crate::common;
use std::path::Path;

/// [`common::skip_or_fail`] naming this test.
fn skip(why: &str) {
    common::skip_or_fail(&format!("the browser test: {why}"));
}

#[test]
fn three_and_babylon_plugins_match_cpu_preview_in_headless_chromium() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("tests/browser");
    let packages = [
        "playwright-core",
        "three",
        "@babylonjs/core",
        "@babylonjs/loaders",
    ];
    if packages
        .iter()
        .any(|p| !dir.join("node_modules").join(p).exists())
    {
        return skip("run `npm ci` in tests/browser");
    }
    // Unoptimised bakes are slow; the comparison does not need converged shadows.
    let samples: &[(&str, &std::ffi::OsStr)] = if cfg!(debug_assertions) {
        &[("BROWSER_TEST_SAMPLES", std::ffi::OsStr::new("64"))]
    } else {
        &[]
    };
    common::node_test("the browser test", &dir.join("test.mjs"), samples);
}
