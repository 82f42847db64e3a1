//! The shadowed transfer of a disc light (`transfer::sun`): closed forms on an open plane, the
//! position of a box's shadow edge, thread independence, and the unshadowed light as a function
//! of the normal.
//!
//! Run: `cargo test --release --test integration sun:: -- --nocapture`

use crate::common::scene_of;
use glam::{DVec3, Vec3};
use shbake::samples::{cuboid, MeshData};
use shbake::transfer::sun;

/// A strip along x from `x0` to `x1` at y = 0 (facing +Y), `n` vertex pairs at z = ±0.05.
fn strip(x0: f32, x1: f32, n: usize) -> MeshData {
    let mut m = MeshData::default();
    for k in 0..n {
        let x = x0 + (x1 - x0) * k as f32 / (n - 1) as f32;
        for z in [-0.05f32, 0.05] {
            m.positions.push(Vec3::new(x, 0.0, z));
            m.normals.push(Vec3::Y);
        }
    }
    for k in 0..n as u32 - 1 {
        let (a, b, c, d) = (2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3);
        m.indices.extend([a, b, c, c, b, d]);
    }
    m
}

const ALPHA_DEG: f64 = 0.5;

fn sun_at(elevation_deg: f64) -> DVec3 {
    let e = elevation_deg.to_radians();
    DVec3::new(e.cos(), e.sin(), 0.0)
}

/// An open plane under a 0.5° sun at 45°: t = (1 + cos α)/2 · cos 45°/π at every vertex, which
/// is cos 45°/π to 2·10⁻⁵.
#[test]
fn open_plane_matches_the_closed_form() {
    let scene = scene_of(vec![shbake::samples::plane(2.0, 8)]);
    let alpha = ALPHA_DEG.to_radians();
    let t = sun::bake(&scene, sun_at(45.0), alpha, 64, 1, true);
    let exact = sun::unoccluded(DVec3::Y, sun_at(45.0), alpha);
    assert!((exact * std::f64::consts::PI / 45f64.to_radians().cos() - 1.0).abs() < 2e-5);
    for &v in &t[0] {
        assert!((f64::from(v) / exact - 1.0).abs() < 1e-4, "{v} vs {exact}");
    }
}

/// A unit box on the floor under a sun at 45° from +X casts its shadow toward −X: the floor is
/// dark between the box (x = −0.5) and the top edge's projection x = −1.5, lit beyond, and the
/// penumbra (≈ 2α·√2 ≈ 0.025 wide there) is centred on x = −1.5.
#[test]
fn a_box_shadow_ends_where_its_top_edge_projects() {
    let floor = strip(-1.7, -0.55, 231); // 0.005 apart
    let xs: Vec<f32> = floor.positions.iter().step_by(2).map(|p| p.x).collect();
    let scene = scene_of(vec![
        floor,
        cuboid(Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 1.0, 0.5)),
    ]);
    let alpha = ALPHA_DEG.to_radians();
    let t = sun::bake(&scene, sun_at(45.0), alpha, 256, 3, true);
    let open = sun::unoccluded(DVec3::Y, sun_at(45.0), alpha) as f32;
    let at = |x: f32| {
        let k = xs.iter().position(|&v| (v - x).abs() < 0.0026).unwrap();
        t[0][2 * k] / open
    };
    for x in [-1.2, -1.0, -0.8] {
        assert!(at(x) < 0.01, "x = {x}: {}", at(x));
    }
    for x in [-1.7, -1.6, -1.55] {
        assert!((at(x) - 1.0).abs() < 0.01, "x = {x}: {}", at(x));
    }
    // Where the light is half blocked.
    let half = xs
        .windows(2)
        .enumerate()
        .find(|(k, _)| t[0][2 * k] / open >= 0.5 && t[0][2 * k + 2] / open < 0.5)
        .map(|(_, w)| (w[0] + w[1]) / 2.0)
        .expect("a shadow edge");
    println!("shadow edge at x = {half} (closed form −1.5)");
    assert!((half + 1.5).abs() < 0.01, "{half}");
    // The penumbra is soft: some vertex lies strictly between lit and dark.
    assert!(t[0].iter().any(|&v| v / open > 0.1 && v / open < 0.9));
}

#[test]
fn the_light_transfer_does_not_depend_on_threads() {
    let scene = scene_of(vec![
        strip(-2.0, 2.0, 101),
        cuboid(Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 1.0, 0.5)),
    ]);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| sun::bake(&scene, sun_at(30.0), 0.01, 64, 5, true))
    };
    assert_eq!(run(1), run(2));
}

/// Unshadowed, t depends on the normal alone: vertices with equal normals anywhere get the same
/// bits (so translated instances can share a baked mesh), the closed form where the disc is
/// above the horizon, 0 below it, and between them a value within the lattice's error of the
/// integral, which falls from the closed form towards 0 across the horizon band.
#[test]
fn unshadowed_light_values_are_a_function_of_the_normal() {
    let alpha = 0.2_f64;
    let dir = sun_at(30.0);
    let mut m = MeshData::default();
    // Normals at angles θ from the sun across the horizon band, each at two far-apart positions.
    let angles: Vec<f64> = (0..=40)
        .map(|k| (60.0 + k as f64 * 1.5_f64).to_radians())
        .collect();
    let normal = |th: f64| {
        let (s, c) = (th + 30f64.to_radians()).sin_cos();
        Vec3::new(c as f32, s as f32, 0.0)
    };
    for (k, &th) in angles.iter().enumerate() {
        let n = normal(th);
        for x in [-10.0 - k as f32, 7.0 + 3.0 * k as f32] {
            let p = Vec3::new(x, 0.0, 0.0);
            m.positions
                .extend([p, p + Vec3::Z * 0.01, p + Vec3::X * 0.01]);
            m.normals.extend([n, n, n]);
            let b = m.positions.len() as u32 - 3;
            m.indices.extend([b, b + 1, b + 2]);
        }
    }
    let scene = scene_of(vec![m]);
    let t = &sun::bake(&scene, dir, alpha, 64, 9, false)[0];
    let mut previous = f32::INFINITY;
    for (k, &th) in angles.iter().enumerate() {
        let v = &t[6 * k..6 * k + 6];
        assert!(
            v.iter().all(|&x| x.to_bits() == v[0].to_bits()),
            "θ = {th}: {v:?}"
        );
        let cos = th.cos();
        if cos >= alpha.sin() {
            let exact = sun::unoccluded(normal(th).as_dvec3().normalize(), dir, alpha);
            assert!(
                (f64::from(v[0]) - exact).abs() < 1e-7,
                "θ = {th}: {} vs {exact}",
                v[0]
            );
        } else if cos <= -alpha.sin() {
            assert_eq!(v[0], 0.0);
        } else {
            assert!(
                v[0] >= 0.0 && v[0] <= previous + 1e-4,
                "θ = {th}: {} after {previous}",
                v[0]
            );
        }
        previous = v[0];
    }
}
