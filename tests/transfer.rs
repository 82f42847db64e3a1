//! Ray tracing (`accel`) and transfer baking (`transfer`) against closed forms, on generated
//! meshes (no glTF): icospheres, planes and boxes built here.

use glam::{DVec3, Vec3};
use shbake::accel::Accel;
use shbake::env::ShRgb;
use shbake::math::sequence::Rng;
use shbake::math::sh::{self, Basis};
use shbake::scene::{Placement, Scene};
use shbake::transfer::{self, Transfer, TransferKind, TransferOptions, DEFAULT_SAMPLES};
use std::f64::consts::PI;

/// y_0^0 = 1/(2√π).
const Y00: f64 = 0.282_094_791_773_878_14;

// ---------------------------------------------------------------------------------------------
// Mesh generators
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Default)]
struct Mesh {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
}

impl Mesh {
    fn placement(self) -> Placement {
        Placement {
            node: 0,
            mesh: 0,
            primitive: 0,
            instance: None,
            positions: self.positions,
            normals: self.normals,
            triangles: self.triangles,
            unweld: None,
            material: None,
        }
    }

    /// p ↦ p·scale + offset (normals unchanged: uniform scale).
    fn transformed(mut self, scale: f32, offset: Vec3) -> Mesh {
        for p in &mut self.positions {
            *p = *p * scale + offset;
        }
        self
    }
}

/// Unit icosphere with a vertex at each pole (0, ±1, 0); normals are the exact sphere normals.
/// Every vertex lies on the sphere, so the polyhedron is convex and each vertex's radial plane
/// supports it.
fn icosphere(subdivisions: usize) -> Mesh {
    let (y, r) = (1.0 / 5f64.sqrt(), 2.0 / 5f64.sqrt());
    let mut pos: Vec<DVec3> = vec![DVec3::Y];
    for k in 0..5 {
        let a = 2.0 * PI * k as f64 / 5.0;
        pos.push(DVec3::new(r * a.cos(), y, r * a.sin()));
    }
    for k in 0..5 {
        let a = 2.0 * PI * (k as f64 + 0.5) / 5.0;
        pos.push(DVec3::new(r * a.cos(), -y, r * a.sin()));
    }
    pos.push(-DVec3::Y);
    let mut tris: Vec<[u32; 3]> = Vec::new();
    for k in 0..5u32 {
        let (u0, u1) = (1 + k, 1 + (k + 1) % 5);
        let (l0, l1) = (6 + k, 6 + (k + 1) % 5);
        tris.push([0, u1, u0]);
        tris.push([u0, u1, l0]);
        tris.push([u1, l1, l0]);
        tris.push([11, l0, l1]);
    }
    for _ in 0..subdivisions {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::new();
        let mut midpoint = |a: u32, b: u32, pos: &mut Vec<DVec3>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                pos.push(((pos[a as usize] + pos[b as usize]) * 0.5).normalize());
                pos.len() as u32 - 1
            })
        };
        for [a, b, c] in tris {
            let ab = midpoint(a, b, &mut pos);
            let bc = midpoint(b, c, &mut pos);
            let ca = midpoint(c, a, &mut pos);
            next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        tris = next;
    }
    Mesh {
        positions: pos.iter().map(|p| p.as_vec3()).collect(),
        normals: pos.iter().map(|p| p.as_vec3()).collect(),
        triangles: tris,
    }
}

/// A square grid in the plane through `origin` spanned by `u` and `v` (cells × cells quads,
/// vertices origin + i/cells·u + j/cells·v), normal `normal` at every vertex.
fn grid(origin: Vec3, u: Vec3, v: Vec3, cells: u32, normal: Vec3) -> Mesh {
    let mut m = Mesh::default();
    let n = cells + 1;
    for j in 0..n {
        for i in 0..n {
            let (a, b) = (i as f32 / cells as f32, j as f32 / cells as f32);
            m.positions.push(origin + u * a + v * b);
            m.normals.push(normal);
        }
    }
    for j in 0..cells {
        for i in 0..cells {
            let k = j * n + i;
            m.triangles.push([k, k + 1, k + n + 1]);
            m.triangles.push([k, k + n + 1, k + n]);
        }
    }
    m
}

/// The plane y = 0 over [−h, h]² with normal +Y.
fn floor(h: f32, cells: u32) -> Mesh {
    grid(
        Vec3::new(-h, 0.0, -h),
        Vec3::new(0.0, 0.0, 2.0 * h),
        Vec3::new(2.0 * h, 0.0, 0.0),
        cells,
        Vec3::Y,
    )
}

/// The six faces of [−1, 1]³ as `cells`² grids each, normals pointing inward.
fn inward_box(cells: u32) -> Vec<Mesh> {
    let mut faces = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let e = |k: usize| Vec3::from_array(std::array::from_fn(|c| f32::from(c == k)));
            let (a, b, c) = (e(axis), e((axis + 1) % 3), e((axis + 2) % 3));
            let origin = a * sign - b - c;
            faces.push(grid(origin, b * 2.0, c * 2.0, cells, -a * sign));
        }
    }
    faces
}

fn scene(meshes: Vec<Mesh>) -> Scene {
    Scene {
        placements: meshes.into_iter().map(Mesh::placement).collect(),
        skipped: Vec::new(),
    }
}

fn opts(kind: TransferKind, bands: usize, samples: usize) -> TransferOptions {
    TransferOptions {
        kind,
        bands,
        samples,
        seed: 7,
        // These tests check the ray tracer and the estimator itself, so every vertex traces
        // (the clear-hemisphere shortcut is tested in tests/adaptive.rs).
        skip_clear: false,
        ..TransferOptions::default()
    }
}

fn bake(scene: &Scene, o: &TransferOptions) -> Transfer {
    transfer::bake(scene, o, &|_| {})
}

/// Upper bound of |y_lm| over the sphere: Σ_m y_lm² = (2l+1)/(4π) (addition theorem).
fn y_bound(i: usize) -> f64 {
    let (l, _) = sh::band_order(i);
    ((2 * l + 1) as f64 / (4.0 * PI)).sqrt()
}

// ---------------------------------------------------------------------------------------------
// Accel
// ---------------------------------------------------------------------------------------------

#[test]
fn accel_hits_and_misses_a_known_triangle() {
    let pos = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];
    let accel = Accel::build(&pos, &[[0, 1, 2]]);
    let o = Vec3::new(0.25, 0.25, 2.0);
    let hit = accel.closest_hit(o, -Vec3::Z, f32::INFINITY).expect("hit");
    assert_eq!(hit.triangle, 0);
    assert!((hit.t - 2.0).abs() < 1e-6, "t = {}", hit.t);
    assert!(
        (hit.u - 0.25).abs() < 1e-6 && (hit.v - 0.25).abs() < 1e-6,
        "{hit:?}"
    );
    assert!(accel.occluded(o, -Vec3::Z, f32::INFINITY));
    // Segment ends before the triangle; ray points away; ray passes beside it.
    assert!(!accel.occluded(o, -Vec3::Z, 1.9));
    assert!(!accel.occluded(o, Vec3::Z, f32::INFINITY));
    assert!(!accel.occluded(Vec3::new(0.8, 0.8, 2.0), -Vec3::Z, f32::INFINITY));
    // Back side hits too (two-sided), non-unit direction measures t in units of |dir|.
    let hit = accel
        .closest_hit(Vec3::new(0.1, 0.1, -1.0), Vec3::Z * 2.0, 10.0)
        .expect("back");
    assert!((hit.t - 0.5).abs() < 1e-6);
    // Non-finite rays never hit and never panic.
    assert!(!accel.occluded(Vec3::NAN, -Vec3::Z, 1.0));
    assert!(accel
        .closest_hit(o, Vec3::new(f32::NAN, 0.0, -1.0), 10.0)
        .is_none());
    assert!(accel.closest_hit(o, Vec3::ZERO, 10.0).is_none());
}

#[test]
fn accel_closest_hit_reports_input_index_and_barycentrics() {
    // Random triangle soup; compare against a brute-force f64 ray/plane intersection.
    let mut rng = Rng::for_element(1, 2);
    let mut r = || rng.next_f64() as f32 * 2.0 - 1.0;
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    for k in 0..200u32 {
        let c = Vec3::new(r(), r(), r()) * 3.0;
        for _ in 0..3 {
            pos.push(c + Vec3::new(r(), r(), r()) * 0.5);
        }
        tris.push([3 * k, 3 * k + 1, 3 * k + 2]);
    }
    let accel = Accel::build(&pos, &tris);
    let (mut hits, mut checked) = (0, 0);
    for _ in 0..2000 {
        let o = Vec3::new(r(), r(), r()) * 4.0;
        let d = Vec3::new(r(), r(), r()).normalize();
        // Brute force in f64: closest t with barycentric margin, skipping near-edge cases.
        let mut best: Option<(usize, f64)> = None;
        let mut ambiguous = false;
        for (i, t) in tris.iter().enumerate() {
            let [p0, p1, p2] = t.map(|k| pos[k as usize].as_dvec3());
            let (e1, e2) = (p1 - p0, p2 - p0);
            let (od, dd) = (o.as_dvec3(), d.as_dvec3());
            let pv = dd.cross(e2);
            let det = e1.dot(pv);
            let tv = od - p0;
            let u = tv.dot(pv) / det;
            let q = tv.cross(e1);
            let v = dd.dot(q) / det;
            let tt = e2.dot(q) / det;
            let margin = u.min(v).min(1.0 - u - v);
            if margin.abs() < 1e-4 || tt.abs() < 1e-4 {
                ambiguous |= tt > -1e-4;
                continue;
            }
            if margin > 0.0 && tt > 0.0 && best.is_none_or(|(_, b)| tt < b) {
                best = Some((i, tt));
            }
        }
        if ambiguous {
            continue;
        }
        checked += 1;
        let got = accel.closest_hit(o, d, f32::INFINITY);
        assert_eq!(accel.occluded(o, d, f32::INFINITY), got.is_some());
        match (best, got) {
            (None, None) => {}
            (Some((i, t)), Some(h)) => {
                hits += 1;
                assert_eq!(h.triangle as usize, i);
                assert!(
                    (f64::from(h.t) - t).abs() < 1e-4 * t.max(1.0),
                    "{h:?} vs {t}"
                );
                let [p0, p1, p2] = tris[i].map(|k| pos[k as usize]);
                let p = p0 * (1.0 - h.u - h.v) + p1 * h.u + p2 * h.v;
                let want = o + d * h.t;
                assert!((p - want).length() < 1e-4, "{p} vs {want}");
            }
            (b, g) => panic!("brute force {b:?}, accel {g:?}"),
        }
    }
    assert!(
        checked > 1900 && hits > 100,
        "checked {checked}, hits {hits}"
    );
}

#[test]
fn accel_keeps_hits_closer_than_1e_minus_4() {
    // A micro-scale scene: a 1e-6 triangle hit at t = 1e-7, and a unit triangle hit at 5e-5.
    let s = 1e-6;
    let pos = [Vec3::ZERO, Vec3::new(s, 0.0, 0.0), Vec3::new(0.0, s, 0.0)];
    let accel = Accel::build(&pos, &[[0, 1, 2]]);
    let o = Vec3::new(0.25 * s, 0.25 * s, 0.1 * s);
    let hit = accel.closest_hit(o, -Vec3::Z, 1.0).expect("tiny hit");
    assert!((hit.t - 0.1 * s).abs() < 1e-3 * s, "{hit:?}");
    assert!(accel.occluded(o, -Vec3::Z, 1.0));
    assert!(!accel.occluded(o, -Vec3::Z, 0.05 * s));

    let pos = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let accel = Accel::build(&pos, &[[0, 1, 2]]);
    let o = Vec3::new(0.3, 0.3, 5e-5);
    let hit = accel.closest_hit(o, -Vec3::Z, 1.0).expect("near hit");
    assert!((hit.t - 5e-5).abs() < 1e-9, "{hit:?}");
}

#[test]
fn accel_ignores_degenerate_and_invalid_triangles() {
    let pos = [
        Vec3::ZERO,
        Vec3::X,
        Vec3::X * 2.0, // collinear with 0 and 1
        Vec3::NAN,
        Vec3::new(0.0, 1.0, 0.0),
    ];
    let tris = [[0, 1, 2], [0, 0, 4], [0, 3, 4], [0, 1, 99], [1, 1, 1]];
    let accel = Accel::build(&pos, &tris);
    assert!(accel.is_empty());
    for d in [Vec3::Z, -Vec3::Z, Vec3::Y, Vec3::new(1.0, 1e-3, 0.0)] {
        assert!(!accel.occluded(Vec3::new(0.5, 0.0, 1e-3), d, f32::INFINITY));
        assert!(accel
            .closest_hit(Vec3::new(0.5, 0.0, -1.0), d, f32::INFINITY)
            .is_none());
    }
    // A valid triangle among broken ones keeps its input index.
    let tris = [[0, 1, 2], [0, 3, 4], [0, 1, 4], [9, 9, 9]];
    let accel = Accel::build(&pos, &tris);
    let h = accel
        .closest_hit(Vec3::new(0.2, 0.2, 1.0), -Vec3::Z, 2.0)
        .expect("valid one");
    assert_eq!(h.triangle, 2);
    assert!(Accel::build(&[], &[])
        .closest_hit(Vec3::ZERO, Vec3::X, 1.0)
        .is_none());
}

// ---------------------------------------------------------------------------------------------
// Transfer
// ---------------------------------------------------------------------------------------------

#[test]
fn unshadowed_matches_the_closed_form() {
    let s = scene(vec![icosphere(2)]);
    let t = bake(&s, &opts(TransferKind::Unshadowed, 3, 0));
    assert_eq!(t.rays, 0);
    assert_eq!(t.bands, 3);
    let n_vert = s.placements[0].positions.len();
    assert_eq!(t.coeffs[0].len(), n_vert * 9);
    for (v, n) in s.placements[0].normals.iter().enumerate() {
        let (x, y, z) = (f64::from(n.x), f64::from(n.y), f64::from(n.z));
        // Â_l/π = 1, 2/3, 1/4 times the band-0..2 basis in the (x, y, z) = (Z, X, Y) frame.
        let want = [
            Y00,
            -(2.0 / 3.0) * 0.488_602_511_902_919_9 * x,
            (2.0 / 3.0) * 0.488_602_511_902_919_9 * y,
            -(2.0 / 3.0) * 0.488_602_511_902_919_9 * z,
            0.25 * 1.092_548_430_592_079 * z * x,
            -0.25 * 1.092_548_430_592_079 * x * y,
            0.25 * 0.315_391_565_252_520_05 * (3.0 * y * y - 1.0),
            -0.25 * 1.092_548_430_592_079 * z * y,
            0.25 * 0.546_274_215_296_039_5 * (z * z - x * x),
        ];
        let got = &t.coeffs[0][v * 9..v * 9 + 9];
        for i in 0..9 {
            assert!(
                (f64::from(got[i]) - want[i]).abs() < 2e-7,
                "vertex {v} coeff {i}: {} vs {}",
                got[i],
                want[i]
            );
        }
    }
}

#[test]
fn plane_alone_shadowed_matches_unshadowed_within_noise() {
    let s = scene(vec![floor(1.0, 4)]);
    let samples = 1024;
    let sh = bake(&s, &opts(TransferKind::Shadowed, 4, samples));
    let un = bake(&s, &opts(TransferKind::Unshadowed, 4, 0));
    let nv = s.placements[0].positions.len();
    assert_eq!(sh.rays, (nv * samples) as u64);
    let mut worst = 0.0f64;
    for (k, (a, b)) in sh.coeffs[0].iter().zip(&un.coeffs[0]).enumerate() {
        let i = k % 16;
        // 4σ of the plain MC estimator; stratification only lowers it.
        let tol = 4.0 * y_bound(i) / (samples as f64).sqrt();
        let err = f64::from(a - b).abs();
        worst = worst.max(err / tol);
        assert!(err < tol, "coeff {k}: {a} vs {b} (tol {tol})");
        if i == 0 {
            // V = 1 and y_00 constant: band 0 is exact up to rounding.
            assert!(err < 1e-6, "band 0: {a} vs {b}");
        }
    }
    eprintln!("plane: worst |shadowed − unshadowed| = {worst:.3} × 4σ bound");
}

#[test]
fn shadowed_converges_to_unshadowed_when_unoccluded() {
    let s = scene(vec![floor(1.0, 6)]);
    let un = bake(&s, &opts(TransferKind::Unshadowed, 3, 0));
    let rms = |samples: usize| {
        let sh = bake(&s, &opts(TransferKind::Shadowed, 3, samples));
        let e2: f64 = sh.coeffs[0]
            .iter()
            .zip(&un.coeffs[0])
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum();
        (e2 / sh.coeffs[0].len() as f64).sqrt()
    };
    let (e64, e1024) = (rms(64), rms(1024));
    eprintln!(
        "unoccluded RMS error: 64 spp {e64:.3e}, 1024 spp {e1024:.3e}, ratio {:.1}",
        e64 / e1024
    );
    // Plain MC would give 4×; stratified jittering on a smooth integrand does better.
    assert!(e64 / e1024 >= 2.0, "64: {e64}, 1024: {e1024}");
    assert!(e1024 < 0.01);
}

#[test]
fn a_vertex_inside_a_closed_box_sees_nothing() {
    let faces = inward_box(2);
    let s = scene(faces);
    let t = bake(&s, &opts(TransferKind::Shadowed, 3, 256));
    // Grid vertex 4 of a 2×2-cell face is its centre; the bottom face (y = −1) is placement 2.
    assert_eq!(s.placements[2].positions[4], Vec3::new(0.0, -1.0, 0.0));
    for (p, coeffs) in t.coeffs.iter().enumerate() {
        let centre = &coeffs[4 * 9..5 * 9];
        assert!(centre.iter().all(|&g| g == 0.0), "face {p}: {centre:?}");
    }
}

/// Fraction of the cosine-weighted hemisphere of a point on the floor, at horizontal distance d
/// from the contact point, that a unit sphere resting on the floor covers: the form factor of a
/// sphere wholly above the tangent plane, cos β·(r/D)² with D = √(1+d²), cos β = 1/D.
fn sphere_cover(d: f64) -> f64 {
    (1.0 + d * d).powf(-1.5)
}

#[test]
fn a_sphere_on_a_plane_darkens_the_contact_region() {
    // Contact shadows must survive at small and large scales and far from the origin.
    for (scale, offset) in [
        (1.0, Vec3::ZERO),
        (1e-3, Vec3::ZERO),
        (1e3, Vec3::new(1e4, 0.0, -3e3)),
    ] {
        let sphere = icosphere(3).transformed(1.0, Vec3::Y);
        let s = scene(vec![
            floor(2.5, 20).transformed(scale, offset),
            sphere.transformed(scale, offset),
        ]);
        let samples = 256;
        let t = bake(&s, &opts(TransferKind::Shadowed, 2, samples));
        let (mut near, mut far) = (Vec::new(), Vec::new());
        let mut worst = 0.0f64;
        for (v, p) in s.placements[0].positions.iter().enumerate() {
            let q = (*p - offset) / scale;
            let d = f64::from(q.x.hypot(q.z));
            let g0 = f64::from(t.coeffs[0][v * 4]);
            let want = Y00 * (1.0 - sphere_cover(d));
            if d < 0.3 {
                near.push(g0);
            }
            if d > 3.0 {
                far.push(g0);
            }
            // Stratified noise plus the polyhedral sphere (inside the true one, so it shows
            // more sky): measured worst 0.021·y00; plain-MC 2σ would be 0.0625·y00.
            let tol = 0.05 * Y00;
            worst = worst.max((g0 - want).abs() / Y00);
            assert!(
                (g0 - want).abs() < tol,
                "scale {scale}: d = {d:.3}: {g0} vs closed form {want}"
            );
        }
        eprintln!("sphere on plane, scale {scale:e}: worst band-0 error {worst:.4} × y00");
        assert!(!near.is_empty() && !far.is_empty());
        let near_max = near.iter().copied().fold(0.0, f64::max);
        let far_min = far.iter().copied().fold(1.0, f64::min);
        // Closed form: at d = 0.3 the sphere covers 88% of the hemisphere, at d > 3 under 3.2%.
        assert!(near_max < 0.25 * Y00, "scale {scale}: near {near_max}");
        assert!(far_min > 0.96 * Y00, "scale {scale}: far {far_min}");
    }
}

#[test]
fn results_are_identical_at_any_thread_count() {
    let sphere = icosphere(2).transformed(1.0, Vec3::Y);
    let s = scene(vec![floor(2.0, 10), sphere]);
    let o = opts(TransferKind::Shadowed, 3, 64);
    let run = |k: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(k)
            .build()
            .expect("pool")
            .install(|| bake(&s, &o))
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.rays, b.rays);
    let bits = |t: &Transfer| -> Vec<Vec<u32>> {
        t.coeffs
            .iter()
            .map(|c| c.iter().map(|x| x.to_bits()).collect())
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    // A different seed really changes the noise (the seed is used).
    let c = bake(&s, &TransferOptions { seed: 8, ..o });
    assert_ne!(bits(&a), bits(&c));
}

#[test]
fn a_convex_mesh_never_shadows_itself_at_any_scale() {
    let samples = 256;
    let cases = [
        (1e-3, Vec3::ZERO),
        (1.0, Vec3::ZERO),
        (1e3, Vec3::ZERO),
        (1e5, Vec3::ZERO),
        (1.0, Vec3::new(1e4, 0.0, 0.0)),
        (1e3, Vec3::new(1e4, 0.0, 0.0)),
        (1e5, Vec3::new(1e4, 0.0, 0.0)),
        // Not tested: 1e-3 at 1e4, where f32 spacing (1e-3) is the size of the sphere itself.
    ];
    for (scale, offset) in cases {
        let s = scene(vec![icosphere(3).transformed(scale, offset)]);
        let t = bake(&s, &opts(TransferKind::Shadowed, 2, samples));
        // The origin offset stays tiny relative to the coordinates and the scene.
        let pl = &s.placements[0];
        let accel = Accel::build(&pl.positions, &pl.triangles);
        for (p, n) in pl.positions.iter().zip(&pl.normals) {
            let moved = (accel.offset_origin(*p, *n) - *p).abs().max_element();
            let bound = 4e-6 * (p.abs().max_element() + 2.0 * scale);
            assert!(
                moved > 0.0 && moved <= bound,
                "offset {moved} at {p} (bound {bound})"
            );
        }
        let mut lost = 0.0;
        for (v, g) in t.coeffs[0].chunks_exact(4).enumerate() {
            // Band 0 is y00 × the visible fraction exactly.
            let visible = f64::from(g[0]) / Y00;
            lost += (1.0 - visible) * samples as f64;
            assert!(
                visible > 0.99,
                "scale {scale}, offset {offset}: vertex {v} sees {visible}"
            );
        }
        eprintln!(
            "scale {scale:e}, offset {offset}: {lost:.0} of {} rays occluded",
            t.rays
        );
        assert!(
            lost < 0.5,
            "scale {scale}, offset {offset}: {lost} rays occluded"
        );
    }
}

#[test]
fn degenerate_input_never_produces_nan() {
    let m = Mesh {
        positions: vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::X * 2.0,
            Vec3::X, // duplicate vertex
            Vec3::Y,
            Vec3::new(f32::NAN, 0.0, 0.0),
            Vec3::Z,
        ],
        normals: vec![
            Vec3::Y,
            Vec3::ZERO,
            Vec3::NAN,
            Vec3::Y * 3.0, // not unit: normalised
            Vec3::new(f32::INFINITY, 0.0, 0.0),
            Vec3::Y,
        ], // one short: the last vertex has no normal
        triangles: vec![
            [0, 1, 2],
            [0, 0, 4],
            [0, 3, 4],
            [0, 5, 4],
            [1, 3, 4],
            [7, 8, 9],
        ],
    };
    // Far from `m`: at the origin its corner would touch m's vertical triangle (0, X, Y), which
    // really does shadow it once its rays start inside the triangle.
    let far = Vec3::new(10.0, 0.0, 10.0);
    let single = Mesh {
        positions: vec![far, far + Vec3::X, far + Vec3::Z],
        normals: vec![Vec3::Y; 3],
        triangles: vec![[0, 2, 1]],
    };
    let s = scene(vec![m, single, Mesh::default()]);
    for kind in [
        TransferKind::Unshadowed,
        TransferKind::Shadowed,
        TransferKind::Interreflected,
    ] {
        let t = bake(&s, &opts(kind, 3, 64));
        assert_eq!(t.coeffs.len(), 3);
        assert_eq!(t.coeffs[0].len(), 7 * 9);
        assert!(t.coeffs[2].is_empty());
        assert!(t.coeffs.iter().flatten().all(|g| g.is_finite()), "{kind:?}");
        let c = &t.coeffs[0];
        for v in [1, 2, 4, 6] {
            assert!(
                c[v * 9..v * 9 + 9].iter().all(|&g| g == 0.0),
                "{kind:?} vertex {v}"
            );
        }
        // Vertex 5 (NaN position): zero when shadowed, exact when unshadowed.
        let g5 = f64::from(c[5 * 9]);
        match kind {
            TransferKind::Shadowed | TransferKind::Interreflected => assert_eq!(g5, 0.0),
            TransferKind::Unshadowed => assert!((g5 - Y00).abs() < 1e-7),
        }
        // The single triangle and the normalised normal are unoccluded upward.
        assert!((f64::from(c[3 * 9]) - Y00).abs() < 1e-6, "{kind:?}");
        assert!((f64::from(t.coeffs[1][0]) - Y00).abs() < 1e-6, "{kind:?}");
    }
}

#[test]
fn radiance_is_the_dot_product_of_transfer_and_lighting() {
    let basis = Basis::new(3);
    let n = DVec3::new(0.3, 0.8, -0.52).normalize();
    let mut g = vec![0.0; 9];
    sh::unshadowed_transfer(&basis, n, &mut g);
    let g: Vec<f32> = g.iter().map(|x| *x as f32).collect();
    // Uniform white sky L = 1: L_00 = √(4π); irradiance/π = 1.
    let mut env = ShRgb {
        bands: 3,
        coeffs: vec![[0.0; 3]; 9],
    };
    env.coeffs[0] = [(4.0 * PI).sqrt(), 2.0 * (4.0 * PI).sqrt(), 0.0];
    let r = transfer::radiance(&g, &env);
    assert!(
        (r[0] - 1.0).abs() < 1e-6 && (r[1] - 2.0).abs() < 1e-6 && r[2] == 0.0,
        "{r:?}"
    );
    // L(ω) = ω_y has L_10 = 1/0.488603·(4π/3)·... : y_10 = c·ω_y so ω_y = y_10/c, L_10 = 1/c;
    // radiance = (1/π)∫max(n·ω,0)·ω_y dω = (1/π)·(2π/3)·n_y.
    env.coeffs[0] = [0.0; 3];
    env.coeffs[sh::index(1, 0)] = [1.0 / 0.488_602_511_902_919_9; 3];
    let r = transfer::radiance(&g, &env);
    assert!((f64::from(r[0]) - 2.0 / 3.0 * n.y).abs() < 1e-6, "{r:?}");
    // Shorter transfer truncates the sum.
    assert_eq!(transfer::radiance(&g[..1], &env), [0.0; 3]);
}

/// Standard error of the shaded result of a half-occluded vertex at the default sample count:
/// many copies of one probe vertex (each with its own RNG stream) next to a sphere resting on
/// the floor; the sphere's own normals are NaN so only the probes are traced.
#[test]
fn noise_at_default_samples() {
    let mut sphere = icosphere(2).transformed(1.0, Vec3::Y);
    sphere.normals.fill(Vec3::NAN);
    let copies = 256;
    let d = 0.75f32;
    let probe = Mesh {
        positions: vec![Vec3::new(d, 0.0, 0.0); copies],
        normals: vec![Vec3::Y; copies],
        triangles: Vec::new(),
    };
    let s = scene(vec![probe, sphere]);
    // A sky-like environment: constant plus a gradient toward +Y.
    let mut env = ShRgb {
        bands: 2,
        coeffs: vec![[0.0; 3]; 4],
    };
    env.coeffs[0] = [(4.0 * PI).sqrt(); 3];
    env.coeffs[sh::index(1, 0)] = [1.0; 3];
    let stats = |samples: usize| {
        let t = bake(&s, &opts(TransferKind::Shadowed, 2, samples));
        let r: Vec<f64> = t.coeffs[0]
            .chunks_exact(4)
            .map(|g| f64::from(transfer::radiance(g, &env)[0]))
            .collect();
        let mean = r.iter().sum::<f64>() / r.len() as f64;
        let var = r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (r.len() - 1) as f64;
        (mean, var.sqrt())
    };
    let unoccluded = 1.0 + 2.0 / 3.0 * 0.488_602_511_902_919_9;
    let (mean, sd) = stats(DEFAULT_SAMPLES);
    let (mean64, sd64) = stats(64);
    let (mean1k, sd1k) = stats(1024);
    eprintln!(
        "probe at d = {d}, {copies} copies, unoccluded {unoccluded:.4}: \
         64 spp sd {:.2}%, {DEFAULT_SAMPLES} spp sd {:.2}%, 1024 spp sd {:.2}% (of the mean)",
        100.0 * sd64 / mean64,
        100.0 * sd / mean,
        100.0 * sd1k / mean1k,
    );
    // The closed form for band 0: visible fraction 1 − (1+d²)^{-3/2} = 0.488.
    let cover = sphere_cover(f64::from(d));
    assert!(
        mean < unoccluded * (1.0 - 0.8 * cover),
        "not occluded: {mean}"
    );
    // Measured (400 copies): 64 → 5.9%, 256 → 1.8%, 512 → 1.1%, 1024 → 0.71%, 2048 → 0.39%.
    assert!(
        sd / mean < 0.015,
        "noise {:.3}% at {DEFAULT_SAMPLES} spp",
        100.0 * sd / mean
    );
    // Stratification beats plain MC's 1/√N (which would give 4× from 64 to 1024).
    assert!(sd1k * 5.0 < sd64, "1024 spp sd {sd1k} vs 64 spp sd {sd64}");
}

/// Throughput report (meaningful with `--release`): an icosphere resting on a floor.
/// `SHBAKE_THROUGHPUT_SUBDIV` (default 4) sets the icosphere's subdivision level.
#[test]
fn throughput_report() {
    let subdiv = std::env::var("SHBAKE_THROUGHPUT_SUBDIV")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(4);
    let sphere = icosphere(subdiv).transformed(1.0, Vec3::Y);
    let s = scene(vec![floor(3.0, 40), sphere]);
    let o = opts(TransferKind::Shadowed, 3, 64);
    // Tracing alone: the whole scene, one cosine-distributed ray batch per vertex.
    let (mut positions, mut normals, mut triangles) = (Vec::new(), Vec::new(), Vec::new());
    for pl in &s.placements {
        let base = positions.len() as u32;
        positions.extend_from_slice(&pl.positions);
        normals.extend_from_slice(&pl.normals);
        triangles.extend(pl.triangles.iter().map(|t| t.map(|i| i + base)));
    }
    let start = std::time::Instant::now();
    let accel = Accel::build(&positions, &triangles);
    let build = start.elapsed().as_secs_f64();
    let mut rng = Rng::for_element(3, 4);
    let dirs: Vec<DVec3> = (0..64)
        .map(|_| {
            let u = glam::DVec2::new(rng.next_f64(), rng.next_f64());
            shbake::math::sampling::cosine_hemisphere(u)
        })
        .collect();
    let start = std::time::Instant::now();
    let mut occluded = 0u64;
    for (p, n) in positions.iter().zip(&normals) {
        let (tb, bb, nb) = shbake::math::sampling::frame(n.as_dvec3());
        let origin = accel.offset_origin(*p, *n);
        for d in &dirs {
            let w = shbake::math::sampling::to_world(*d, tb, bb, nb).as_vec3();
            occluded += u64::from(accel.occluded(origin, w, f32::INFINITY));
        }
    }
    let secs = start.elapsed().as_secs_f64();
    let n_rays = (positions.len() * dirs.len()) as f64;
    eprintln!(
        "BVH build over {} triangles: {build:.3} s; occlusion only, 1 thread: {:.2} Mrays/s \
         ({:.0}% occluded)",
        accel.len(),
        n_rays / secs / 1e6,
        100.0 * occluded as f64 / n_rays
    );
    let start = std::time::Instant::now();
    let t = bake(&s, &o);
    let secs = start.elapsed().as_secs_f64();
    let tris: usize = s.placements.iter().map(|p| p.triangles.len()).sum();
    eprintln!(
        "{} rays over {tris} triangles in {secs:.3} s on {} threads: {:.2} Mrays/s",
        t.rays,
        rayon::current_num_threads(),
        t.rays as f64 / secs / 1e6
    );
    assert_eq!(
        t.rays,
        (s.placements
            .iter()
            .map(|p| p.positions.len())
            .sum::<usize>()
            * 64) as u64
    );
}

/// Regression: ray starts nudged toward triangle centroids used to sink below a curved surface
/// (the centroids lie under the tangent plane) and the vertex shadowed itself — dark speckles on
/// the sample torus. The torus's outer equator and top ring see no part of the torus (it lies
/// within the cylinder of radius R + r and below y = r), so every ray escapes and band 0 equals
/// y_0^0 exactly.
#[test]
fn torus_rims_do_not_shadow_themselves() {
    let (major, minor) = (64, 24);
    for scale in [1e-3_f32, 1.0, 1e3] {
        let m = shbake::samples::torus(Vec3::ZERO, 0.4 * scale, 0.18 * scale, major, minor);
        let mesh = Mesh {
            positions: m.positions,
            normals: m.normals,
            triangles: m.indices.chunks(3).map(|t| [t[0], t[1], t[2]]).collect(),
        };
        let s = scene(vec![mesh]);
        let t = bake(&s, &opts(TransferKind::Shadowed, 2, 64));
        let y00 = 0.5 / PI.sqrt();
        let w = (minor + 1) as usize;
        for i in 0..=major as usize {
            for j in [0, minor as usize / 4] {
                let v = i * w + j;
                let g0 = f64::from(t.coeffs[0][4 * v]);
                assert!(
                    (g0 - y00).abs() < 1e-6,
                    "scale {scale}, ring {i}, {}: band 0 {g0} (unoccluded: {y00})",
                    if j == 0 { "outer equator" } else { "top" }
                );
            }
        }
    }
}
