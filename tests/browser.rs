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
use std::process::Command;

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
    let mut cmd = Command::new("node");
    cmd.arg("--test")
        .arg("--test-reporter=tap")
        .arg(dir.join("test.mjs"))
        .current_dir(root)
        .env("SHBAKE_BIN", env!("CARGO_BIN_EXE_shbake"));
    if cfg!(debug_assertions) {
        // Unoptimised bakes are slow; the comparison does not need converged shadows.
        cmd.env("BROWSER_TEST_SAMPLES", "64");
    }
    let out = match cmd.output() {
        Ok(o) => o,
        Err(e) => return skip(&format!("cannot run node ({e})")),
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Shown with --nocapture, and on failure: the per-case differences and any skip reason.
    println!("{stdout}");
    eprintln!("{stderr}");
    assert!(
        out.status.success(),
        "node --test tests/browser/test.mjs failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    // The Node runner's summary must show passing tests, none failed.
    assert!(
        stdout
            .lines()
            .any(|l| l.starts_with("# pass ") && l != "# pass 0"),
        "no passing test in the Node run:\n{stdout}"
    );
    assert!(stdout.lines().any(|l| l == "# fail 0"), "{stdout}");
}
