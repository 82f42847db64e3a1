//! Issue 7: work skipped where it cannot matter, adaptive sample and band counts, the report.

mod common;

use shbake::accel::Accel;
use shbake::bake::EnvInput;
use shbake::env::ShRgb;
use shbake::math::sequence::PointSet;
use shbake::scene::Scene;
use shbake::transfer::adaptive::{bake_adaptive, AdaptiveOptions};
use shbake::transfer::{self, Transfer, TransferKind, TransferOptions};
use std::path::Path;

fn sample_scene(dir: &Path) -> Scene {
    shbake::samples::write_sample_scene(dir, "scene").unwrap();
    let asset = shbake::scene::asset::read(&dir.join("scene.gltf")).unwrap();
    shbake::scene::import::import(&asset, None).unwrap()
}

fn default_sh(bands: usize) -> ShRgb {
    let e = EnvInput::default_env(512, 256).project(bands).unwrap();
    ShRgb {
        bands,
        coeffs: e.coefficients,
    }
}

/// Shaded RGB of every vertex (scene order).
fn shaded(t: &Transfer, env: &ShRgb) -> Vec<[f32; 3]> {
    let nc = t.channels * t.bands * t.bands;
    t.coeffs
        .iter()
        .flat_map(|c| c.chunks_exact(nc))
        .map(|g| transfer::radiance_channels(g, t.channels, env))
        .collect()
}

/// Relative RMS error √(Σ|a−r|²/Σ|r|²) over the vertices `pick` selects.
fn rel_rms(a: &[[f32; 3]], r: &[[f32; 3]], pick: impl Fn(usize) -> bool) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (v, (a, r)) in a.iter().zip(r).enumerate() {
        if pick(v) {
            for c in 0..3 {
                let (a, r) = (f64::from(a[c]), f64::from(r[c]));
                num += (a - r) * (a - r);
                den += r * r;
            }
        }
    }
    (num / den).sqrt()
}

#[test]
fn experiment() {
    let dir = tempfile::tempdir().unwrap();
    let scene = sample_scene(dir.path());
    let env = default_sh(3);
    let sub = |g: u64| g % 16 == 0;
    let o = |samples, sampler| TransferOptions {
        kind: TransferKind::Shadowed,
        bands: 3,
        samples,
        sampler,
        seed: 1,
        ..TransferOptions::default()
    };
    let t0 = std::time::Instant::now();
    let reference = transfer::bake_vertices(
        &scene,
        &TransferOptions {
            seed: 99,
            ..o(8192, PointSet::Sobol)
        },
        &sub,
        &|_| {},
    );
    eprintln!("reference {:.1}s", t0.elapsed().as_secs_f64());
    let r = shaded(&reference, &env);
    for (n, ps) in [
        (512, PointSet::Stratified),
        (512, PointSet::Sobol),
        (256, PointSet::Sobol),
        (128, PointSet::Sobol),
    ] {
        let t = transfer::bake(&scene, &o(n, ps), &|_| {});
        eprintln!(
            "fixed {n} {ps:?}: rays {} E {:.4}",
            t.rays,
            rel_rms(&shaded(&t, &env), &r, |v| sub(v as u64))
        );
    }
    for (tol, rel) in [(0.01, false), (0.015, false)] {
        let a = AdaptiveOptions {
            tolerance: tol,
            per_vertex_relative: rel,
            ..AdaptiveOptions::default()
        };
        let t = bake_adaptive(&scene, &o(0, PointSet::Sobol), &a, &[env.clone()], &|_| {});
        let st = shbake::transfer::adaptive::SampleStats::from_counts(&t.samples);
        eprintln!(
            "auto tol {tol} rel {rel}: rays {} pilot {} unconv {} E {:.4} {:?}",
            t.transfer.rays,
            t.pilot_rays,
            t.unconverged,
            rel_rms(&shaded(&t.transfer, &env), &r, |v| sub(v as u64)),
            st.histogram
        );
    }
}
