//! Environment layouts (equirect fast path, angular probes, cube maps) and projection speed.

use crate::common;

use shbake::env::{project, EnvMap};
use std::time::Instant;

/// Projection throughput at 2048×1024, 3 bands (printed; meaningful in release builds).
#[test]
fn projection_throughput_2048x1024_3_bands() {
    let (w, h) = (2048, 1024);
    let env = EnvMap::from_fn(w, h, |d| [(1.0 + d.x) as f32, d.y.abs() as f32, 0.5]);
    let _ = project(&env, 3, 0.0);
    let reps = if cfg!(debug_assertions) { 1 } else { 20 };
    let t = Instant::now();
    let mut dc = 0.0;
    for _ in 0..reps {
        dc += project(&env, 3, 0.0).coeffs[0][2];
    }
    let secs = t.elapsed().as_secs_f64() / f64::from(reps);
    eprintln!(
        "projection 2048x1024, 3 bands: {:.2} ms, {:.0} Mpixels/s",
        secs * 1e3,
        (w * h) as f64 / secs / 1e6
    );
    // The part the exact integration added: the per-row latitude integrals.
    let basis = shbake::math::sh::Basis::new(3);
    let rule = shbake::env::LatitudeRule::new(3, h);
    let (mut f, mut s) = (vec![0.0; 9], vec![0.0; 9]);
    let t = Instant::now();
    let mut acc = 0.0;
    for row in 0..h {
        rule.row_integrals(&basis, row, &mut f, &mut s);
        acc += f[0];
    }
    eprintln!(
        "  of which latitude integrals ({h} rows): {:.3} ms",
        t.elapsed().as_secs_f64() * 1e3
    );
    // Σ_rows ∫ y_0 dz = 2·K_0 (times 2π per row of azimuth, applied elsewhere).
    assert!(
        (acc - 2.0 * 0.282_094_791_773_878_14).abs() < 1e-14,
        "{acc}"
    );
    // 0.5 constant in blue: L_0 = 0.5·√(4π) per repetition.
    let want = 0.5 * (4.0 * std::f64::consts::PI).sqrt() * f64::from(reps);
    assert!((dc - want).abs() < 1e-6 * want, "{dc} vs {want}");
}

/// The latitude rule of the exact pixel-patch projection: the default node counts agree with
/// three times as many nodes to rounding, for every band count up to 20 and short maps.
#[test]
fn latitude_rule_is_converged() {
    use shbake::env::LatitudeRule;
    use shbake::math::sh::Basis;
    let mut worst = 0.0_f64;
    for bands in [1, 2, 3, 5, 9, 20] {
        let basis = Basis::new(bands);
        let n = basis.len();
        let (mut a, mut b, mut s) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for h in [1, 2, 3, 7, 64, 1024] {
            let rule = LatitudeRule::new(bands, h);
            let extra = 12 * (bands as f64 * std::f64::consts::PI / h as f64).ceil() as usize;
            let fine = LatitudeRule::with_nodes(3 * bands + 3, 3 * bands + 40 + extra, h);
            for row in (0..h).step_by((h / 8).max(1)).chain([h - 1]) {
                rule.row_integrals(&basis, row, &mut a, &mut s);
                fine.row_integrals(&basis, row, &mut b, &mut s);
                for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                    if (x - y).abs() > 1e-13 {
                        eprintln!("bands {bands} h {h} row {row} i {i}: {x} vs {y}");
                    }
                    worst = worst.max((x - y).abs());
                }
            }
        }
    }
    eprintln!("latitude rule vs 3x nodes: max difference {worst:.2e}");
    assert!(worst < 1e-13, "{worst:e}");
}

use glam::{DQuat, DVec3};
use shbake::env::layout::{draw, face_rect_solid_angle, face_texel, Layout, STRIP_FACES};
use shbake::env::{load_env, project_layout, LayoutChoice, LoadOptions};
use shbake::math::quadrature::{gauss_legendre, sphere_for_bands};
use shbake::math::sh::Basis;
use std::f64::consts::PI;

const CUBES: [(Layout, usize, usize); 4] = [
    (Layout::CrossHorizontal, 128, 96),
    (Layout::CrossVertical, 96, 128),
    (Layout::StripVertical, 32, 192),
    (Layout::StripHorizontal, 192, 32),
];

fn total_solid_angle(layout: Layout, w: usize, h: usize) -> f64 {
    let mut t = 0.0;
    for row in 0..h {
        for col in 0..w {
            if let Some((d, dw)) = layout.texel(w, h, col, row) {
                assert!((d.length() - 1.0).abs() < 1e-12);
                t += dw;
            }
        }
    }
    t
}

#[test]
fn texel_solid_angles_sum_to_4pi() {
    for (layout, w, h) in CUBES {
        let t = total_solid_angle(layout, w, h);
        assert!((t - 4.0 * PI).abs() < 1e-11, "{layout:?}: {t}");
    }
    let t = total_solid_angle(Layout::Angular, 256, 256);
    eprintln!("angular 256x256: Σ ΔΩ − 4π = {:.2e}", t - 4.0 * PI);
    assert!((t - 4.0 * PI).abs() < 2e-3, "angular: {t}");
}

/// The atan formula against a Gauss–Legendre integral of dω = dx dy / (x² + y² + 1)^{3/2}.
#[test]
fn face_texel_solid_angle_matches_quadrature() {
    let (xs, ws) = gauss_legendre(20);
    for (x0, x1, y0, y1) in [
        (-1.0, -0.75, 0.75, 1.0),
        (-0.1, 0.2, -0.05, 0.3),
        (0.9, 1.0, 0.0, 0.1),
    ] {
        let mut q = 0.0;
        for (&a, &wa) in xs.iter().zip(&ws) {
            let x = 0.5 * (x0 + x1) + 0.5 * (x1 - x0) * a;
            for (&b, &wb) in xs.iter().zip(&ws) {
                let y = 0.5 * (y0 + y1) + 0.5 * (y1 - y0) * b;
                q += 0.25 * (x1 - x0) * (y1 - y0) * wa * wb / (x * x + y * y + 1.0).powf(1.5);
            }
        }
        let exact = face_rect_solid_angle(x0, x1, y0, y1);
        assert!((q - exact).abs() < 1e-14, "{exact} vs {q}");
    }
}

/// Pinned axis mapping: the centre texel of each cell looks along the documented axis, and
/// each face is seen from inside without mirroring (right = forward × up).
#[test]
fn cube_cells_look_along_the_documented_axes() {
    let cell_dir = |layout: Layout, w: usize, h: usize, cx: usize, cy: usize, s: usize| {
        layout
            .texel(w, h, cx * s + s / 2, cy * s + s / 2)
            .map(|t| t.0)
    };
    let near = |a: Option<DVec3>, b: DVec3| a.is_some_and(|a| (a - b).length() < 0.1);
    let (w, h, s) = (64, 48, 16);
    let hc = Layout::CrossHorizontal;
    assert!(near(cell_dir(hc, w, h, 1, 0, s), DVec3::Y));
    assert!(near(cell_dir(hc, w, h, 0, 1, s), DVec3::X));
    assert!(near(cell_dir(hc, w, h, 1, 1, s), DVec3::Z));
    assert!(near(cell_dir(hc, w, h, 2, 1, s), -DVec3::X));
    assert!(near(cell_dir(hc, w, h, 3, 1, s), -DVec3::Z));
    assert!(near(cell_dir(hc, w, h, 1, 2, s), -DVec3::Y));
    assert!(hc.texel(w, h, 0, 0).is_none(), "unused cell");
    // Continuity across the +Z / −X edge: the last column of +Z and the first of −X meet.
    let a = hc.texel(w, h, 2 * s - 1, s + s / 2).map(|t| t.0);
    let b = hc.texel(w, h, 2 * s, s + s / 2).map(|t| t.0);
    assert!(matches!((a, b), (Some(a), Some(b)) if (a - b).length() < 0.1));
    let vc = Layout::CrossVertical;
    let (w, h) = (48, 64);
    assert!(near(cell_dir(vc, w, h, 1, 3, s), -DVec3::Z));
    // The −Z cell of the vertical cross is upside down: its top row borders −Y.
    assert!(vc
        .texel(w, h, s + s / 2, 3 * s)
        .is_some_and(|t| t.0.y < -0.6));
    let axes = [
        DVec3::X,
        -DVec3::X,
        DVec3::Y,
        -DVec3::Y,
        DVec3::Z,
        -DVec3::Z,
    ];
    for (f, axis) in STRIP_FACES.iter().zip(axes) {
        assert_eq!(f.forward, axis);
        assert!(
            (f.forward.cross(f.up) - f.right).length() < 1e-15,
            "mirrored face {f:?}"
        );
        let (d, _) = face_texel(f, 8, 4, 4);
        assert!(d.dot(axis) > 0.9);
    }
    // OpenEXR's +X face: image top is +Y, left column is −Z (ImfEnvmap.cpp).
    let (d, _) = face_texel(&STRIP_FACES[0], 8, 0, 0);
    assert!(d.y > 0.0 && d.z < 0.0);
    // Angular map: centre −Z, right +X, top +Y, rim +Z.
    let a = Layout::Angular;
    assert!(a
        .texel(65, 65, 32, 32)
        .is_some_and(|t| (t.0 + DVec3::Z).length() < 1e-12));
    assert!(a.texel(64, 64, 48, 32).is_some_and(|t| t.0.x > 0.9));
    assert!(a.texel(64, 64, 32, 16).is_some_and(|t| t.0.y > 0.9));
    assert!(a.texel(64, 64, 63, 32).is_some_and(|t| t.0.z > 0.9));
}

#[test]
fn auto_detection_by_aspect_and_attribute() {
    assert_eq!(Layout::detect(512, 256, None), Layout::Equirect);
    assert_eq!(Layout::detect(256, 256, None), Layout::Angular);
    assert_eq!(Layout::detect(400, 300, None), Layout::CrossHorizontal);
    assert_eq!(Layout::detect(300, 400, None), Layout::CrossVertical);
    assert_eq!(Layout::detect(64, 384, None), Layout::StripVertical);
    assert_eq!(Layout::detect(384, 64, None), Layout::StripHorizontal);
    assert_eq!(Layout::detect(500, 300, None), Layout::Equirect);
    assert_eq!(Layout::detect(256, 1536, Some(true)), Layout::StripVertical);
    assert_eq!(Layout::detect(256, 256, Some(false)), Layout::Equirect);
    assert_eq!(
        Layout::resolve(LayoutChoice::Cross, 300, 400, None),
        Ok(Layout::CrossVertical)
    );
    assert!(Layout::resolve(LayoutChoice::Cross, 512, 256, None).is_err());
    assert!(Layout::resolve(LayoutChoice::Faces, 10, 61, None).is_err());
    assert!(Layout::resolve(LayoutChoice::Cross, 402, 301, None).is_err());
}

/// A smooth radiance (degree ≤ 2 polynomial, so its 3-band projection is exact by quadrature).
fn poly(d: DVec3) -> [f64; 3] {
    [
        1.0 + 0.5 * d.x - 0.3 * d.y * d.z,
        0.8 + 0.4 * d.z + 0.2 * d.y,
        0.6 + 0.3 * d.x * d.x - 0.2 * d.x * d.y,
    ]
}

#[test]
fn every_layout_projects_a_smooth_map_like_the_exact_integral() {
    let bands = 3;
    let basis = Basis::new(bands);
    let mut exact = vec![[0.0; 3]; 9];
    for (d, w) in sphere_for_bands(4) {
        let y = basis.eval_vec(d);
        let f = poly(d);
        for (e, yi) in exact.iter_mut().zip(&y) {
            for ch in 0..3 {
                e[ch] += w * f[ch] * yi;
            }
        }
    }
    let f32x3 = |d: DVec3| {
        let v = poly(d);
        [v[0] as f32, v[1] as f32, v[2] as f32]
    };
    let mut cases: Vec<(Layout, usize, usize, f64)> =
        CUBES.iter().map(|&(l, w, h)| (l, w, h, 2e-3)).collect();
    cases.push((Layout::Angular, 256, 256, 2e-3));
    cases.push((Layout::Equirect, 256, 128, 2e-4));
    for (layout, w, h, tol) in cases {
        let img = draw(layout, w, h, f32x3);
        let sh = project_layout(&img, layout, bands).unwrap_or_else(|e| panic!("{e}"));
        let err = sh
            .coeffs
            .iter()
            .zip(&exact)
            .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs()))
            .fold(0.0, f64::max);
        eprintln!("{layout:?} {w}x{h}: max coefficient error {err:.2e}");
        assert!(err < tol * exact[0][0], "{layout:?}: {err:e}");
    }
}

fn corpus_exr(name: &str) -> Option<std::path::PathBuf> {
    common::corpus_path(&format!("env/exr/{name}"))
}

/// KernerEnvCube.exr and KernerEnvLatLong.exr are the same environment in OpenEXR's two
/// layouts. The cube is read in OpenEXR's axes (= glTF axes); equirect files keep the three.js
/// mapping, so the lat-long file matches after the −90° Y rotation between the two
/// conventions (spec/environment.md).
#[test]
fn kerner_cube_and_latlong_agree() {
    let (Some(cube), Some(ll)) = (
        corpus_exr("KernerEnvCube.exr"),
        corpus_exr("KernerEnvLatLong.exr"),
    ) else {
        return;
    };
    let opts = LoadOptions::default();
    let (cm, _) = load_env(&cube, &opts).unwrap_or_else(|e| panic!("{e}"));
    let (lm, _) = load_env(&ll, &opts).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(cm.layout, Layout::StripVertical);
    assert_eq!(lm.layout, Layout::Equirect);
    let bands = 4;
    let a = cm
        .project(bands, DQuat::IDENTITY)
        .unwrap_or_else(|e| panic!("{e}"));
    let b = lm
        .project(bands, DQuat::from_rotation_y(-PI / 2.0))
        .unwrap_or_else(|e| panic!("{e}"));
    let unrotated = lm
        .project(bands, DQuat::IDENTITY)
        .unwrap_or_else(|e| panic!("{e}"));
    let diff = |x: &shbake::env::ShRgb| {
        x.coeffs
            .iter()
            .zip(&a.coeffs)
            .skip(1)
            .flat_map(|(p, q)| (0..3).map(move |c| (p[c] - q[c]).abs()))
            .fold(0.0, f64::max)
    };
    let scale = a.coeffs[0][1];
    eprintln!(
        "Kerner cube vs latlong (DC {scale:.4}): rotated −90° {:.2e}, unrotated {:.2e}",
        diff(&b),
        diff(&unrotated)
    );
    assert!((a.coeffs[0][1] - b.coeffs[0][1]).abs() < 0.02 * scale);
    assert!(diff(&b) < 0.02 * scale, "{}", diff(&b));
    assert!(diff(&unrotated) > 3.0 * diff(&b));
}

#[test]
fn png_and_jpeg_are_srgb_decoded() {
    let dir = common::tempdir();
    let (w, h) = (8, 4);
    let mut img = image::RgbImage::new(w, h);
    for (x, _, p) in img.enumerate_pixels_mut() {
        *p = image::Rgb([(x * 30) as u8, 128, 255]);
    }
    let png = dir.path().join("ldr.png");
    img.save(&png).expect("save png");
    let (m, r) = load_env(&png, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.format, shbake::env::Format::Png);
    assert_eq!(m.layout, Layout::Equirect);
    let p = m.image.data[3];
    let lin = |c: f64| {
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    assert!((f64::from(p[0]) - lin(90.0 / 255.0)).abs() < 1e-6);
    assert!(
        (f64::from(p[1]) - 0.215_860_5).abs() < 1e-6,
        "sRGB 128 → 0.2159, got {}",
        p[1]
    );
    assert!((p[2] - 1.0).abs() < 1e-6);
    let jpg = dir.path().join("ldr.jpg");
    image::RgbImage::from_pixel(16, 8, image::Rgb([128, 128, 128]))
        .save(&jpg)
        .expect("save jpeg");
    let (m, r) = load_env(&jpg, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.format, shbake::env::Format::Jpeg);
    assert!((m.image.data[0][0] - 0.2159).abs() < 0.01);
    // A truncated PNG is an error naming the file.
    let bad = dir.path().join("bad.png");
    let bytes = std::fs::read(&png).expect("read");
    std::fs::write(&bad, &bytes[..bytes.len() / 2]).expect("write");
    let e = load_env(&bad, &LoadOptions::default()).expect_err("truncated");
    assert!(e.to_string().contains("bad.png"), "{e}");
}

#[test]
fn exr_layer_selection() {
    use exr::prelude::*;
    let dir = common::tempdir();
    let path = dir.path().join("layers.exr");
    let (w, h) = (8usize, 4usize);
    let layer = |name: &str, v: f32| {
        Layer::new(
            (w, h),
            LayerAttributes::named(name),
            Encoding::FAST_LOSSLESS,
            AnyChannels::sort(SmallVec::from_vec(vec![
                AnyChannel::new("R", FlatSamples::F32(vec![v; w * h])),
                AnyChannel::new("G", FlatSamples::F32(vec![v; w * h])),
                AnyChannel::new("B", FlatSamples::F32(vec![v; w * h])),
            ])),
        )
    };
    let image = Image::from_layers(
        ImageAttributes::new(IntegerBounds::from_dimensions((w, h))),
        vec![layer("diffuse", 1.0), layer("sky", 3.0)],
    );
    image.write().to_file(&path).expect("write exr");
    let get = |l: Option<&str>| {
        load_env(
            &path,
            &LoadOptions {
                layout: LayoutChoice::Auto,
                layer: l.map(str::to_string),
            },
        )
    };
    let first = get(None).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(first.0.image.data[0], [1.0; 3]);
    let sky = get(Some("sky")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sky.0.image.data[5], [3.0; 3]);
    let e = get(Some("nope")).expect_err("unknown layer");
    assert!(
        e.to_string().contains("nope") && e.to_string().contains("layers.exr"),
        "{e}"
    );
}

#[test]
fn intensity_and_exposure_scale_linearly() {
    assert_eq!(shbake::env::intensity_scale(2.0, 1.0), 4.0);
    assert_eq!(shbake::env::intensity_scale(1.0, -2.0), 0.25);
    let env = EnvMap::constant(16, 8, [1.0; 3]);
    let mut sh = project(&env, 2, 0.0);
    sh.scale(shbake::env::intensity_scale(3.0, 0.0));
    assert!((sh.coeffs[0][0] - 3.0 * (4.0 * PI).sqrt()).abs() < 1e-12);
}
