//! `--max-memory` and the peak-memory estimate (resource bounds before allocation).
//!
//! The estimate must be an upper bound of the real peak resident set (VmHWM, which the binary
//! prints after a bake on Linux) without being uselessly loose, and a limit below it must refuse
//! the bake before it starts: exit 3, a message naming the file and the estimate, no output.

use crate::common::{self, assert_fails, shbake};
use glam::Vec3;
use shbake::memory::{estimate, format_size, parse_size, Footprint};
use shbake::samples::{self, write_glb};
use shbake::transfer::{TransferKind, TransferOptions};
use std::path::Path;

/// Parses "memory: peak 51.0 MiB, estimated 60.5 MiB (…)" into (peak, estimate) in bytes.
fn memory_line(stderr: &str) -> Option<(u64, u64)> {
    let line = stderr.lines().find(|l| l.starts_with("memory: peak "))?;
    let rest = &line["memory: peak ".len()..];
    let (peak, rest) = rest.split_once(", estimated ")?;
    let est = rest.split(" (").next()?;
    Some((
        parse_size(&peak.replace(' ', ""))?,
        parse_size(&est.replace(' ', ""))?,
    ))
}

/// Bakes `input` into `out` with `extra` options and asserts the printed estimate bounds the
/// printed measured peak from above, by less than `factor`.
fn assert_estimate_bounds_peak(input: &Path, out: &Path, extra: &[&str], factor: f64) {
    let label = format!("{} {extra:?}", input.display());
    let mut args = vec![
        "bake".to_string(),
        input.display().to_string(),
        "-o".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let run = shbake(&args);
    assert_eq!(run.code, 0, "{label}: {}", run.stderr);
    let (peak, est) = memory_line(&run.stderr).expect("memory line");
    eprintln!(
        "{label}: peak {} estimate {} ({:.2}×)",
        format_size(peak),
        format_size(est),
        est as f64 / peak as f64
    );
    assert!(est >= peak, "{label}: estimate {est} below the peak {peak}");
    assert!(
        (est as f64) < factor * peak as f64,
        "{label}: estimate {est} more than {factor}× the peak {peak}"
    );
}

/// A sphere of about 2·rings² triangles as .glb.
fn sphere_glb(dir: &Path, rings: u32) -> std::path::PathBuf {
    let path = dir.join(format!("sphere-{rings}.glb"));
    let mesh = samples::sphere(Vec3::ZERO, 1.0, rings);
    write_glb(&path, &[("sphere", mesh, [0.8, 0.8, 0.8, 1.0])]).expect("write sphere");
    path
}

#[test]
fn sizes_parse_and_print() {
    assert_eq!(parse_size("1048576"), Some(1 << 20));
    assert_eq!(parse_size("8G"), Some(8 << 30));
    assert_eq!(parse_size("8GiB"), Some(8 << 30));
    assert_eq!(parse_size("512mb"), Some(512 << 20));
    assert_eq!(parse_size("1.5k"), Some(1536));
    assert_eq!(parse_size(" 2 T "), Some(2 << 40));
    for bad in ["", "G", "-1G", "1Q", "1.2.3M", "nan", "1e99999"] {
        assert_eq!(parse_size(bad), None, "{bad:?}");
    }
    assert_eq!(format_size(900), "900 B");
    assert_eq!(format_size(1536), "1.5 KiB");
    assert_eq!(format_size(3 << 30), "3.0 GiB");
    // What format_size prints, parse_size reads back (to its rounding).
    for b in [1_u64, 1000, 123_456, 9_876_543_210] {
        let back = parse_size(&format_size(b).replace(' ', "")).expect("parse");
        assert!(
            (back as f64 - b as f64).abs() <= 0.05 * b as f64 + 1.0,
            "{b} → {back}"
        );
    }
}

#[test]
fn estimate_grows_with_the_work() {
    let fp = Footprint {
        vertices: 100_000,
        triangles: 200_000,
        input_bytes: 5 << 20,
        env_pixels: 1 << 20,
        environments: 1,
        texture_pixels: 0,
        largest_texture_pixels: 0,
    };
    let o = |kind, bands, samples| TransferOptions {
        kind,
        bands,
        samples,
        ..TransferOptions::default()
    };
    let un = estimate(&fp, &o(TransferKind::Unshadowed, 3, 512)).total();
    let sh = estimate(&fp, &o(TransferKind::Shadowed, 3, 512)).total();
    let sh6 = estimate(&fp, &o(TransferKind::Shadowed, 6, 512)).total();
    let ir = estimate(&fp, &o(TransferKind::Interreflected, 3, 512)).total();
    let ir_more = estimate(&fp, &o(TransferKind::Interreflected, 3, 1024)).total();
    assert!(un < sh && sh < sh6 && sh < ir && ir < ir_more);
    // Shadowed transfer needs no per-sample storage; interreflection keeps up to one hit per ray.
    assert_eq!(
        sh,
        estimate(&fp, &o(TransferKind::Shadowed, 3, 4096)).total()
    );
    assert_eq!(
        ir_more - ir,
        100_000 * 512 * shbake::transfer::HIT_BYTES as u64
    );
    // Absurd sizes saturate instead of overflowing.
    let huge = Footprint {
        vertices: u64::MAX / 2,
        triangles: u64::MAX / 2,
        ..fp
    };
    assert_eq!(
        estimate(&huge, &o(TransferKind::Interreflected, 20, 1 << 24)).total(),
        u64::MAX
    );
}

/// The estimate bounds the measured peak from above, within a factor (Linux only: the binary
/// reads its peak from /proc/self/status).
#[test]
fn estimate_bounds_the_measured_peak() {
    if !Path::new("/proc/self/status").exists() {
        eprintln!("skipping: no /proc/self/status to read the peak resident set from");
        return;
    }
    let dir = common::tempdir();
    let input = sphere_glb(dir.path(), 300); // 180k triangles
    let out = dir.path().join("out.glb");
    let cases: [(&[&str], f64); 4] = [
        (&["--transfer", "unshadowed"], 2.0),
        (&["--transfer", "shadowed", "--samples", "16"], 2.0),
        (
            &["--transfer", "shadowed", "--samples", "16", "--bands", "6"],
            2.0,
        ),
        // The hit store is sized for every ray hitting; a convex sphere's rays all escape.
        (
            &[
                "--transfer",
                "interreflected",
                "--samples",
                "16",
                "--bounces",
                "1",
            ],
            4.0,
        ),
    ];
    for (extra, factor) in cases {
        assert_estimate_bounds_peak(&input, &out, extra, factor);
    }
}

/// The same bound on real assets: a large mesh (ReciprocatingSaw) and a textured one whose
/// albedo textures dominate an interreflected bake (DamagedHelmet).
#[test]
fn estimate_bounds_the_peak_on_corpus_assets() {
    if !Path::new("/proc/self/status").exists() {
        eprintln!("skipping: no /proc/self/status to read the peak resident set from");
        return;
    }
    let Some(corpus) = common::corpus() else {
        common::skip_or_fail("../shared/corpus (memory estimate on corpus assets)");
        return;
    };
    let dir = common::tempdir();
    let out = dir.path().join("out.glb");
    for (model, factor) in [
        ("ReciprocatingSaw/glTF-Binary/ReciprocatingSaw.glb", 2.5),
        ("DamagedHelmet/glTF-Binary/DamagedHelmet.glb", 2.5),
    ] {
        let input = corpus.join("models").join(model);
        for transfer in ["shadowed", "interreflected"] {
            let extra = ["--transfer", transfer, "--samples", "16", "--bounces", "1"];
            assert_estimate_bounds_peak(&input, &out, &extra, factor);
        }
    }
}

#[test]
fn a_limit_below_the_estimate_refuses_before_baking() {
    let dir = common::tempdir();
    let input = sphere_glb(dir.path(), 40);
    let out = dir.path().join("out.glb");
    let args = [
        "bake",
        input.to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
        "--max-memory",
        "1M",
    ];
    let run = shbake(&args);
    assert_fails(
        &run,
        &args,
        3,
        &["sphere-40.glb", "estimated", "--max-memory"],
    );
    assert!(!out.exists(), "no output after a refused bake");
    // The same bake under a sufficient limit, and with none, succeeds.
    for limit in ["1G", "none"] {
        let run = shbake(&[
            "bake",
            input.to_str().expect("utf-8"),
            "-o",
            out.to_str().expect("utf-8"),
            "--max-memory",
            limit,
        ]);
        assert_eq!(run.code, 0, "--max-memory {limit}: {}", run.stderr);
    }
    // A malformed size is a usage error.
    let bad = [
        "bake",
        input.to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
        "--max-memory",
        "lots",
    ];
    let run = shbake(&bad);
    assert_fails(&run, &bad, 2, &["--max-memory", "lots"]);
}
