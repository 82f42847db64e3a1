//! The stability suite: where SH PRT methods fail, each test with a number it must meet and its
//! measurements printed (`cargo test --release --test integration stability:: -- --nocapture`).
//!
//! * ringing of a sun-dominated environment, unwindowed vs Sloan-windowed;
//! * many bands: orthonormality per band count up to `MAX_BANDS`, projection at 10+ bands;
//! * visibility aliasing: a box's shadow on a plane refined 2×, 4×, 8×;
//! * self-intersection: a convex mesh at scales 1e-3…1e5 and far from the origin;
//! * degenerate geometry through the whole `bake` path (the README's "Stability" table);
//! * convergence: fitted log-log slopes of the error against the sample count;
//! * the measurement behind the default sampler × importance.
//!
//! Sizes are modest so that the suite also finishes in debug builds; the heaviest measurement
//! uses fewer vertices there (`cfg!(debug_assertions)`).

use crate::common;

use glam::{DVec3, Vec3};
use shbake::bake::{self, BakeOptions, EnvInput};
use shbake::env::ShRgb;
use shbake::math::lights;
use shbake::math::quadrature::{gauss_legendre, sphere_for_bands, sphere_product};
use shbake::math::sequence::PointSet;
use shbake::math::sh::{self, Basis, MAX_BANDS};
use shbake::math::window::{self, fibonacci_sphere, WindowKind};
use shbake::samples::{self, MeshData};
use shbake::scene::Scene;
use shbake::transfer::{self, Importance, Transfer, TransferKind, TransferOptions};
use std::f64::consts::PI;
use std::path::Path;

/// y_0^0 = 1/(2√π).
const Y00: f64 = 0.282_094_791_773_878_14;

const RELEASE: bool = !cfg!(debug_assertions);

fn scene(meshes: Vec<MeshData>) -> Scene {
    common::scene_of(meshes)
}

fn shadowed(
    bands: usize,
    samples: usize,
    sampler: PointSet,
    importance: Importance,
) -> TransferOptions {
    TransferOptions {
        kind: TransferKind::Shadowed,
        bands,
        samples,
        seed: 0,
        sampler,
        importance,
        ..TransferOptions::default()
    }
}

fn all_values(t: &Transfer) -> Vec<f32> {
    t.coeffs.iter().flatten().copied().collect()
}

/// Least-squares slope of log y against log x.
fn loglog_slope(xs: &[f64], ys: &[f64]) -> f64 {
    let lx: Vec<f64> = xs.iter().map(|x| x.ln()).collect();
    let ly: Vec<f64> = ys.iter().map(|y| y.ln()).collect();
    let n = lx.len() as f64;
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

// ---------------------------------------------------------------------------------------------
// Ringing

/// A sun (a 0.5°-radius disc carrying ≈ 60% of the power, like pedestrian_overpass's) over a dim
/// uniform sky: unwindowed SH of orders 3…8 goes negative, the `sloan`-windowed one does not,
/// checked on 40 000 directions independent of the window search's own set.
#[test]
fn sun_rings_unwindowed_and_not_with_the_sloan_window() {
    let sun_dir = DVec3::new(0.3, 0.8, -0.5).normalize();
    let half = 0.5_f64.to_radians();
    let sun_solid_angle = 2.0 * PI * (1.0 - half.cos());
    let sky = 1.0;
    // Sun power = 1.5 × sky power (4π·sky): 60% of the total.
    let sun_radiance = 1.5 * 4.0 * PI * sky / sun_solid_angle;
    let probe = fibonacci_sphere(40_000);
    for bands in 3..=8 {
        let mut c = lights::cone(sun_dir, half, [sun_radiance; 3], bands);
        c[0][0] += sky * 2.0 * PI.sqrt();
        c[0][1] += sky * 2.0 * PI.sqrt();
        c[0][2] += sky * 2.0 * PI.sqrt();
        let mean = c[0][0] * Y00; // mean radiance over the sphere
        let basis = Basis::new(bands);
        let mut y = vec![0.0; basis.len()];
        let min_on = |coeffs: &[[f64; 3]], y: &mut Vec<f64>| {
            probe
                .iter()
                .map(|d| {
                    basis.eval(*d, y);
                    y.iter().zip(coeffs).map(|(a, b)| a * b[0]).sum::<f64>()
                })
                .fold(f64::INFINITY, f64::min)
        };
        let raw = min_on(&c, &mut y);
        let w = window::dering(WindowKind::Sloan, &c);
        let mut cw = c.clone();
        w.apply(&mut cw);
        let windowed = min_on(&cw, &mut y);
        let (lib_min, _) = window::min_reconstruction_windowed(&c, &w);
        eprintln!(
            "sun ringing, {bands} bands: unwindowed min {:+.3} of the mean, sloan λ = {:.3e}: \
             min {:+.2e} (probe) / {:+.2e} (library search)",
            raw / mean,
            w.parameter,
            windowed / mean,
            lib_min / mean
        );
        // Unwindowed: negative by at least 10% of the mean radiance at every order.
        assert!(raw < -0.1 * mean, "{bands} bands: unwindowed min {raw}");
        // Windowed: non-negative (to rounding) everywhere, and it still carries the sun
        // (the reconstruction toward the sun stays above 3× the mean).
        assert!(w.parameter > 0.0);
        assert!(
            windowed >= -1e-9 * mean,
            "{bands} bands: windowed min {windowed}"
        );
        assert!(lib_min >= -1e-9 * mean);
        basis.eval(sun_dir, &mut y);
        let toward_sun: f64 = y.iter().zip(&cw).map(|(a, b)| a * b[0]).sum();
        assert!(
            toward_sun > 3.0 * mean,
            "{bands} bands: sun washed out ({toward_sun})"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Many bands

/// Legendre P_0…P_n at x (Bonnet), independent of the SH code.
fn legendre(n: usize, x: f64) -> Vec<f64> {
    let mut p = vec![1.0, x];
    for k in 2..=n {
        let kf = k as f64;
        p.push(((2.0 * kf - 1.0) * x * p[k - 1] - (kf - 1.0) * p[k - 2]) / kf);
    }
    p.truncate(n + 1);
    p
}

/// Orthonormality ∫ y_i y_j = δ_ij by a rule exact for the products, for every band count up to
/// `MAX_BANDS`; and the projection of the band-limited f(ω) = (d·ω)^k, whose coefficients follow
/// from its Legendre series (addition theorem: c_lm = 4π/(2l+1)·a_l·y_lm(d)), at 10…MAX_BANDS
/// bands, both by quadrature and through the environment-map projection of a 1024×512 map.
#[test]
fn many_bands_stay_orthonormal_and_project_accurately() {
    let mut worst = 0.0_f64;
    let mut line = String::new();
    for bands in 1..=MAX_BANDS {
        let basis = Basis::new(bands);
        let nc = basis.len();
        let mut gram = vec![0.0; nc * nc];
        let mut y = vec![0.0; nc];
        for (d, w) in sphere_for_bands(bands) {
            basis.eval(d, &mut y);
            for i in 0..nc {
                for j in i..nc {
                    gram[i * nc + j] += w * y[i] * y[j];
                }
            }
        }
        let mut err = 0.0_f64;
        for i in 0..nc {
            for j in i..nc {
                let want = if i == j { 1.0 } else { 0.0 };
                err = err.max((gram[i * nc + j] - want).abs());
            }
        }
        line += &format!(" {bands}:{err:.1e}");
        worst = worst.max(err);
        assert!(err < 1e-11, "{bands} bands: orthonormality error {err}");
    }
    eprintln!("max |∫y_i y_j − δ_ij| per band count:{line}");

    // f(ω) = (d·ω)^k, band-limited to band k; a_l = (2l+1)/2 ∫ x^k P_l(x) dx by Gauss–Legendre.
    let d = DVec3::new(0.36, -0.48, 0.8).normalize();
    let (gx, gw) = gauss_legendre(40);
    let want_coeffs = |bands: usize, k: usize| -> Vec<f64> {
        let a: Vec<f64> = (0..bands)
            .map(|l| {
                let s: f64 = gx
                    .iter()
                    .zip(&gw)
                    .map(|(x, w)| w * x.powi(k as i32) * legendre(l, *x)[l])
                    .sum();
                (2 * l + 1) as f64 / 2.0 * s
            })
            .collect();
        let y = Basis::new(bands).eval_vec(d);
        y.iter()
            .enumerate()
            .map(|(i, yi)| {
                let l = sh::band_order(i).0;
                4.0 * PI / (2 * l + 1) as f64 * a[l] * yi
            })
            .collect()
    };
    let (w_px, h_px) = if RELEASE { (1024, 512) } else { (256, 128) };
    for bands in [10, 12, 16, MAX_BANDS] {
        let k = bands - 1;
        let want = want_coeffs(bands, k);
        let norm = want.iter().map(|c| c * c).sum::<f64>().sqrt();
        // Quadrature projection.
        let basis = Basis::new(bands);
        let mut y = vec![0.0; basis.len()];
        let mut got = vec![0.0; basis.len()];
        for (w_dir, w) in sphere_product(bands + 2, 2 * bands + 3) {
            basis.eval(w_dir, &mut y);
            let f = d.dot(w_dir).powi(k as i32);
            for (g, yi) in got.iter_mut().zip(&y) {
                *g += w * f * yi;
            }
        }
        let q_err = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt()
            / norm;
        // The same function as an equirectangular map through shbake's exact pixel-patch
        // projection: a piecewise-constant image of a smooth function, error O(pixel²).
        // f can be negative; the projection is linear, so project f + 1 and remove the constant.
        let map = shbake::env::EnvMap::from_fn(w_px, h_px, |w_dir| {
            [(d.dot(w_dir).powi(k as i32) + 1.0) as f32; 3]
        });
        let mut sh_map = shbake::env::project::project(&map, bands, 0.0);
        sh_map.coeffs[0][0] -= 2.0 * PI.sqrt();
        let m_err = sh_map
            .coeffs
            .iter()
            .zip(&want)
            .map(|(a, b)| (a[0] - b).powi(2))
            .sum::<f64>()
            .sqrt()
            / norm;
        eprintln!(
            "(d·ω)^{k} at {bands} bands: relative coefficient error {q_err:.1e} (quadrature), \
             {m_err:.1e} ({w_px}×{h_px} map projection)"
        );
        assert!(
            q_err < 1e-10,
            "{bands} bands: quadrature projection error {q_err}"
        );
        // f32 pixels and piecewise-constant patches: within 1% at 10+ bands (release map size).
        let bound = if RELEASE { 0.01 } else { 0.1 };
        assert!(m_err < bound, "{bands} bands: map projection error {m_err}");
    }
}

// ---------------------------------------------------------------------------------------------
// Visibility aliasing

/// Cosine-weighted visible fraction g_0/y_00 of every vertex of placement 0 (the plane).
fn plane_ao(segments: u32, samples: usize) -> Vec<f64> {
    let s = scene(vec![
        samples::plane(1.5, segments),
        samples::cuboid(Vec3::new(-0.3, 0.0, -0.3), Vec3::new(0.3, 0.6, 0.3)),
    ]);
    let t = transfer::bake(
        &s,
        &shadowed(1, samples, PointSet::Sobol, Importance::Cosine),
        &|_| {},
    );
    t.coeffs[0].iter().map(|g| f64::from(*g) / Y00).collect()
}

/// The piecewise-linear (Gouraud, per triangle of `samples::plane`) interpolation of a plane's
/// vertex values at grid point (i, j) of a grid `ratio`× finer.
fn gouraud(values: &[f64], segments: u32, ratio: u32, i: u32, j: u32) -> f64 {
    let n = segments + 1;
    let (ci, cj) = ((i / ratio).min(segments - 1), (j / ratio).min(segments - 1));
    let s = f64::from(i - ci * ratio) / f64::from(ratio);
    let t = f64::from(j - cj * ratio) / f64::from(ratio);
    let at = |a: u32, b: u32| values[(b * n + a) as usize];
    // Quad (a, b, c, d) = (ci,cj), (ci+1,cj), (ci,cj+1), (ci+1,cj+1), split along b–c as in
    // samples::plane: triangles (a, c, b) and (b, c, d).
    let (a, b, c, d) = (
        at(ci, cj),
        at(ci + 1, cj),
        at(ci, cj + 1),
        at(ci + 1, cj + 1),
    );
    if s + t <= 1.0 {
        a + s * (b - a) + t * (c - a)
    } else {
        d + (1.0 - s) * (c - d) + (1.0 - t) * (b - d)
    }
}

/// A box standing on a plane: its contact shadow crosses the cells of a coarse 8×8 plane. The
/// plane is refined 2×, 4×, 8× (every coarse vertex stays a vertex). Checks: every value lies in
/// [0, 1]; at the coarse vertices' positions on the visible floor every refinement gives the
/// same values within the Monte Carlo noise (visibility does not depend on tessellation); and
/// the Gouraud-interpolated field of each level converges to the finest level's at its visible
/// vertices with a fitted rate of at least h^0.5 (a discontinuity alone, the contact edge, gives
/// h^0.5 in RMS).
#[test]
fn shadow_boundary_converges_under_refinement() {
    let coarse = 8;
    let samples = if RELEASE { 2048 } else { 256 };
    let levels = [1_u32, 2, 4, 8];
    let ao: Vec<Vec<f64>> = levels
        .iter()
        .map(|r| plane_ao(coarse * r, samples))
        .collect();
    for (r, v) in levels.iter().zip(&ao) {
        for (k, x) in v.iter().enumerate() {
            assert!(
                x.is_finite() && (-1e-6..=1.0 + 1e-6).contains(x),
                "×{r} vertex {k}: {x}"
            );
        }
    }
    let fine_seg = coarse * 8;
    let fine = &ao[3];
    let nf = fine_seg + 1;
    // Grid points of the finest level strictly under the box (|x|, |z| < 0.3 on the 3-wide
    // plane) are hidden. Plane vertices there are buried in the box, and the bake takes their
    // transfer from the nearest visible point of their own triangles (`transfer::buried`), which
    // depends on the triangles' size: both checks are about the floor a viewer sees.
    let hidden = |i: u32, j: u32| {
        let c = |k: u32| (-1.5 + 3.0 * f64::from(k) / f64::from(fine_seg)).abs() < 0.3 - 1e-9;
        c(i) && c(j)
    };
    // (a) coarse vertex positions: the same point at every level.
    let mut max_dev = 0.0_f64;
    for (li, &r) in levels.iter().enumerate().take(3) {
        let seg = coarse * r;
        let step = 8 / r;
        for j in 0..=seg {
            for i in 0..=seg {
                if hidden(i * step, j * step) {
                    continue;
                }
                let here = ao[li][(j * (seg + 1) + i) as usize];
                let there = fine[(j * step * nf + i * step) as usize];
                max_dev = max_dev.max((here - there).abs());
            }
        }
    }
    // (b) the interpolated field against the finest level.
    let mut errs = Vec::new();
    for (li, &r) in levels.iter().enumerate().take(3) {
        let seg = coarse * r;
        let ratio = 8 / r;
        let (mut sum, mut count) = (0.0, 0_u32);
        for j in 0..=fine_seg {
            for i in 0..=fine_seg {
                if hidden(i, j) {
                    continue;
                }
                let e = gouraud(&ao[li], seg, ratio, i, j) - fine[(j * nf + i) as usize];
                sum += e * e;
                count += 1;
            }
        }
        errs.push((sum / f64::from(count)).sqrt());
    }
    let h: Vec<f64> = levels[..3].iter().map(|&r| 1.0 / f64::from(r)).collect();
    let rate = loglog_slope(&h, &errs);
    eprintln!(
        "box shadow on an 8×8 plane refined ×2 ×4 (vs ×8), {samples} rays: RMS error of the \
         interpolated visible fraction {:.4} {:.4} {:.4}, fitted rate h^{rate:.2}; largest \
         difference at the coarse vertices {max_dev:.4}",
        errs[0], errs[1], errs[2]
    );
    // Noise of a visible fraction at these sample counts is below 0.01 (Sobol', ≥ 512 rays);
    // tessellation only moves ray starts by 0.1% of a triangle.
    assert!(max_dev < 0.03, "coarse vertices moved by {max_dev}");
    assert!(
        errs[0] > errs[1] && errs[1] > errs[2],
        "not converging: {errs:?}"
    );
    assert!(rate > 0.5, "rate h^{rate}");
}

// ---------------------------------------------------------------------------------------------
// Self-intersection

/// A convex mesh never shadows itself: a cube (flat faces, shared corners) and a UV sphere, scaled
/// by 1e-3, 1, 1e3, 1e5 and translated to 1e4 from the origin. Every case: fewer than 1e-4 of
/// the rays blocked, every coefficient within 4 standard errors of the exact unshadowed transfer,
/// and every case's coefficients equal the unit case's (same vertex, same rays) to 1e-6.
/// (1e-3 at 1e4 is not representable: f32 spacing there is 1e-3, the mesh's own size.)
#[test]
fn convex_meshes_never_shadow_themselves_at_any_scale_or_offset() {
    let samples = 256;
    let bands = 2;
    let cases = [
        (1e-3_f32, Vec3::ZERO),
        (1.0, Vec3::ZERO),
        (1e3, Vec3::ZERO),
        (1e5, Vec3::ZERO),
        (1.0, Vec3::new(1e4, -1e4, 1e4)),
        (1e3, Vec3::new(1e4, 0.0, 0.0)),
        (1e5, Vec3::new(0.0, 0.0, 1e4)),
    ];
    let basis = Basis::new(bands);
    let shapes: [(&str, MeshData); 2] = [
        ("cube", samples::cuboid(Vec3::splat(-1.0), Vec3::splat(1.0))),
        ("uv sphere", samples::sphere(Vec3::ZERO, 1.0, 12)),
    ];
    for (name, mesh) in shapes {
        let mut unit: Option<Vec<f32>> = None;
        for (scale, offset) in cases {
            let mut m = mesh.clone();
            for p in &mut m.positions {
                *p = *p * scale + offset;
            }
            let normals = m.normals.clone();
            let s = scene(vec![m]);
            let t = transfer::bake(
                &s,
                &shadowed(bands, samples, PointSet::Sobol, Importance::Cosine),
                &|_| {},
            );
            let g = all_values(&t);
            // Band 0 counts visible rays exactly: each visible ray adds y00/N.
            let blocked: f64 = g
                .chunks_exact(4)
                .map(|v| (1.0 - f64::from(v[0]) / Y00) * samples as f64)
                .sum();
            let fraction = blocked / t.rays as f64;
            let mut exact = vec![0.0; 4];
            let mut worst = 0.0_f64;
            for (v, n) in g.chunks_exact(4).zip(&normals) {
                sh::unshadowed_transfer(&basis, n.as_dvec3().normalize(), &mut exact);
                for (a, b) in v.iter().zip(&exact) {
                    worst = worst.max((f64::from(*a) - b).abs());
                }
            }
            eprintln!(
                "{name} ×{scale:e} at {offset}: blocked fraction {fraction:.1e}, max |g − exact| \
                 {worst:.4}"
            );
            assert!(
                fraction < 1e-4,
                "{name} ×{scale} at {offset}: {fraction} blocked"
            );
            // |y_1m| ≤ 0.4886: 4 plain-MC standard errors at N rays bounds the noise.
            assert!(
                worst < 4.0 * 0.4886 / (samples as f64).sqrt(),
                "{name}: {worst}"
            );
            match &unit {
                None => unit = Some(g),
                Some(u) => {
                    let d = u
                        .iter()
                        .zip(&g)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0_f32, f32::max);
                    assert!(d < 1e-6, "{name} ×{scale} at {offset}: differs by {d}");
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Degenerate geometry, through the whole bake path (glTF in → bake::bake → glTF out)

struct Case {
    name: &'static str,
    positions: Vec<[f32; 3]>,
    normals: Option<Vec<[f32; 3]>>,
    indices: Vec<u32>,
}

fn bake_case(dir: &Path, case: &Case, kind: TransferKind) -> Vec<f32> {
    let input = dir.join(format!("{}.gltf", case.name.replace(' ', "_")));
    common::write_mesh_gltf(
        &input,
        &case.positions,
        case.normals.as_deref(),
        &case.indices,
    );
    let out = dir.join("out.glb");
    let opts = BakeOptions {
        transfer: TransferOptions {
            kind,
            bands: 3,
            samples: 64,
            bounces: 2,
            ..TransferOptions::default()
        },
        ..BakeOptions::default()
    };
    bake::bake(
        &input,
        &out,
        &[EnvInput::default_env(64, 32)],
        &opts,
        &|_, _| {},
    )
    .unwrap_or_else(|e| panic!("{}: {e}", case.name));
    let doc = common::read_doc(&out);
    let (bands, values) = doc.coefficients(0, 0);
    assert_eq!(bands, 3);
    values
}

/// Visible fraction g_0 / y_00 of vertex `v` (9 coefficients per vertex).
fn vis(values: &[f32], v: usize) -> f64 {
    f64::from(values[v * 9]) / Y00
}

/// The README's "Stability" table, asserted: every case bakes without NaN (shadowed and
/// interreflected), with the documented outcome.
#[test]
fn degenerate_geometry_bakes_without_nan_and_with_the_documented_outcome() {
    let dir = common::tempdir();
    let up = [0.0, 1.0, 0.0];
    let quad =
        |y: f32, h: f32| -> Vec<[f32; 3]> { vec![[-h, y, -h], [h, y, -h], [h, y, h], [-h, y, h]] };
    let cases = vec![
        // 0: zero-area triangles (collinear corners, a repeated index) next to a real one.
        Case {
            name: "zero area",
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            normals: Some(vec![up; 4]),
            indices: vec![0, 1, 2, 0, 0, 1, 0, 3, 1],
        },
        // 1: duplicate vertices: two triangles with coincident corners, not shared.
        Case {
            name: "duplicates",
            positions: vec![
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 1.0],
                [1.0, 0.0, 0.0],
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 1.0],
                [1.0, 0.0, 0.0],
            ],
            normals: Some(vec![up; 6]),
            indices: vec![0, 1, 2, 3, 4, 5],
        },
        // 2: zero-length and NaN normals on a flat floor quad.
        Case {
            name: "bad normals",
            positions: quad(0.0, 1.0),
            normals: Some(vec![[0.0; 3], [f32::NAN, 0.0, 0.0], up, [0.0, 1e-30, 0.0]]),
            indices: vec![0, 2, 1, 0, 3, 2],
        },
        // 3: non-manifold edge: three triangles share the edge (0, 1) — floor, wall, and a fin.
        Case {
            name: "non-manifold",
            positions: vec![
                [0.0, 0.0, -1.0],
                [0.0, 0.0, 1.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [-1.0, 0.7, 0.0],
            ],
            normals: Some(vec![up, up, up, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
            indices: vec![0, 1, 2, 0, 3, 1, 0, 4, 1],
        },
        // 4: a single triangle.
        Case {
            name: "single triangle",
            positions: vec![[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]],
            normals: Some(vec![up; 3]),
            indices: vec![0, 1, 2],
        },
        // 5: an open plane (facing +Y, half-size 100 at y = 1) seen from below by a small
        // upward-facing triangle at y = 0.
        Case {
            name: "plane from below",
            positions: [
                quad(1.0, 100.0),
                vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.01], [0.01, 0.0, 0.0]],
            ]
            .concat(),
            normals: Some(vec![up; 7]),
            indices: vec![0, 2, 1, 0, 3, 2, 4, 5, 6],
        },
        // 6: a thin double-sided sheet: two coincident quads, one facing +Y, one −Y.
        Case {
            name: "double-sided sheet",
            positions: [quad(0.0, 1.0), quad(0.0, 1.0)].concat(),
            normals: Some([vec![up; 4], vec![[0.0, -1.0, 0.0]; 4]].concat()),
            indices: vec![0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7],
        },
        // 7: the same sheet 1e-5 thick (front at y = 1e-5, back at 0).
        Case {
            name: "thin sheet",
            positions: [quad(1e-5, 1.0), quad(0.0, 1.0)].concat(),
            normals: Some([vec![up; 4], vec![[0.0, -1.0, 0.0]; 4]].concat()),
            indices: vec![0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7],
        },
    ];
    // A non-finite POSITION is refused with an input error naming the file and the accessor.
    let nan = dir.path().join("nan_position.gltf");
    common::write_mesh_gltf(
        &nan,
        &[[0.0, 0.0, 0.0], [f32::NAN, 0.0, 1.0], [1.0, 0.0, 0.0]],
        Some(&[up; 3]),
        &[0, 1, 2],
    );
    let err = bake::bake(
        &nan,
        &dir.path().join("never.glb"),
        &[EnvInput::default_env(64, 32)],
        &BakeOptions {
            transfer: TransferOptions::default(),
            ..BakeOptions::default()
        },
        &|_, _| {},
    )
    .expect_err("NaN position");
    let msg = err.to_string();
    assert!(
        msg.contains("nan_position.gltf")
            && msg.contains("/accessors/0")
            && msg.contains("not finite"),
        "{msg}"
    );
    assert!(!dir.path().join("never.glb").exists());
    for kind in [TransferKind::Shadowed, TransferKind::Interreflected] {
        for case in &cases {
            let g = bake_case(dir.path(), case, kind);
            assert_eq!(g.len(), case.positions.len() * 9, "{}", case.name);
            assert!(
                g.iter().all(|x| x.is_finite()),
                "{} {kind:?}: NaN",
                case.name
            );
            let v: Vec<f64> = (0..case.positions.len()).map(|k| vis(&g, k)).collect();
            eprintln!("{:>18} {kind:?}: visible fractions {v:.4?}", case.name);
            let open = |k: usize| (v[k] - 1.0).abs() < 1e-6;
            match case.name {
                // Degenerate triangles occlude nothing; all four vertices see the open sky.
                "zero area" | "duplicates" | "single triangle" => {
                    assert!((0..v.len()).all(open), "{}: {v:?}", case.name);
                }
                // Bad normals are replaced by the face normal (+Y): they see the whole sky and
                // equal the good vertex's transfer up to noise.
                "bad normals" => {
                    assert!((0..4).all(open), "{v:?}");
                    for k in [0, 1, 3] {
                        let d = (g[k * 9 + 2] - g[2 * 9 + 2]).abs();
                        assert!(d < 0.1, "vertex {k}: y_1^0 coefficient differs by {d}");
                    }
                }
                // Every vertex of the fin sees part of its hemisphere, finitely: in [0, 1].
                "non-manifold" => {
                    assert!(v.iter().all(|x| (0.0..=1.0 + 1e-6).contains(x)), "{v:?}");
                    assert!(v[2] < 1.0 && v[2] > 0.5, "floor corner {v:?}");
                }
                // The plane's vertices see the sky; the receiver below sees the plane's back
                // (planes occlude from both sides): visible fraction ≈ 1 − 100²/(100² + 1).
                "plane from below" => {
                    assert!((0..4).all(open), "{v:?}");
                    assert!((4..7).all(|k| v[k] < 1e-3), "{v:?}");
                }
                // Each side sees its own hemisphere unoccluded by the other (no acne).
                "double-sided sheet" | "thin sheet" => {
                    assert!((0..8).all(|k| v[k] > 0.999), "{}: {v:?}", case.name);
                }
                _ => unreachable!(),
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Convergence

/// The exact transfer (3 bands) of an upward vertex at the origin beside an infinitely long
/// wall x = 1 of height H = 1 (elevation α = 45°): the wall hides the lune ψ ∈ (0, α) of
/// directions d = (r cos ψ, r sin ψ, z) (ψ about the wall's axis +Z, from +X toward +Y), so
/// g_i = ∫_{ψ∈(α,π)} ∫_z y_i(d)·d_y/π dz dψ, integrated by Gauss–Legendre in ψ and in
/// u = asin z (smooth trigonometric integrand). g_0 = y00·(1 + cos α)/2 in closed form.
fn lune_transfer(alpha: f64) -> Vec<f64> {
    let basis = Basis::new(3);
    let mut y = vec![0.0; 9];
    let mut g = vec![0.0; 9];
    let (x, w) = gauss_legendre(48);
    for (xp, wp) in x.iter().zip(&w) {
        let psi = alpha + (PI - alpha) * 0.5 * (xp + 1.0);
        for (xu, wu) in x.iter().zip(&w) {
            let u = 0.5 * PI * xu;
            let (z, r) = (u.sin(), u.cos());
            let d = DVec3::new(r * psi.cos(), r * psi.sin(), z);
            basis.eval(d, &mut y);
            let weight = wp * 0.5 * (PI - alpha) * wu * 0.5 * PI * r * d.y / PI;
            for (gi, yi) in g.iter_mut().zip(&y) {
                *gi += weight * yi;
            }
        }
    }
    g
}

/// Fitted log-log slope of the RMS coefficient error against the sample count (16…4096) for a
/// half-lit vertex beside a wall (the closed form above): plain Monte Carlo ≈ −0.5 ± 0.1;
/// stratified and Owen-scrambled Sobol' steeper than −0.6 (theory −0.75 for a discontinuous
/// integrand in 2-D).
#[test]
fn convergence_rates_match_theory() {
    let alpha = PI / 4.0;
    let exact = lune_transfer(alpha);
    assert!(
        (exact[0] - Y00 * (1.0 + alpha.cos()) / 2.0).abs() < 1e-12,
        "{}",
        exact[0]
    );
    // The wall: x = 1, y ∈ [−1, 1], z ∈ [−1e3, 1e3] (missing ends: < 1e-6 of the weight).
    let copies = if RELEASE { 256 } else { 64 };
    let wall = MeshData {
        positions: vec![
            Vec3::new(1.0, -1.0, -1e3),
            Vec3::new(1.0, -1.0, 1e3),
            Vec3::new(1.0, 1.0, 1e3),
            Vec3::new(1.0, 1.0, -1e3),
        ],
        normals: vec![Vec3::NAN; 4], // not traced itself
        indices: vec![0, 1, 2, 0, 2, 3],
    };
    // Independent copies of the probe vertex (each its own sample stream).
    let probes = MeshData {
        positions: vec![Vec3::ZERO; copies],
        normals: vec![Vec3::Y; copies],
        indices: Vec::new(),
    };
    let s = scene(vec![probes, wall]);
    let ns = [16_usize, 64, 256, 1024, 4096];
    let mut slopes = Vec::new();
    for (sampler, lo, hi) in [
        (PointSet::Uniform, -0.6, -0.4),
        (PointSet::Stratified, -1.5, -0.6),
        (PointSet::Sobol, -1.5, -0.6),
        (PointSet::Fibonacci, -2.0, 0.0),
    ] {
        let mut rms = Vec::new();
        for &n in &ns {
            let t = transfer::bake(&s, &shadowed(3, n, sampler, Importance::Cosine), &|_| {});
            let sum: f64 = t.coeffs[0]
                .chunks_exact(9)
                .flat_map(|v| {
                    v.iter()
                        .zip(&exact)
                        .map(|(a, b)| (f64::from(*a) - b).powi(2))
                })
                .sum();
            rms.push((sum / copies as f64).sqrt());
        }
        let slope = loglog_slope(&ns.map(|n| n as f64), &rms);
        eprintln!(
            "{:>10}: RMS error {} → slope {slope:.3}",
            sampler.name(),
            rms.iter()
                .map(|e| format!("{e:.2e}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
        slopes.push(slope);
        assert!(
            (lo..hi).contains(&slope),
            "{}: slope {slope} outside [{lo}, {hi})",
            sampler.name()
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The measurement behind the default sampler

/// The default environment at `bands` bands.
fn default_env_sh(bands: usize) -> ShRgb {
    let env = EnvInput::default_env(256, 128)
        .project(bands)
        .expect("default env");
    ShRgb {
        bands,
        coeffs: env.coefficients,
    }
}

/// Sample counts of the measurement.
const COUNTS: [usize; 3] = [64, 256, 1024];

/// One row of the measurement: a sampler × importance and its relative errors at [`COUNTS`].
type Row = (PointSet, Importance, [f64; 3]);

/// RMS shaded-radiance error (mean of R, G, B under the default environment, 3 bands) over the
/// selected vertices of `scene`, as a fraction of the RMS reference radiance, for every
/// sampler × importance at [`COUNTS`] rays, against a `ref_samples`-ray reference (Sobol',
/// cosine, another seed). A second reference with a third seed estimates the reference's own
/// error e_ref (their difference is √2·e_ref); each reported error is √(measured² − e_ref²),
/// the error of the estimate itself (independent errors add in quadrature). Returns the rows
/// and e_ref.
fn measure(
    label: &str,
    scene: &Scene,
    select: &(dyn Fn(u64) -> bool + Sync),
    ref_samples: usize,
) -> (Vec<Row>, f64) {
    let env = default_env_sh(3);
    let mut selected = Vec::new();
    let mut g = 0_u64;
    for pl in &scene.placements {
        for _ in 0..pl.positions.len() {
            if select(g) {
                selected.push(g as usize);
            }
            g += 1;
        }
    }
    let shade = |opts: &TransferOptions| -> Vec<f64> {
        let t = transfer::bake_vertices(scene, opts, select, &|_| {});
        let all = all_values(&t);
        selected
            .iter()
            .map(|&v| {
                let r = transfer::radiance(&all[v * 9..v * 9 + 9], &env);
                (f64::from(r[0]) + f64::from(r[1]) + f64::from(r[2])) / 3.0
            })
            .collect()
    };
    let rms = |a: &[f64], b: &[f64]| -> f64 {
        (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
    };
    let reference_opts = |seed| TransferOptions {
        seed,
        ..shadowed(3, ref_samples, PointSet::Sobol, Importance::Cosine)
    };
    let reference = shade(&reference_opts(1_000_003));
    let second = shade(&reference_opts(2_000_003));
    let scale = (reference.iter().map(|x| x * x).sum::<f64>() / reference.len() as f64).sqrt();
    let ref_err = rms(&reference, &second) / 2f64.sqrt() / scale;
    let mut rows = Vec::new();
    for sampler in PointSet::ALL {
        for importance in Importance::ALL {
            let mut e = [0.0; 3];
            for (k, n) in COUNTS.into_iter().enumerate() {
                let m = rms(&shade(&shadowed(3, n, sampler, importance)), &reference) / scale;
                e[k] = (m * m - ref_err * ref_err).max(0.0).sqrt();
            }
            rows.push((sampler, importance, e));
        }
    }
    eprintln!(
        "{label}: {} vertices, reference {ref_samples} rays (own error {:.3}%); RMS shaded \
         radiance error, % of RMS radiance, at 64 / 256 / 1024 rays:",
        selected.len(),
        100.0 * ref_err
    );
    for (s, i, e) in &rows {
        eprintln!(
            "  {:>10} {:>7}: {:6.3} {:6.3} {:6.3}",
            s.name(),
            i.name(),
            100.0 * e[0],
            100.0 * e[1],
            100.0 * e[2]
        );
    }
    (rows, ref_err)
}

/// Which sampler × importance gives the lowest error at equal rays, on the sample scene and on
/// one corpus mesh (Duck). Score of a combination: the geometric mean, over every scene and
/// sample count, of its error divided by the best combination's error there (1 = best
/// everywhere). `TransferOptions::default()` must have the lowest score (within 3%: at this
/// test's size Fibonacci and Sobol' are within ±5% of each other), every reference must be ≪
/// (below a third of, so under 11% of the squared error it is removed from) the errors it
/// judges, and plain uniform sampling must be at least 2× worse than the default. `SHBAKE_MEASURE_FULL=1` measures 3× the vertices
/// with a 16384-ray reference (the numbers quoted at [`TransferOptions::default`]).
#[test]
fn the_default_sampler_is_the_measured_best() {
    let full = std::env::var_os("SHBAKE_MEASURE_FULL").is_some();
    let (stride_scene, stride_duck, ref_samples) = match (RELEASE, full) {
        (_, true) => (8, 3, 16384),
        (true, false) => (24, 9, 8192),
        (false, false) => (401, 127, 8192),
    };
    let mut scenes: Vec<(String, Scene, u64)> = Vec::new();
    let sample = scene(
        samples::sample_scene()
            .into_iter()
            .map(|(_, m, _)| m)
            .collect(),
    );
    scenes.push(("sample scene".into(), sample, stride_scene));
    // Debug builds: the sample scene only (the measurement is a release-mode check). Release
    // builds rank on both scenes, as the table at `TransferOptions::default` does; the sample
    // scene alone is too small to separate Fibonacci from Sobol' (a corpus-less run skips).
    if RELEASE {
        let Some(corpus) = common::corpus() else {
            return;
        };
        let path = corpus.join("models/Duck/glTF-Binary/Duck.glb");
        let asset = shbake::scene::asset::read(&path).expect("Duck");
        let duck = shbake::scene::import::import(&asset, None).expect("Duck import");
        scenes.push(("Duck.glb".into(), duck, stride_duck));
    }
    let d = TransferOptions::default();
    let mut log_ratio = vec![0.0_f64; PointSet::ALL.len() * Importance::ALL.len()];
    let mut cells = 0;
    let mut keys = Vec::new();
    for (label, s, stride) in &scenes {
        let (rows, ref_err) = measure(label, s, &|g| g % stride == 0, ref_samples);
        keys = rows.iter().map(|r| (r.0, r.1)).collect();
        for k in 0..3 {
            let best = rows.iter().map(|r| r.2[k]).fold(f64::INFINITY, f64::min);
            assert!(
                ref_err < if RELEASE { best / 3.0 } else { best / 2.0 },
                "{label}: reference error {ref_err} vs {best}"
            );
            for (acc, r) in log_ratio.iter_mut().zip(&rows) {
                *acc += (r.2[k] / best).ln();
            }
            cells += 1;
            let of = |s: PointSet, i: Importance| {
                rows.iter().find(|r| r.0 == s && r.1 == i).expect("row").2[k]
            };
            let default_err = of(d.sampler, d.importance);
            let uniform = of(PointSet::Uniform, Importance::Cosine);
            assert!(
                default_err < 0.5 * uniform,
                "{label}: {default_err} vs {uniform}"
            );
        }
    }
    let scores: Vec<f64> = log_ratio
        .iter()
        .map(|l| (l / f64::from(cells)).exp())
        .collect();
    eprintln!(
        "score (geometric mean of error / best error over scenes and counts): {}",
        keys.iter()
            .zip(&scores)
            .map(|((s, i), v)| format!("{}×{} {v:.3}", s.name(), i.name()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let best = scores.iter().copied().fold(f64::INFINITY, f64::min);
    let default_score = keys
        .iter()
        .zip(&scores)
        .find(|(k, _)| **k == (d.sampler, d.importance))
        .expect("default")
        .1;
    // Debug builds measure too few vertices to rank close combinations.
    if RELEASE {
        assert!(
            *default_score <= 1.03 * best,
            "default {}×{} scores {default_score}, the best {best}",
            d.sampler.name(),
            d.importance.name()
        );
    }
}
