//! Interreflected transfer (`transfer::bake_interreflected`, spec README eq. 11–14) against
//! closed forms on generated meshes: white furnace (open box, hemispherical bowl, box with a
//! hole), a spherical cavity with albedo ρ < 1 (geometric series), colour bleeding, back faces,
//! convergence with samples, the hit-store memory bound and determinism; per-vertex albedo from
//! a small in-memory glTF.

use crate::common;

use glam::{DVec3, Vec3};
use shbake::scene::albedo::{self, srgb_to_linear};
use shbake::scene::{Placement, Scene};
use shbake::transfer::{
    self, bake_interreflected, StopReason, Surfaces, Transfer, TransferKind, TransferOptions,
    HIT_BYTES,
};
use std::f64::consts::PI;

/// √(4π): L₀ of a constant environment of radiance 1 (y₀ = 1/√(4π)).
const L0: f64 = 3.544_907_701_811_032;

#[derive(Clone, Default)]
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
}

/// A square face of side 2 centred at `c` with unit normal `n` (the front, counter-clockwise
/// side), as a k×k quad grid; cells (i, j) for which `skip(i, j)` is true are left out.
fn face(c: Vec3, n: Vec3, k: u32, skip: impl Fn(u32, u32) -> bool) -> Mesh {
    let t = if n.y.abs() > 0.5 { Vec3::Z } else { Vec3::Y };
    let b = n.cross(t); // t × b = t × (n × t) = n
    let o = c - t - b;
    let mut m = Mesh::default();
    for j in 0..=k {
        for i in 0..=k {
            let (s, r) = (i as f32 / k as f32, j as f32 / k as f32);
            m.positions.push(o + t * (2.0 * s) + b * (2.0 * r));
            m.normals.push(n);
        }
    }
    let id = |i: u32, j: u32| j * (k + 1) + i;
    for j in 0..k {
        for i in 0..k {
            if skip(i, j) {
                continue;
            }
            m.triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            m.triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    m
}

/// Interior of the cube [−1, 1]³ (normals inward), without the faces whose outward normal is
/// in `open`; `hole` cells are cut out of the top face (+Y) of a k×k grid.
fn box_interior(k: u32, open: &[Vec3], hole: impl Fn(u32, u32) -> bool + Copy) -> Vec<Mesh> {
    [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z]
        .into_iter()
        .filter(|d| !open.contains(d))
        .map(|d| {
            if d == Vec3::Y {
                face(d, -d, k, hole)
            } else {
                face(d, -d, k, |_, _| false)
            }
        })
        .collect()
}

/// Interior of the unit sphere without the cap of half-angle `alpha` around +Y: rings at polar
/// angles θ ∈ [α, π] from +Y, `rings` bands of `segments` quads, a pole vertex at −Y. Normals
/// point to the centre; triangles are oriented counter-clockwise seen from inside.
fn sphere_cavity(alpha: f64, rings: usize, segments: usize) -> Mesh {
    let mut m = Mesh::default();
    for i in 0..rings {
        let th = alpha + (PI - alpha) * i as f64 / rings as f64;
        for j in 0..segments {
            let ph = 2.0 * PI * j as f64 / segments as f64;
            let p = DVec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin());
            m.positions.push(p.as_vec3());
            m.normals.push((-p).as_vec3());
        }
    }
    let pole = m.positions.len() as u32;
    m.positions.push(-Vec3::Y);
    m.normals.push(Vec3::Y);
    let id = |i: usize, j: usize| (i * segments + j % segments) as u32;
    let mut tris = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            if i + 1 < rings {
                tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            } else {
                tris.push([id(i, j), pole, id(i, j + 1)]);
            }
        }
    }
    // Orient every triangle so its front (CCW) side faces the centre.
    for t in &mut tris {
        let p = t.map(|i| m.positions[i as usize]);
        let ng = (p[1] - p[0]).cross(p[2] - p[0]);
        let c = (p[0] + p[1] + p[2]) / 3.0;
        if ng.dot(-c) < 0.0 {
            t.swap(1, 2);
        }
    }
    m.triangles = tris;
    m
}

/// Per-placement albedo and doubleSided, as `Surfaces` borrows them.
type Albedo = (Vec<Vec<[f32; 3]>>, Vec<bool>);

fn scene(meshes: Vec<Mesh>) -> Scene {
    Scene {
        placements: meshes.into_iter().map(Mesh::placement).collect(),
        skipped: Vec::new(),
    }
}

fn opts(samples: usize, bounces: usize, tolerance: f64) -> TransferOptions {
    TransferOptions {
        kind: TransferKind::Interreflected,
        bands: 1,
        samples,
        seed: 11,
        bounces,
        tolerance,
        ..TransferOptions::default()
    }
}

fn uniform(s: &Scene, rgb: [f32; 3]) -> Albedo {
    (
        s.placements
            .iter()
            .map(|p| vec![rgb; p.positions.len()])
            .collect(),
        vec![false; s.placements.len()],
    )
}

fn bake_with(s: &Scene, alb: &Albedo, o: &TransferOptions) -> Transfer {
    bake_interreflected(
        s,
        Some(Surfaces {
            albedo: &alb.0,
            double_sided: &alb.1,
        }),
        o,
        &|_| {},
    )
}

/// Radiance (receiver albedo excluded) of every vertex and channel under a constant white
/// environment of radiance 1: L₀·g₀.
fn furnace_radiance(t: &Transfer) -> Vec<[f64; 3]> {
    let stride = t.channels * t.bands * t.bands;
    t.coeffs
        .iter()
        .flat_map(|c| c.chunks_exact(stride))
        .map(|g| {
            if t.channels == 3 {
                [0, 1, 2].map(|c| L0 * f64::from(g[c]))
            } else {
                [L0 * f64::from(g[0]); 3]
            }
        })
        .collect()
}

fn print_bounces(label: &str, t: &Transfer) {
    let ir = t.interreflection.as_ref().expect("interreflected stats");
    for (b, s) in ir.bounces.iter().enumerate() {
        eprintln!(
            "{label}: bounce {b}: mean added {:.6}, max added {:.6}, {:.2} ms",
            s.mean_added,
            s.max_added,
            s.time.as_secs_f64() * 1e3
        );
    }
    eprintln!(
        "{label}: stop {:?}, {} stored hits, {} bytes",
        ir.stop, ir.stored_hits, ir.hit_bytes
    );
}

/// White furnace on one scene: with ρ = 1 and a unit constant sky, exit radiance → 1 at every
/// vertex. Bounce b+1 adds M·(what bounce b added), M ≥ 0 with row sums ≤ 1, and the constant 1
/// is a fixed point of eq. (11) (barycentric weights sum to 1), so the residual 1 − Σ_b is
/// M^{B+1}·1: it falls monotonically and geometrically with ratio → the spectral radius of M.
/// Runs bounce by bounce (re-baking with B = 0, 1, …; bounces do not trace) and returns
/// (residuals, ratio).
fn furnace(label: &str, s: &Scene, samples: usize, bounces: usize) -> (Vec<f64>, f64) {
    let alb = uniform(s, [1.0; 3]);
    let t = bake_with(s, &alb, &opts(samples, bounces, 0.0));
    print_bounces(label, &t);
    assert_eq!(t.channels, 1);
    let ir = t.interreflection.as_ref().expect("stats");
    assert_eq!(ir.bounces.len(), bounces + 1);
    assert_eq!(ir.stop, StopReason::MaxBounces);
    // Residual after bounce b from the per-bounce maxima is an upper bound; compute it exactly
    // from cumulative sums instead: the max over vertices of 1 − Σ_{b' ≤ b} added.
    // Bounce-by-bounce totals come from re-baking with fewer bounces (identical rays).
    let mut residuals = Vec::new();
    for b in 0..=bounces {
        let tb = bake_with(s, &alb, &opts(samples, b, 0.0));
        let r = furnace_radiance(&tb)
            .iter()
            .map(|x| (1.0 - x[0]).abs())
            .fold(0.0, f64::max);
        residuals.push(r);
    }
    let ratios: Vec<f64> = residuals.windows(2).map(|w| w[1] / w[0]).collect();
    let shown: Vec<String> = residuals.iter().map(|r| format!("{r:.3e}")).collect();
    eprintln!("{label}: residual per bounce [{}]", shown.join(", "));
    eprintln!("{label}: ratio per bounce {ratios:.3?}");
    for w in residuals.windows(2) {
        assert!(w[1] < w[0], "{label}: residual did not fall: {residuals:?}");
    }
    // Geometric: the late ratios agree with each other and are < 1.
    let late = &ratios[ratios.len() / 2..];
    let (lo, hi) = late
        .iter()
        .fold((f64::MAX, 0.0_f64), |(a, b), &r| (a.min(r), b.max(r)));
    assert!(hi < 1.0, "{label}: ratio {hi} ≥ 1");
    assert!(hi - lo < 0.1, "{label}: ratios not constant: {late:?}");
    // The final total never overshoots 1 (no wrong π): every vertex ≤ 1 + rounding.
    for x in furnace_radiance(&t) {
        assert!(x[0] <= 1.0 + 1e-5, "{label}: radiance {} > 1", x[0]);
    }
    (residuals, hi)
}

#[test]
fn white_furnace_open_box() {
    let s = scene(box_interior(6, &[Vec3::Y], |_, _| false));
    let (r, q) = furnace("open box", &s, 128, 32);
    // The direct term alone is far from 1 (a bottom corner sees little of the sky); the late
    // ratio, the share of light that stays inside per bounce, is ≈ 0.84 for a cube with one open
    // face, so 32 bounces get within ~0.5%.
    assert!(r[0] > 0.3, "{r:?}");
    assert!(*r.last().unwrap() < 0.01, "{r:?}");
    assert!(q > 0.75 && q < 0.9, "{q}");
}

#[test]
fn white_furnace_hemispherical_bowl() {
    // α = 90°: a hemisphere; every interior point sees the opening with F = 1/2 (see the
    // cavity test), so the residual is (1/2)^(b+1) up to tessellation and noise.
    let s = scene(vec![sphere_cavity(PI / 2.0, 12, 32)]);
    let (r, q) = furnace("bowl", &s, 128, 8);
    assert!((q - 0.5).abs() < 0.05, "ratio {q}");
    assert!(*r.last().unwrap() < 0.005, "{r:?}");
}

#[test]
fn white_furnace_box_with_a_small_hole_converges_to_one() {
    // Closed box except a 2×2-cell hole in the middle of the 6×6 top face (1/9 of it): the slow
    // case (ratio ≈ 0.96). Iterate to the tolerance and check the limit is exactly 1: the
    // remaining residual is ≤ last added · q/(1 − q).
    let s = scene(box_interior(6, &[], |i, j| {
        (2..4).contains(&i) && (2..4).contains(&j)
    }));
    let alb = uniform(&s, [1.0; 3]);
    let t = bake_with(&s, &alb, &opts(64, 2000, 1e-6));
    let ir = t.interreflection.as_ref().expect("stats");
    eprintln!(
        "holed box: {} bounces, stop {:?}, last added {:.2e}",
        ir.bounces.len() - 1,
        ir.stop,
        ir.bounces.last().unwrap().max_added
    );
    assert_eq!(ir.stop, StopReason::Tolerance);
    let added: Vec<f64> = ir.bounces.iter().map(|b| b.mean_added).collect();
    let n = added.len();
    let q = added[n - 1] / added[n - 2];
    eprintln!("holed box: late ratio {q:.4}");
    assert!(q > 0.8 && q < 1.0, "ratio {q}");
    let rad = furnace_radiance(&t);
    let worst = rad.iter().map(|x| (1.0 - x[0]).abs()).fold(0.0, f64::max);
    eprintln!("holed box: max |1 − radiance| = {worst:.2e}");
    assert!(worst < 1e-6 * q / (1.0 - q) * 2.0 + 1e-5, "{worst}");
    // Bounce 0 is tiny (only the hole lights the inside): the bounces did the work.
    assert!(added[0] < 0.35, "{added:?}");
}

#[test]
fn a_closed_cavity_stays_black() {
    // A closed sphere interior (α = 0): no ray escapes, the direct term is 0 and every bounce
    // adds 0, so the series cannot reach the other solution (radiance 1) of the ρ = 1 equation;
    // the iteration stops at bounce 1 on the tolerance.
    let s = scene(vec![sphere_cavity(0.0, 12, 32)]);
    let alb = uniform(&s, [1.0; 3]);
    let t = bake_with(&s, &alb, &opts(64, 5, 1e-4));
    assert!(t.coeffs.iter().flatten().all(|&g| g == 0.0));
    let ir = t.interreflection.as_ref().expect("stats");
    assert_eq!(ir.stop, StopReason::Tolerance);
    assert_eq!(ir.bounces.len(), 2);
    assert!(ir.stored_hits == (64 * s.placements[0].positions.len()) as u64);

    // A closed box made of six separate faces: edge and corner vertices lie in their
    // neighbouring faces' planes. Their rays start nudged into their own triangles, so no ray
    // slips out through the seams (regression: half the rays of an edge vertex, 3/4 at a corner,
    // used to escape).
    let s = scene(box_interior(4, &[], |_, _| false));
    let alb = uniform(&s, [1.0; 3]);
    let t = bake_with(&s, &alb, &opts(64, 0, 0.0));
    for (pl, c) in s.placements.iter().zip(&t.coeffs) {
        for (p, g) in pl
            .positions
            .iter()
            .zip(c.chunks(c.len() / pl.positions.len()))
        {
            assert!(g.iter().all(|&x| x == 0.0), "vertex {p} is lit: {g:?}");
        }
    }
}

/// Inside a sphere of radius R, the form factor between two surface elements is
/// cos θ₁ cos θ₂ /(π r²) dA with cos θ₁ = cos θ₂ = r/(2R), i.e. dA/(4πR²): every interior point
/// sees any region A of the sphere with the same cosine-weighted fraction A/(4πR²). The opening
/// (a missing cap of half-angle α, area 2πR²(1 − cos α)) is seen through its rim circle in the
/// same directions as the cap, so F = (1 − cos α)/2 at every point, and the rest of the
/// hemisphere (1 − F) sees the shell. Under a constant sky L with uniform albedo ρ, bounce 0
/// gives (receiver albedo excluded) L·F; each bounce multiplies by ρ(1 − F) (eq. 12 with
/// g^b uniform), so g^b = L·F·(ρ(1 − F))^b and the total is L·F / (1 − ρ(1 − F)).
#[test]
fn spherical_cavity_matches_the_geometric_series() {
    let alpha = PI / 3.0;
    let f = (1.0 - alpha.cos()) / 2.0; // 1/4
    for rho in [0.5_f64, 0.9] {
        let s = scene(vec![sphere_cavity(alpha, 24, 64)]);
        let alb = uniform(&s, [rho as f32; 3]);
        let bounces = 4;
        let t = bake_with(&s, &alb, &opts(256, bounces, 0.0));
        print_bounces(&format!("cavity ρ={rho}"), &t);
        let ir = t.interreflection.as_ref().expect("stats");
        for (b, st) in ir.bounces.iter().enumerate() {
            let want = f * (rho * (1.0 - f)).powi(b as i32);
            eprintln!(
                "cavity ρ={rho}: bounce {b}: mean {:.5}, closed form {want:.5}",
                st.mean_added
            );
            assert!(
                (st.mean_added / want - 1.0).abs() < 0.02,
                "bounce {b}: {} vs {want}",
                st.mean_added
            );
        }
        let partial: f64 = (0..=bounces)
            .map(|b| f * (rho * (1.0 - f)).powi(b as i32))
            .sum();
        let limit = f / (1.0 - rho * (1.0 - f));
        let rad = furnace_radiance(&t);
        let mean = rad.iter().map(|x| x[0]).sum::<f64>() / rad.len() as f64;
        eprintln!(
            "cavity ρ={rho}: total mean {mean:.5}, series to {bounces} {partial:.5}, limit {limit:.5}"
        );
        assert!((mean / partial - 1.0).abs() < 0.02);
        // Uniform over the shell (the sphere property), away from the tessellated rim.
        let worst = rad
            .iter()
            .skip(64 * 2)
            .map(|x| (x[0] / partial - 1.0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.1, "worst vertex off by {worst}");
    }
}

/// Floor y = 0 (x ∈ [0, 12], z ∈ [−2, 2], white) meeting a wall x = 0 (y ∈ [0, 2]) of albedo
/// `wall` whose front faces +X when `facing`, else −X (away from the floor).
fn floor_and_wall(wall_double_sided: bool, facing: bool) -> (Scene, Albedo) {
    let mut floor = Mesh::default();
    let (nx, nz) = (48u32, 8u32);
    for j in 0..=nz {
        for i in 0..=nx {
            floor.positions.push(Vec3::new(
                12.0 * i as f32 / nx as f32,
                0.0,
                -2.0 + 4.0 * j as f32 / nz as f32,
            ));
            floor.normals.push(Vec3::Y);
        }
    }
    let id = |i: u32, j: u32| j * (nx + 1) + i;
    for j in 0..nz {
        for i in 0..nx {
            // CCW seen from +Y: (i,j) → (i,j+1) → (i+1,j+1) since X × Z = −Y.
            floor
                .triangles
                .push([id(i, j), id(i, j + 1), id(i + 1, j + 1)]);
            floor
                .triangles
                .push([id(i, j), id(i + 1, j + 1), id(i + 1, j)]);
        }
    }
    let n = if facing { Vec3::X } else { -Vec3::X };
    let mut wall = face(Vec3::ZERO, n, 8, |_, _| false);
    for p in &mut wall.positions {
        *p = Vec3::new(0.0, p.y + 1.0, p.z * 1.0);
    }
    let s = scene(vec![floor, wall]);
    let alb = (
        vec![
            vec![[1.0; 3]; s.placements[0].positions.len()],
            vec![[0.9, 0.05, 0.05]; s.placements[1].positions.len()],
        ],
        vec![false, wall_double_sided],
    );
    (s, alb)
}

/// R/G of the floor's radiance at the centre line (z = 0) for x = 0.25 (next to the wall) and
/// x = 12 (far end).
fn bleed(t: &Transfer) -> (f64, f64) {
    assert_eq!(t.channels, 3);
    let nx = 48;
    let row = 4 * (nx + 1);
    let at = |i: usize| {
        let g = &t.coeffs[0][(row + i) * 3..(row + i) * 3 + 3];
        f64::from(g[0]) / f64::from(g[1])
    };
    (at(1), at(nx))
}

#[test]
fn colour_bleeds_from_a_red_wall_onto_a_white_floor() {
    let (s, alb) = floor_and_wall(false, true);
    let t = bake_with(&s, &alb, &opts(256, 3, 0.0));
    print_bounces("bleed", &t);
    let (near, far) = bleed(&t);
    eprintln!("bleed: R/G near the wall {near:.3}, far {far:.4}");
    assert!(near > 1.15, "near {near}");
    assert!(far < 1.03, "far {far}");
    // Without bounces the floor is white (mono transfer).
    let t0 = bake_with(&s, &alb, &opts(256, 0, 0.0));
    assert_eq!(t0.channels, 1);
}

#[test]
fn back_faces_reflect_only_when_double_sided() {
    // The wall's front faces away from the floor: single-sided it is black from the floor's
    // side (no red, and less light than a white wall would give); double-sided it bleeds red.
    let (s, alb) = floor_and_wall(false, false);
    let t = bake_with(&s, &alb, &opts(256, 2, 0.0));
    let (near, _) = bleed(&t);
    eprintln!("single-sided back face: R/G near {near:.4}");
    assert!((near - 1.0).abs() < 1e-6, "{near}");
    let (s2, alb2) = floor_and_wall(true, false);
    let t2 = bake_with(&s2, &alb2, &opts(256, 2, 0.0));
    let (near2, _) = bleed(&t2);
    eprintln!("double-sided back face: R/G near {near2:.3}");
    assert!(near2 > 1.15, "{near2}");
}

#[test]
fn interreflected_converges_with_samples() {
    let alpha = PI / 3.0;
    let (f, rho) = ((1.0 - alpha.cos()) / 2.0, 0.8);
    let bounces = 3;
    let want: f64 = (0..=bounces).map(|b| f * (rho * (1.0 - f)).powi(b)).sum();
    let s = scene(vec![sphere_cavity(alpha, 16, 48)]);
    let alb = uniform(&s, [rho as f32; 3]);
    eprintln!("samples | rms error per vertex | mean error | time per bounce (ms)");
    let mut rms = Vec::new();
    for samples in [16, 64, 256, 1024] {
        let t = bake_with(&s, &alb, &opts(samples, bounces as usize, 0.0));
        let rad = furnace_radiance(&t);
        let e: Vec<f64> = rad.iter().map(|x| x[0] - want).collect();
        let r = (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
        let m = e.iter().sum::<f64>() / e.len() as f64;
        let times: Vec<String> = t
            .interreflection
            .as_ref()
            .unwrap()
            .bounces
            .iter()
            .map(|b| format!("{:.1}", b.time.as_secs_f64() * 1e3))
            .collect();
        eprintln!("{samples:7} | {r:.5} | {m:+.5} | {}", times.join(" "));
        rms.push(r);
    }
    assert!(rms[3] < rms[0] / 3.0, "{rms:?}");
    assert!(rms.windows(2).all(|w| w[1] < w[0]), "{rms:?}");
}

#[test]
fn bounce_zero_is_the_shadowed_bake_and_threads_do_not_matter() {
    let (s, alb) = floor_and_wall(true, true);
    let mut o = opts(64, 0, 0.0);
    o.bands = 3;
    let inter = bake_with(&s, &alb, &o);
    let shadowed = transfer::bake(
        &s,
        &TransferOptions {
            kind: TransferKind::Shadowed,
            ..o.clone()
        },
        &|_| {},
    );
    assert_eq!(inter.coeffs, shadowed.coeffs);
    assert_eq!(inter.rays, shadowed.rays);
    o.bounces = 3;
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| bake_with(&s, &alb, &o))
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.coeffs, b.coeffs);
    assert_eq!(a.channels, 3);
    assert_eq!(a.coeffs[0].len(), s.placements[0].positions.len() * 27);
}

/// The hit store is HIT_BYTES = 8 bytes per kept hit (≤ samples per vertex) + 4 bytes per
/// vertex (+4 per 64-vertex chunk); with the transfer arrays ((8 + 4 + 4)·3·n² bytes per
/// vertex) the ReciprocatingSaw (156,254 vertices once imported: its 110,800 source vertices are
/// partly unwelded) at 1024 samples, 3 bands, RGB needs at most
/// 156,254 · (1024·8 + 4 + 16·27) + … ≈ 1.35 GB < 4 GiB. Measured (`SHBAKE_SAW_BAKE=1`, under
/// /usr/bin/time -v): 109.2 M hits kept (874 MB), peak RSS 963 MB.
#[test]
fn hit_store_memory_bound() {
    assert_eq!(HIT_BYTES, 8);
    let s = scene(box_interior(4, &[Vec3::Y], |_, _| false));
    let alb = uniform(&s, [0.5; 3]);
    let samples = 64;
    let t = bake_with(&s, &alb, &opts(samples, 1, 0.0));
    let ir = t.interreflection.as_ref().expect("stats");
    let nv: usize = s.placements.iter().map(|p| p.positions.len()).sum();
    let chunks = nv.div_ceil(64) as u64;
    assert!(ir.stored_hits <= (nv * samples) as u64);
    assert!(ir.stored_hits > 0);
    assert_eq!(
        ir.hit_bytes,
        ir.stored_hits * 8 + 4 * (nv as u64 + chunks),
        "hit bytes"
    );
    let saw = 156_254_u64;
    let bound = saw * (1024 * HIT_BYTES as u64 + 4) + 4 * saw.div_ceil(64) + saw * 16 * 27;
    eprintln!("ReciprocatingSaw bound: {:.3} GB", bound as f64 / 1e9);
    assert!(bound < 4 << 30);
}

/// Optional: the real ReciprocatingSaw bake at 1024 samples and 3 bounces (set
/// SHBAKE_SAW_BAKE=1). To measure its peak memory, run it alone in the test process under
/// /usr/bin/time -v: `cargo test --release --test integration reciprocating_saw_bake`.
#[test]
fn reciprocating_saw_bake() {
    if std::env::var_os("SHBAKE_SAW_BAKE").is_none() {
        eprintln!("skipping the ReciprocatingSaw bake (set SHBAKE_SAW_BAKE=1)");
        return;
    }
    let Some(path) =
        common::corpus_path("models/ReciprocatingSaw/glTF-Binary/ReciprocatingSaw.glb")
    else {
        return;
    };
    let asset = shbake::scene::asset::read(&path).expect("read");
    let sc = shbake::scene::import::import(&asset, None).expect("import");
    let alb = albedo::scene_albedo(&asset, &sc).expect("albedo");
    let nv: usize = sc.placements.iter().map(|p| p.positions.len()).sum();
    let o = TransferOptions {
        bands: 3,
        ..opts(1024, 3, 0.0)
    };
    let t0 = std::time::Instant::now();
    let t = bake_interreflected(&sc, Some((&alb).into()), &o, &|_| {});
    eprintln!(
        "ReciprocatingSaw: {nv} vertices, channels {}, {:.1} s",
        t.channels,
        t0.elapsed().as_secs_f64()
    );
    print_bounces("saw", &t);
}

// ---------------------------------------------------------------------------------------------
// Albedo from glTF
// ---------------------------------------------------------------------------------------------

fn png_2x2(px: [[u8; 3]; 4]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, 2, 2);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().expect("png header");
        w.write_image_data(&px.concat()).expect("png data");
    }
    out
}

fn b64(bytes: &[u8]) -> String {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

#[test]
fn vertex_albedo_combines_factor_texture_and_colour() {
    // 3 vertices: UV (0.25, 0.25) → texel (0,0); (1.25, 0.25) → wraps; (0.25, 0.75) → (0,1).
    let texels = [[255, 0, 0], [0, 255, 0], [0, 0, 255], [128, 128, 128]];
    let png = png_2x2(texels);
    let pos: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let uv: [f32; 6] = [0.25, 0.25, 1.25, 0.25, 0.25, 0.75];
    let col: [f32; 9] = [1.0, 1.0, 1.0, 0.5, 0.5, 0.5, 1.0, 0.5, 0.25];
    let bytes: Vec<u8> = pos
        .iter()
        .chain(&uv)
        .chain(&col)
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let build = |wrap_s: u32, transform: &str| {
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},
            "buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}],
            "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":24}},{{"buffer":0,"byteOffset":60,"byteLength":36}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,0,1]}},
                         {{"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"}},
                         {{"bufferView":2,"componentType":5126,"count":3,"type":"VEC3"}}],
            "images":[{{"uri":"data:image/png;base64,{}"}}],
            "samplers":[{{"wrapS":{wrap_s},"wrapT":33071,"magFilter":9728}}],
            "textures":[{{"source":0,"sampler":0}}],
            "materials":[{{"doubleSided":true,"pbrMetallicRoughness":{{"baseColorFactor":[0.5,1.0,1.0,1.0],"baseColorTexture":{{"index":0{transform}}}}}}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1,"COLOR_0":2}},"material":0}}]}}],
            "nodes":[{{"mesh":0}}],"scenes":[{{"nodes":[0]}}],"scene":0}}"#,
            bytes.len(),
            b64(&bytes),
            b64(&png)
        );
        let asset = shbake::scene::asset::parse(std::path::Path::new("mem.gltf"), json.as_bytes())
            .expect("parse");
        let sc = shbake::scene::import::import(&asset, None).expect("import");
        let a = albedo::vertex_albedo(&asset, &sc.placements[0]).expect("albedo");
        assert!(albedo::double_sided(&asset, &sc.placements[0]).expect("ds"));
        a
    };
    let lin = |t: [u8; 3]| t.map(|c| srgb_to_linear(f32::from(c) / 255.0));
    let expect = |texel: [u8; 3], c: [f32; 3]| {
        let l = lin(texel);
        [0.5 * l[0] * c[0], l[1] * c[1], l[2] * c[2]]
    };
    let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5);
    // REPEAT: u = 1.25 is texel column 0.
    let a = build(10497, "");
    assert!(close(a[0], expect(texels[0], [1.0; 3])), "{:?}", a[0]);
    assert!(close(a[1], expect(texels[0], [0.5; 3])), "{:?}", a[1]);
    assert!(
        close(a[2], expect(texels[2], [1.0, 0.5, 0.25])),
        "{:?}",
        a[2]
    );
    // MIRRORED_REPEAT: u = 1.25 is column 1.
    let a = build(33648, "");
    assert!(close(a[1], expect(texels[1], [0.5; 3])), "{:?}", a[1]);
    // KHR_texture_transform offset (0.5, 0): vertex 0 samples column 1.
    let a = build(
        10497,
        r#","extensions":{"KHR_texture_transform":{"offset":[0.5,0.0]}}"#,
    );
    assert!(close(a[0], expect(texels[1], [1.0; 3])), "{:?}", a[0]);
    // sRGB 128 decodes to ≈ 0.2158, not 0.502.
    assert!((srgb_to_linear(128.0 / 255.0) - 0.215_861).abs() < 1e-5);
}
