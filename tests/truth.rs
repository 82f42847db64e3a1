//! The ground truth (src/transfer/truth.rs) against closed forms: a white furnace, a plane under
//! a small sun of known irradiance, a vertex shut in a box; its visibility is the transfer's;
//! and the SH product converges to it as bands rise under a soft map.
//! `cargo test --release --test integration truth:: -- --nocapture` prints the measured numbers.

use crate::common::scene_of;
use glam::{DVec3, Vec3};
use shbake::env::{self, EnvMap};
use shbake::samples::{cuboid, plane};
use shbake::scene::Scene;
use shbake::transfer::truth::{ground_truth, Heuristic, Truth, TruthOptions};
use shbake::transfer::{self, TransferKind, TransferOptions};
use std::f64::consts::{FRAC_1_SQRT_2, PI};

fn truth_opts(samples: usize, heuristic: Heuristic) -> TruthOptions {
    TruthOptions {
        samples,
        seed: 5,
        heuristic,
    }
}

fn all_vertices(scene: &Scene) -> Vec<usize> {
    (0..scene.placements.iter().map(|p| p.positions.len()).sum()).collect()
}

/// Every channel of every vertex within 4 standard errors (plus `slack`) of `want`.
fn assert_near(truth: &Truth, want: [f64; 3], slack: f64, what: &str) {
    for (g, v) in truth.vertices.iter().zip(&truth.values) {
        for (c, ((r, s), w)) in v.radiance.iter().zip(v.std_error).zip(want).enumerate() {
            assert!(
                (r - w).abs() <= 4.0 * s + slack,
                "{what}: vertex {g} channel {c}: {r} vs {w} (σ {s:.2e})"
            );
        }
    }
}

/// White furnace: a constant environment L over an unoccluded plane shades to L, with both
/// heuristics, and the estimated error is small but not zero (the techniques disagree).
#[test]
fn white_furnace_gives_the_environment_radiance() {
    let scene = scene_of(vec![plane(1.0, 2)]);
    let l = [1.0, 0.5, 2.0];
    let map = EnvMap::constant(64, 32, l.map(|x| x as f32));
    for h in [Heuristic::Balance, Heuristic::Power] {
        let t =
            ground_truth(&scene, &map, &all_vertices(&scene), &truth_opts(2048, h)).expect("truth");
        assert_near(&t, l, 1e-12, &format!("{h:?}"));
        let v = t.values[4];
        println!("furnace {h:?}: {:?} ± {:?}", v.radiance, v.std_error);
        for (s, l) in v.std_error.iter().zip(l) {
            assert!(*s > 0.0 && *s < 0.01 * l, "{v:?}");
        }
    }
}

/// A plane facing up under a uniform sky L_s plus a sun of diameter 0.5° at elevation 45°
/// whose irradiance at normal incidence is E: S = L_s + E·cos 45°/π. The sun holds about half
/// of the map's power in about 2 of its 520 200 pixels, which cosine sampling alone would
/// almost never find.
#[test]
fn a_small_sun_at_45_degrees_adds_its_irradiance_times_cos_over_pi() {
    let (w, h) = (1020, 510);
    // Row 127 of 510 is centred on latitude 90° − 127.5·180°/510 = 45°.
    let sun = env::pixel_dir(w / 2 + 3, 127, w, h);
    assert!((sun.y - FRAC_1_SQRT_2).abs() < 1e-12, "{sun}");
    let (sky, e) = (0.2, 3.0);
    let cos_r = 0.25_f64.to_radians().cos();
    // The disc area-sampled by 16×16 sub-pixels, then scaled so that Σ L·ΔΩ = E exactly.
    let mut cover = vec![0.0_f64; w * h];
    let sub = 16;
    for row in 120..135 {
        for col in w / 2 - 5..w / 2 + 12 {
            let mut inside = 0;
            for sy in 0..sub {
                for sx in 0..sub {
                    let u = (col as f64 + (sx as f64 + 0.5) / sub as f64) / w as f64;
                    let v = 1.0 - (row as f64 + (sy as f64 + 0.5) / sub as f64) / h as f64;
                    inside += usize::from(env::uv_to_dir(u, v).dot(sun) >= cos_r);
                }
            }
            cover[row * w + col] = inside as f64 / (sub * sub) as f64;
        }
    }
    let power: f64 = (0..w * h)
        .map(|k| cover[k] * env::row_solid_angle(k / w, w, h))
        .sum();
    let disc = 2.0 * PI * (1.0 - cos_r);
    assert!((power / disc - 1.0).abs() < 0.02, "{power} vs {disc}");
    let map = EnvMap {
        width: w,
        height: h,
        data: cover
            .iter()
            .map(|&f| [(sky + e / power * f) as f32; 3])
            .collect(),
    };
    let want = sky + e * FRAC_1_SQRT_2 / PI;
    let scene = scene_of(vec![plane(1.0, 2)]);
    for heuristic in [Heuristic::Balance, Heuristic::Power] {
        let t =
            ground_truth(&scene, &map, &[0, 4, 8], &truth_opts(16384, heuristic)).expect("truth");
        println!(
            "sun {heuristic:?}: {:.5} ± {:.1e} (want {want:.5})",
            t.values[1].radiance[0], t.values[1].std_error[0]
        );
        // f32 pixels and the 0.5°-wide disc's spread of cos about cos 45°: below 1e-4 of S.
        assert_near(&t, [want; 3], 1e-4 * want, &format!("{heuristic:?}"));
        assert!(t.values[1].std_error[0] < 0.01 * want);
    }
}

/// A vertex shut inside a closed box sees nothing: exactly zero, with zero error, under the
/// sunny default sky; the box's own outward-facing vertices are lit.
#[test]
fn a_vertex_inside_a_closed_box_is_dark() {
    let mut inner = plane(0.2, 1);
    for p in &mut inner.positions {
        p.y = 0.1;
    }
    let scene = scene_of(vec![
        inner,
        cuboid(Vec3::new(-0.5, -0.5, -0.5), Vec3::new(0.5, 0.5, 0.5)),
    ]);
    let map = env::default_env(128, 64);
    let t = ground_truth(
        &scene,
        &map,
        &all_vertices(&scene),
        &truth_opts(512, Heuristic::Balance),
    )
    .expect("truth");
    for v in &t.values[..4] {
        assert_eq!(v.radiance, [0.0; 3], "{v:?}");
        assert_eq!(v.std_error, [0.0; 3], "{v:?}");
    }
    // The box's top face (+Y, the third pair of faces) sees the sky.
    assert!(t.values[4 + 8..4 + 12].iter().all(|v| v.radiance[0] > 0.1));
    assert!(t.rays > 0);
}

/// A ground plane with a box standing on it: contact shadows on both.
fn box_on_plane() -> Scene {
    scene_of(vec![
        plane(1.5, 6),
        cuboid(Vec3::new(-0.4, 0.0, -0.4), Vec3::new(0.4, 0.8, 0.4)),
    ])
}

fn shadowed(bands: usize, samples: usize) -> TransferOptions {
    TransferOptions {
        kind: TransferKind::Shadowed,
        bands,
        samples,
        seed: 3,
        ..TransferOptions::default()
    }
}

/// Under a constant environment one band is exact (Σ L_0·g_0 = L·∫V·cos/π dω), so the
/// shadowed transfer and the truth estimate the same integral: they agree to their noise,
/// which shows that the truth traces from the transfer's ray origins (a different offset or
/// crease nudge would change the contact-shadowed vertices). The truth is bit-identical on one
/// thread.
#[test]
fn the_truth_sees_the_transfers_occluders() {
    let scene = box_on_plane();
    let vertices = all_vertices(&scene);
    let map = EnvMap::constant(64, 32, [1.0; 3]);
    let opts = truth_opts(4096, Heuristic::Balance);
    let t = ground_truth(&scene, &map, &vertices, &opts).expect("truth");
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
        .install(|| ground_truth(&scene, &map, &vertices, &opts).expect("truth"));
    assert_eq!(t, one);
    let g = transfer::bake(&scene, &shadowed(1, 16384), &|_| {});
    let sh = env::project(&map, 1, 0.0);
    let err = t.error_of_transfer(&g, &sh, 1).expect("error");
    let shaded: Vec<f64> = g
        .coeffs
        .iter()
        .flatten()
        .map(|&g0| f64::from(g0) * sh.coeffs[0][0])
        .collect();
    let occluded = t.values.iter().filter(|v| v.radiance[0] < 0.95).count();
    println!(
        "truth vs 1-band transfer: {:.3e} (truth noise {:.3e}), {occluded} occluded vertices",
        err.relative_rms, err.noise
    );
    assert!(occluded >= 10, "{occluded}");
    assert!(err.relative_rms < 3.0 * err.noise + 1e-3, "{err:?}");
    for (k, v) in t.values.iter().enumerate() {
        assert!(
            (v.radiance[0] - shaded[k]).abs() <= 5.0 * v.std_error[0] + 2e-3,
            "vertex {k}: truth {} ± {:.1e}, transfer {}",
            v.radiance[0],
            v.std_error[0],
            shaded[k]
        );
    }
}

/// Under a soft map (a broad lobe over a dim sky) the SH product Σ_{i<n²} L_i·g_i approaches
/// the truth as bands rise: the error falls by more than 10× from 1 to 8 bands and to near the
/// combined noise at 8.
#[test]
fn sh_converges_to_the_truth_as_bands_rise_under_a_soft_map() {
    const BANDS: usize = 8;
    let scene = box_on_plane();
    let vertices = all_vertices(&scene);
    let s = DVec3::new(0.5, 0.7, 0.3).normalize();
    let map = EnvMap::from_fn(256, 128, |d| {
        [(0.2 + 2.0 * (4.0 * (d.dot(s) - 1.0)).exp()) as f32; 3]
    });
    let t = ground_truth(
        &scene,
        &map,
        &vertices,
        &truth_opts(16384, Heuristic::Balance),
    )
    .expect("truth");
    let g = transfer::bake(&scene, &shadowed(BANDS, 16384), &|_| {});
    let sh = env::project(&map, BANDS, 0.0);
    let errors: Vec<f64> = (1..=BANDS)
        .map(|n| t.error_of_transfer(&g, &sh, n).expect("error").relative_rms)
        .collect();
    let noise = t.error_of_transfer(&g, &sh, 1).expect("error").noise;
    println!("soft map, error vs truth by bands: {errors:.4?} (truth noise {noise:.2e})");
    assert!(errors[7] < errors[0] / 10.0, "{errors:?}");
    for n in 1..BANDS {
        assert!(
            errors[n] <= errors[n - 1] * 1.05 + 2.0 * noise,
            "{errors:?}"
        );
    }
    assert!(errors[7] < 0.01, "{errors:?}");
}

/// Bad input is an error naming the problem, not a panic.
#[test]
fn an_empty_map_or_a_missing_vertex_is_refused() {
    let scene = scene_of(vec![plane(1.0, 1)]);
    let opts = TruthOptions::default();
    let empty = EnvMap::constant(0, 0, [1.0; 3]);
    let e = ground_truth(&scene, &empty, &[0], &opts).expect_err("empty map");
    assert!(e.to_string().contains("empty"), "{e}");
    let map = EnvMap::constant(8, 4, [1.0; 3]);
    let e = ground_truth(&scene, &map, &[4], &opts).expect_err("vertex 4");
    assert!(e.to_string().contains("vertex 4"), "{e}");
}
