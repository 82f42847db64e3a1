//! Vertices buried in other geometry (`src/transfer/buried.rs`): how often the corpus has them,
//! and what the bake does with them on generated cases.
//!
//! The corpus table in docs/stability.md is printed by
//! `cargo test --release --test integration buried:: -- --nocapture`.

use crate::common::{self, corpus};
use glam::{DVec3, Vec3};
use shbake::env::{self, EnvMap};
use shbake::samples::{self, MeshData};
use shbake::scene::Scene;
use shbake::transfer::adaptive::{bake_adaptive, AdaptiveOptions};
use shbake::transfer::truth::{ground_truth, TruthOptions};
use shbake::transfer::{self, buried, sun, TransferKind, TransferOptions};

/// A box from `min` to `max` with flat normals whose four side faces (±X, ±Z) are split into
/// rows at the heights `cuts` (strictly inside (min.y, max.y)); top and bottom are one quad.
/// Counter-clockwise seen from outside.
fn cut_box(min: Vec3, max: Vec3, cuts: &[f32]) -> MeshData {
    let mut m = MeshData::default();
    let quad = |m: &mut MeshData, c: [Vec3; 4], n: Vec3| {
        let base = m.positions.len() as u32;
        m.positions.extend_from_slice(&c);
        m.normals.extend_from_slice(&[n; 4]);
        m.indices
            .extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
    };
    let mut ys = vec![min.y];
    ys.extend_from_slice(cuts);
    ys.push(max.y);
    // Side faces: (normal, the two corners along the face, in counter-clockwise order from
    // outside when going up).
    let (x0, x1, z0, z1) = (min.x, max.x, min.z, max.z);
    let sides = [
        (Vec3::X, (x1, z1), (x1, z0)),
        (Vec3::NEG_X, (x0, z0), (x0, z1)),
        (Vec3::Z, (x0, z1), (x1, z1)),
        (Vec3::NEG_Z, (x1, z0), (x0, z0)),
    ];
    for (n, a, b) in sides {
        for w in ys.windows(2) {
            let (lo, hi) = (w[0], w[1]);
            quad(
                &mut m,
                [
                    Vec3::new(a.0, lo, a.1),
                    Vec3::new(b.0, lo, b.1),
                    Vec3::new(b.0, hi, b.1),
                    Vec3::new(a.0, hi, a.1),
                ],
                n,
            );
        }
    }
    let top = [
        Vec3::new(x0, max.y, z0),
        Vec3::new(x0, max.y, z1),
        Vec3::new(x1, max.y, z1),
        Vec3::new(x1, max.y, z0),
    ];
    quad(&mut m, top, Vec3::Y);
    let bottom = [
        Vec3::new(x0, min.y, z0),
        Vec3::new(x1, min.y, z0),
        Vec3::new(x1, min.y, z1),
        Vec3::new(x0, min.y, z1),
    ];
    quad(&mut m, bottom, Vec3::NEG_Y);
    m
}

/// A 6 × 6 floor slab, 1 thick, its top at y = 0.
fn slab() -> MeshData {
    samples::cuboid(Vec3::new(-3.0, -1.0, -3.0), Vec3::new(3.0, 0.0, 3.0))
}

fn opts() -> TransferOptions {
    TransferOptions {
        kind: TransferKind::Shadowed,
        bands: 3,
        samples: 256,
        seed: 5,
        ..TransferOptions::default()
    }
}

/// Band-0 transfer of every side-face vertex of placement `p` at height `y` (±1e-6).
fn g0_at(scene: &Scene, t: &transfer::Transfer, p: usize, y: f32) -> Vec<f32> {
    let pl = &scene.placements[p];
    let nc = t.bands * t.bands;
    (0..pl.positions.len())
        .filter(|&v| (pl.positions[v].y - y).abs() < 1e-6 && pl.normals[v].y == 0.0)
        .map(|v| t.coeffs[p][v * nc])
        .collect()
}

fn mean(x: &[f32]) -> f32 {
    x.iter().sum::<f32>() / x.len() as f32
}

/// A unit box sunk halfway into a floor slab, its side faces cut at the heights `cuts`.
fn sunk_box(cuts: &[f32]) -> Scene {
    common::scene_of(vec![
        slab(),
        cut_box(Vec3::splat(-0.5), Vec3::splat(0.5), cuts),
    ])
}

/// A unit box sunk halfway into a floor slab: the side faces' bottom vertices lie inside the
/// slab, and without the rule their transfer is 0. Each is moved up its own side face out of
/// the slab, and its band-0 transfer is then close to that of the same side face's points just
/// above the floor line (the vertices at y = 0.02 of the same surface cut there).
#[test]
fn a_box_sunk_into_a_floor_takes_its_bottom_transfer_from_above_the_floor_line() {
    let scene = sunk_box(&[]);
    let census = buried::census(&scene, buried::REACH);
    // The 8 side-face bottom corners and the 4 bottom-face vertices are inside the slab. The
    // bottom face lies wholly inside, and so does the centroid of the one triangle of each side
    // face that a second bottom corner uses alone: only the 4 corners shared by both triangles
    // of their face reach a centroid above the floor line (at y = 1/6), through the slab's top
    // seen from below, and move.
    assert_eq!((census.inside, census.moved), (4, 4), "{census:?}");
    let t = transfer::bake(&scene, &opts(), &|_| {});
    let bottom = g0_at(&scene, &t, 1, -0.5);
    assert_eq!(bottom.len(), 8);

    let reference_scene = sunk_box(&[0.02]);
    let r = transfer::bake(&reference_scene, &opts(), &|_| {});
    // Two vertices per side face and row of quads meet there.
    let above = g0_at(&reference_scene, &r, 1, 0.02);
    assert_eq!(above.len(), 16);
    let (b, a) = (mean(&bottom), mean(&above));
    println!("sunk box: bottom side vertices g0 {bottom:?} (mean {b:.4}); just above the floor line mean {a:.4}");
    // The floor hides the lower half of a side face's hemisphere: g0 ≈ half the open 0.2821.
    assert!(a > 0.1, "reference {a}");
    let moved: Vec<f32> = bottom.iter().copied().filter(|&g| g > 0.01).collect();
    assert_eq!(moved.len(), 4, "{bottom:?}");
    for g in &moved {
        assert!(
            (g - a).abs() < 0.15 * a,
            "bottom {g} vs above the floor line {a}"
        );
    }
    // The enclosed corners keep the value they had: all rays blocked.
    assert!(bottom.iter().all(|&g| g > 0.01 || g == 0.0), "{bottom:?}");
}

/// The global indices of the box's side-face vertices at its bottom (y = −0.5) in
/// [`sunk_box`]`(&[])`: the 4 that the rule moves and the 4 that stay enclosed, told apart by
/// the shadowed bake.
fn sunk_corners(scene: &Scene, shadowed: &transfer::Transfer) -> (Vec<usize>, Vec<usize>) {
    let base = scene.placements[0].positions.len();
    let pl = &scene.placements[1];
    let nc = shadowed.bands * shadowed.bands;
    let (mut moved, mut enclosed) = (Vec::new(), Vec::new());
    for v in 0..pl.positions.len() {
        if pl.positions[v].y == -0.5 && pl.normals[v].y == 0.0 {
            if shadowed.coeffs[1][v * nc] > 0.01 {
                moved.push(base + v);
            } else {
                enclosed.push(base + v);
            }
        }
    }
    (moved, enclosed)
}

/// Every ray-traced estimate starts a moved vertex's rays at the same visible point
/// (`RayVertices`): on the sunk box, the adaptive and interreflected transfer, the disc light
/// and the ground truth all see light at the 4 moved corners, and none at the 4 enclosed ones.
#[test]
fn every_estimate_takes_a_moved_vertex_from_its_visible_point() {
    let scene = sunk_box(&[]);
    let shadowed = transfer::bake(&scene, &opts(), &|_| {});
    let (moved, enclosed) = sunk_corners(&scene, &shadowed);
    assert_eq!(
        (moved.len(), enclosed.len()),
        (4, 4),
        "{moved:?} {enclosed:?}"
    );
    let g0 = |t: &transfer::Transfer, g: usize| {
        let base = scene.placements[0].positions.len();
        t.coeffs[1][(g - base) * t.bands * t.bands * t.channels]
    };
    let map = EnvMap::constant(64, 32, [1.0; 3]);
    let inter = transfer::bake(
        &scene,
        &TransferOptions {
            kind: TransferKind::Interreflected,
            samples: 64,
            bounces: 1,
            ..opts()
        },
        &|_| {},
    );
    let adaptive = bake_adaptive(
        &scene,
        &opts(),
        &AdaptiveOptions::default(),
        &[env::project(&map, 3, 0.0)],
        &|_| {},
    )
    .transfer;
    // A disc of radius 90° around +Y: the upper sky, of which a side face sees a quarter.
    let disc = sun::bake(&scene, DVec3::Y, std::f64::consts::FRAC_PI_2, 64, 1, true);
    let truth_opts = TruthOptions {
        samples: 256,
        seed: 5,
        ..TruthOptions::default()
    };
    let corners: Vec<usize> = moved.iter().chain(&enclosed).copied().collect();
    let truth = ground_truth(&scene, &map, &corners, &truth_opts).expect("truth");
    for (k, &g) in corners.iter().enumerate() {
        let base = scene.placements[0].positions.len();
        let values = [
            ("shadowed", g0(&shadowed, g)),
            ("interreflected", g0(&inter, g)),
            ("adaptive", g0(&adaptive, g)),
            ("disc light", disc[1][g - base]),
            ("truth", truth.values[k].radiance[0] as f32),
        ];
        println!("corner {g}: {values:?}");
        for (what, x) in values {
            if moved.contains(&g) {
                assert!(x > 0.05, "{what} at moved corner {g}: {x}");
            } else {
                assert!(x.abs() < 1e-6, "{what} at enclosed corner {g}: {x}");
            }
        }
    }
}

/// A thin wall standing on a floor slab, its base 1e-3 below the slab's top (the overlap
/// modellers leave to avoid a crack): the base vertices of its long faces must not be dark
/// compared with the row of vertices 0.1 higher; without the rule they are 0.
#[test]
fn a_wall_standing_on_a_floor_is_not_dark_at_its_base() {
    for sink in [0.0_f32, 1e-3] {
        let wall = cut_box(
            Vec3::new(-1.0, -sink, -0.05),
            Vec3::new(1.0, 1.5, 0.05),
            &[0.1, 0.2],
        );
        let scene = common::scene_of(vec![slab(), wall]);
        let census = buried::census(&scene, buried::REACH);
        let t = transfer::bake(&scene, &opts(), &|_| {});
        let base = g0_at(&scene, &t, 1, -sink);
        let higher = g0_at(&scene, &t, 1, 0.1);
        let (b, h) = (mean(&base), mean(&higher));
        println!(
            "wall sunk {sink}: {census:?}; base g0 min {:.4} mean {b:.4}; at 0.1 mean {h:.4}",
            base.iter().copied().fold(f32::INFINITY, f32::min)
        );
        assert!(h > 0.1, "{h}");
        for g in &base {
            assert!(*g > 0.8 * h, "base {g} vs 0.1 higher {h} (sunk {sink})");
        }
    }
}

/// FNV-1a over the bits of every coefficient of a transfer.
fn hash(t: &transfer::Transfer) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325_u64;
    for c in t.coeffs.iter().flatten() {
        for b in c.to_bits().to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// A box standing on a slab and a sphere above it: the box's bottom face starts its rays a hair
/// inside the slab, but its triangles lie on the slab and cross nothing, so no ray start
/// changes and the bake keeps the bits it had before the rule. The hashes pin those
/// bits, for shadowed and interreflected transfer. (A change of the sampler, the seeding or
/// the tracer changes them too: then re-record them, after checking that `moved` is still 0.)
#[test]
fn an_ordinary_scene_bakes_the_same_bits_as_without_the_rule() {
    let scene = common::scene_of(vec![
        slab(),
        cut_box(Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 1.0, 0.5), &[0.5]),
        samples::sphere(Vec3::new(1.2, 1.0, 0.3), 0.4, 12),
    ]);
    let census = buried::census(&scene, buried::REACH);
    assert_eq!((census.inside, census.moved), (0, 0), "{census:?}");
    let shadowed = transfer::bake(&scene, &opts(), &|_| {});
    let inter = transfer::bake(
        &scene,
        &TransferOptions {
            kind: TransferKind::Interreflected,
            samples: 64,
            bounces: 2,
            ..opts()
        },
        &|_| {},
    );
    let got = (hash(&shadowed), hash(&inter));
    println!("ordinary scene hashes {:#018x} {:#018x}", got.0, got.1);
    assert_eq!(got, (GOLDEN_SHADOWED, GOLDEN_INTERREFLECTED));
}

const GOLDEN_SHADOWED: u64 = 0x13be_554e_7198_78b3;
const GOLDEN_INTERREFLECTED: u64 = 0xc358_03c0_ef9c_cd15;

/// What the rule finds in every corpus model, with the buried test at four probe reaches (the
/// table in docs/stability.md). Only the buried test depends on the reach, and it is not
/// monotone in it (a longer normal ray may find the front face that clears a vertex). Models
/// without interpenetrating parts move nothing.
#[test]
fn corpus_buried_vertices() {
    let Some(corpus) = corpus() else { return };
    let dir = corpus.join("models");
    let reaches = [1.0 / 64.0, 1.0 / 16.0, buried::REACH, 1.0];
    println!(
        "| asset | vertices | crossed | inside | buried (1/4) | moved at reach 1/64 | 1/16 | 1/4 (default) | 1 |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut total = 0;
    for rel in common::list(&dir) {
        if !(rel.ends_with(".gltf") || rel.ends_with(".glb")) {
            continue;
        }
        let path = dir.join(&rel);
        let Ok(asset) = shbake::scene::asset::read(&path) else {
            continue;
        };
        let Ok(scene) = shbake::scene::import::import(&asset, None) else {
            continue;
        };
        let row: Vec<buried::Census> = reaches.iter().map(|&r| buried::census(&scene, r)).collect();
        let c = row[2];
        for r in &row {
            assert_eq!(
                (r.vertices, r.crossed, r.inside),
                (c.vertices, c.crossed, c.inside)
            );
            assert!(
                r.moved <= r.buried && r.buried <= r.inside && r.inside <= r.crossed,
                "{rel}: {r:?}"
            );
        }
        if rel.starts_with("Box") || rel.starts_with("Fox") || rel.starts_with("OrientationTest") {
            assert_eq!(c.crossed, 0, "{rel}");
        }
        println!(
            "| `{rel}` | {} | {} | {} | {} | {} | {} | {} | {} |",
            c.vertices,
            c.crossed,
            c.inside,
            c.buried,
            row[0].moved,
            row[1].moved,
            row[2].moved,
            row[3].moved
        );
        total += 1;
    }
    assert!(total >= 20, "only {total} corpus models imported");
}
