//! The bake through the asset pipeline: runs `node --test tests/pipeline/test.mjs` with this
//! build's `shbake` (it bakes corpus assets, runs every glTF-Transform step with the
//! EXT_sh_radiance_transfer extension of spec/EXT_sh_radiance_transfer/gltf-transform, and
//! gltfpack, and checks the coefficients vertex by vertex and the pictures `shbake render` and the
//! three.js plugin draw of the outputs; see that file), then runs the Khronos glTF-Validator and
//! `shbake inspect` on every file it lists in its manifest.
//!
//! Needs `node`, `npm ci` in tests/pipeline (@gltf-transform/cli, gltfpack) and tests/validator,
//! and the corpus. Without them the test skips with a message, unless under CI
//! ([`common::ci`]), where it fails; the Node test reads `CI` by the same rule. The three.js
//! renders also need `npm ci` in tests/browser and `/usr/bin/chromium`: without them the Node
//! test leaves those renders out with a message, and fails under CI.

use crate::common;
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::Path;

/// [`common::skip_or_fail`] naming this test.
fn skip(why: &str) {
    common::skip_or_fail(&format!("the pipeline test: {why}"));
}

/// Warning codes (severity 1) of a validator report, without the unknown-extension notice.
fn warning_codes(report: &Value) -> BTreeSet<String> {
    common::messages(report, 1)
        .into_iter()
        .map(|(c, _)| c)
        .filter(|c| c != "UNSUPPORTED_EXTENSION")
        .collect()
}

#[test]
fn the_bake_survives_gltf_transform_steps_and_gltfpack_before_the_bake() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("tests/pipeline");
    if !dir.join("node_modules/@gltf-transform/cli").exists()
        || !dir.join("node_modules/gltfpack").exists()
    {
        return skip("run `npm ci` in tests/pipeline");
    }
    if common::corpus().is_none() {
        return;
    }
    let out = common::tempdir();
    let Some(stdout) = common::node_test(
        "the pipeline test",
        &dir.join("test.mjs"),
        &[("PIPELINE_OUT", out.path().as_os_str())],
    ) else {
        return;
    };
    assert!(
        stdout.lines().any(|l| l == "# skipped 0"),
        "the Node run skipped tests:\n{stdout}"
    );

    // Every file the steps wrote: zero validator errors, no warning its input did not have, and
    // `shbake inspect` lists its baked primitives. Two at a time (two cores).
    let manifest: Vec<Value> = serde_json::from_slice(
        &std::fs::read(out.path().join("manifest.json")).expect("manifest.json"),
    )
    .expect("manifest JSON");
    assert!(
        manifest.len() >= 30,
        "only {} outputs listed",
        manifest.len()
    );
    if !root
        .join("tests/validator/node_modules/gltf-validator")
        .exists()
    {
        return skip("glTF-Validator not installed: run `npm ci` in tests/validator");
    }
    let (even, odd): (Vec<_>, Vec<_>) = manifest.iter().enumerate().partition(|(i, _)| i % 2 == 0);
    std::thread::scope(|s| {
        for half in [even, odd] {
            s.spawn(move || half.into_iter().for_each(|(_, e)| check_output(e)));
        }
    });
}

/// Validator and `shbake inspect` checks of one manifest entry (see the test above).
fn check_output(entry: &Value) {
    let file = Path::new(entry["file"].as_str().expect("file"));
    let reference = Path::new(entry["reference"].as_str().expect("reference"));
    let primitives = entry["primitives"].as_u64().expect("primitives");
    let Some(report) = common::validator_report(file) else {
        return;
    };
    let errors = common::messages(&report, 0);
    assert!(
        errors.is_empty() && report["issues"]["numErrors"] == 0,
        "{}: validator errors:\n{errors:?}",
        file.display()
    );
    let warnings = warning_codes(&report);
    if !warnings.is_empty() {
        let Some(before) = common::validator_report(reference) else {
            return;
        };
        let had = warning_codes(&before);
        let new: Vec<&String> = warnings.difference(&had).collect();
        assert!(
            new.is_empty(),
            "{}: warnings its input {} does not have: {new:?}",
            file.display(),
            reference.display()
        );
    }
    let inspect = common::shbake(&[std::ffi::OsStr::new("inspect"), file.as_os_str()]);
    assert_eq!(inspect.code, 0, "{}: {}", file.display(), inspect.stderr);
    assert!(
        inspect
            .stdout
            .lines()
            .any(|l| l == format!("primitives: {primitives}")),
        "{}: shbake inspect does not list {primitives} primitives:\n{}",
        file.display(),
        inspect.stdout
    );
}
