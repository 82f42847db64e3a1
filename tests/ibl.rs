//! `EXT_lights_image_based` compatibility output (src/env/ibl.rs, export's `add_ibl`):
//! the irradiance coefficients in that extension's (Babylon.js's) convention reconstruct the
//! same irradiance as our coefficients, the cube faces follow OpenGL's major-axis table, the
//! GGX prefilter matches its closed form at roughness 1, RGBD matches Babylon's encoder, and a
//! baked asset carries a light the Khronos validator accepts.

use crate::common;

use glam::{DMat3, DQuat, DVec3};
use shbake::bake::{BakeOptions, EnvInput};
use shbake::env::ibl::{self, Cube, IblOptions};
use shbake::env::{Layout, LayoutMap};
use shbake::math::sh::{clamped_cosine_zh, Basis};
use shbake::transfer::{TransferKind, TransferOptions};
use std::f64::consts::PI;

/// Deterministic pseudo-random numbers in [−1, 1) (64-bit LCG, high bits).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn dir(&mut self) -> DVec3 {
        loop {
            let v = DVec3::new(self.next(), self.next(), self.next());
            let l = v.length();
            if l > 0.1 && l <= 1.0 {
                return v / l;
            }
        }
    }
}

/// Babylon.js `SH3ylmBasisConstants` × `SH3ylmBasisTrigonometricTerms`
/// (core/Maths/sphericalPolynomial.ts), transliterated; direction = (x, y, z) of the lookup.
fn babylon_apply_sh3(lm: usize, d: DVec3) -> f64 {
    let constants = [
        (1.0 / (4.0 * PI)).sqrt(),
        -(3.0 / (4.0 * PI)).sqrt(),
        (3.0 / (4.0 * PI)).sqrt(),
        -(3.0 / (4.0 * PI)).sqrt(),
        (15.0 / (4.0 * PI)).sqrt(),
        -(15.0 / (4.0 * PI)).sqrt(),
        (5.0 / (16.0 * PI)).sqrt(),
        -(15.0 / (4.0 * PI)).sqrt(),
        (15.0 / (16.0 * PI)).sqrt(),
    ];
    let trig = match lm {
        0 => 1.0,
        1 => d.y,
        2 => d.z,
        3 => d.x,
        4 => d.x * d.y,
        5 => d.y * d.z,
        6 => 3.0 * d.z * d.z - 1.0,
        7 => d.x * d.z,
        _ => d.x * d.x - d.y * d.y,
    };
    constants[lm] * trig
}

/// Our irradiance: E(n) = Σ_{l ≤ 2} Â_l·L_lm·y_lm(n) (spec/conventions.md).
fn our_irradiance(coeffs: &[[f64; 3]], n: DVec3) -> [f64; 3] {
    let y = Basis::new(3).eval_vec(n);
    let mut e = [0.0; 3];
    for (i, (c, yi)) in coeffs.iter().zip(&y).enumerate().take(9) {
        let a = clamped_cosine_zh(shbake::math::sh::band_order(i).0);
        for ch in 0..3 {
            e[ch] += a * c[ch] * yi;
        }
    }
    e
}

fn random_coeffs(rng: &mut Lcg, bands: usize) -> Vec<[f64; 3]> {
    (0..bands * bands)
        .map(|_| [rng.next(), rng.next(), rng.next()])
        .collect()
}

/// A unit cube centred at the origin, written as `dir/box.glb`.
fn box_glb(dir: &std::path::Path) -> std::path::PathBuf {
    let input = dir.join("box.glb");
    shbake::samples::write_glb(
        &input,
        &[(
            "box",
            shbake::samples::cuboid(glam::Vec3::splat(-0.5), glam::Vec3::splat(0.5)),
            [0.8, 0.8, 0.8, 1.0],
        )],
    )
    .unwrap();
    input
}

#[test]
fn irradiance_coefficients_reconstruct_our_irradiance_in_babylons_basis() {
    let mut rng = Lcg(5);
    let mut worst = 0.0_f64;
    for bands in [3, 5] {
        for _ in 0..20 {
            let l = random_coeffs(&mut rng, bands);
            let e = ibl::irradiance_coefficients(&l);
            for _ in 0..50 {
                let n = rng.dir();
                let ours = our_irradiance(&l, n);
                let mut theirs = [0.0; 3];
                for (k, ek) in e.iter().enumerate() {
                    for ch in 0..3 {
                        theirs[ch] += ek[ch] * babylon_apply_sh3(k, n);
                    }
                }
                let lib = ibl::irradiance_at(&e, n);
                for ch in 0..3 {
                    worst = worst.max((ours[ch] - theirs[ch]).abs());
                    assert!((lib[ch] - theirs[ch]).abs() < 1e-12);
                }
            }
        }
    }
    eprintln!("max |E_ours(n) − E_babylon(n)| = {worst:.2e}");
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn conversion_is_the_sh_rotation_by_the_cyclic_axis_permutation() {
    // b_k(ω) = y_k(P·ω), P(X, Y, Z) = (Y, Z, X): E = Â·M(P)·L with M from math::rotate.
    let p = DMat3::from_cols(DVec3::Z, DVec3::X, DVec3::Y);
    assert_eq!(p * DVec3::new(1.0, 2.0, 3.0), DVec3::new(2.0, 3.0, 1.0));
    let q = DQuat::from_mat3(&p);
    let mut rng = Lcg(9);
    let l = random_coeffs(&mut rng, 3);
    let m = shbake::math::rotate::rotate(&l, q);
    let e = ibl::irradiance_coefficients(&l);
    for (i, (mi, ei)) in m.iter().zip(&e).enumerate() {
        let a = clamped_cosine_zh(shbake::math::sh::band_order(i).0);
        for ch in 0..3 {
            assert!((a * mi[ch] - ei[ch]).abs() < 1e-12, "{i} {ch}");
        }
    }
    // And the extension's basis is our basis at P·ω.
    for _ in 0..20 {
        let d = rng.dir();
        let y = Basis::new(3).eval_vec(p * d);
        for (a, b) in ibl::basis(d).iter().zip(&y) {
            assert!((a - b).abs() < 1e-14);
        }
    }
}

/// OpenGL ES 3.0 §3.8.10 (table 3.21), written independently of the library: face, s, t.
fn gl_major_axis(d: DVec3) -> (usize, f64, f64) {
    let (rx, ry, rz) = (d.x, d.y, d.z);
    let (ax, ay, az) = (rx.abs(), ry.abs(), rz.abs());
    let (face, sc, tc, ma) = if ax >= ay && ax >= az {
        if rx > 0.0 {
            (0, -rz, -ry, ax)
        } else {
            (1, rz, -ry, ax)
        }
    } else if ay >= az {
        if ry > 0.0 {
            (2, rx, rz, ay)
        } else {
            (3, rx, -rz, ay)
        }
    } else if rz > 0.0 {
        (4, rx, -ry, az)
    } else {
        (5, -rx, -ry, az)
    };
    (face, 0.5 * (sc / ma + 1.0), 0.5 * (tc / ma + 1.0))
}

#[test]
fn cube_faces_follow_the_opengl_major_axis_table_and_tile_the_sphere() {
    let size = 8;
    let mut total = 0.0;
    for f in 0..6 {
        for row in 0..size {
            for col in 0..size {
                let (d, dw) = ibl::face_texel(f, size, col, row);
                total += dw;
                let (gf, s, t) = gl_major_axis(d);
                assert_eq!(gf, f);
                let (s0, t0) = (
                    (col as f64 + 0.5) / size as f64,
                    (row as f64 + 0.5) / size as f64,
                );
                assert!(
                    (s - s0).abs() < 1e-12 && (t - t0).abs() < 1e-12,
                    "{f} {col} {row}"
                );
                assert_eq!(ibl::texel_of(d, size), Some((f, col, row)));
            }
        }
    }
    assert!((total - 4.0 * PI).abs() < 1e-12, "{total}");
    // Landmarks: face centres are the axes; the top-left texel of +X looks toward +Y and +Z.
    let axes = [
        DVec3::X,
        -DVec3::X,
        DVec3::Y,
        -DVec3::Y,
        DVec3::Z,
        -DVec3::Z,
    ];
    for (f, a) in axes.iter().enumerate() {
        assert!((ibl::face_texel(f, 1, 0, 0).0 - *a).length() < 1e-15);
    }
    let tl = ibl::face_texel(0, size, 0, 0).0;
    assert!(tl.y > 0.0 && tl.z > 0.0);
    let mut rng = Lcg(3);
    for _ in 0..1000 {
        let d = rng.dir();
        let (gf, s, t) = gl_major_axis(d);
        let (f, c, r) = ibl::texel_of(d, 16).unwrap();
        assert_eq!(f, gf);
        assert_eq!(c, ((s * 16.0).floor() as usize).min(15));
        assert_eq!(r, ((t * 16.0).floor() as usize).min(15));
    }
    assert_eq!(ibl::texel_of(DVec3::ZERO, 4), None);
    assert_eq!(ibl::texel_of(DVec3::new(f64::NAN, 0.0, 1.0), 4), None);
}

/// A smooth positive map: 1 + 0.5·Y + 0.3·X·Z + 0.2·Z (degree ≤ 2, so its irradiance and its
/// roughness-1 prefilter have closed forms through Â_l).
fn smooth(d: DVec3) -> f64 {
    1.0 + 0.5 * d.y + 0.3 * d.x * d.z + 0.2 * d.z
}

fn smooth_map(w: usize, h: usize) -> LayoutMap {
    LayoutMap {
        layout: Layout::Equirect,
        image: shbake::env::EnvMap::from_fn(w, h, |d| {
            let v = smooth(d) as f32;
            [v, 0.5 * v, 2.0 * v]
        }),
    }
}

#[test]
fn resampled_cube_holds_the_map_with_exact_solid_angles() {
    let map = smooth_map(256, 128);
    assert_eq!(
        ibl::base_size(&map, 128),
        64,
        "256-wide equirect fills a 64 cube"
    );
    // Coarser than the cube near its corners: those texels are filled from the s/2 level.
    let fine = ibl::resample(&map, 128, 1.0).unwrap();
    for f in 0..6 {
        for (k, p) in fine.faces[f].iter().enumerate() {
            let (d, _) = ibl::face_texel(f, 128, k % 128, k / 128);
            assert!((f64::from(p[0]) - smooth(d)).abs() < 0.05, "{f} {k}");
        }
    }
    let cube = ibl::resample(&map, 32, 2.0).unwrap();
    let basis = Basis::new(3);
    let mut proj = [0.0; 9];
    let mut worst = 0.0_f64;
    for f in 0..6 {
        for (k, p) in cube.faces[f].iter().enumerate() {
            let (d, dw) = ibl::face_texel(f, 32, k % 32, k / 32);
            worst = worst.max((f64::from(p[0]) - 2.0 * smooth(d)).abs());
            assert!((p[1] * 4.0 - p[2]).abs() < 1e-5);
            let y = basis.eval_vec(d);
            for (a, yi) in proj.iter_mut().zip(&y) {
                *a += f64::from(p[0]) * yi * dw;
            }
        }
    }
    eprintln!("resample: max texel error {worst:.2e} (value ~2)");
    assert!(worst < 0.05, "{worst}");
    let exact = shbake::env::project(&map.image, 3, 0.0);
    for (i, (a, b)) in proj.iter().zip(&exact.coeffs).enumerate() {
        assert!(
            (a - 2.0 * b[0]).abs() < 2e-3 * 2.0 * exact.coeffs[0][0],
            "{i}: {a} vs {}",
            2.0 * b[0]
        );
    }
    assert_eq!(ibl::downsample(&cube).size, 16);
}

#[test]
fn ggx_prefilter_at_roughness_one_is_the_cosine_convolution() {
    // α = 1: D is constant, the weight is max(R·l, 0), so the level is E(R)/π.
    let map = smooth_map(256, 128);
    let src = ibl::resample(&map, 32, 1.0).unwrap();
    let sh = shbake::env::project(&map.image, 3, 0.0);
    let level = ibl::prefilter_ggx(&src, 8, 1.0);
    let mut worst = 0.0_f64;
    for f in 0..6 {
        for (k, p) in level.faces[f].iter().enumerate() {
            let (d, _) = ibl::face_texel(f, 8, k % 8, k / 8);
            let e = our_irradiance(&sh.coeffs, d)[0] / PI;
            worst = worst.max((f64::from(p[0]) - e).abs() / e);
        }
    }
    eprintln!("GGX roughness 1 vs E/π: max relative error {worst:.2e}");
    assert!(worst < 5e-3, "{worst}");
    // A constant map stays constant at every roughness (normalised weights).
    let flat = Cube {
        size: 8,
        faces: std::array::from_fn(|_| vec![[0.7, 0.2, 3.0]; 64]),
    };
    for r in [0.1, 0.5, 1.0] {
        let c = ibl::prefilter_ggx(&flat, 4, r);
        for face in &c.faces {
            for p in face {
                assert!(
                    (p[0] - 0.7).abs() < 1e-6 && (p[2] - 3.0).abs() < 1e-5,
                    "{p:?}"
                );
            }
        }
    }
    // A sun: the peak falls and spreads as roughness grows.
    let mut sun = flat.clone();
    for face in &mut sun.faces {
        face.fill([0.1; 3]);
    }
    sun.faces[2][8 * 4 + 4] = [1000.0; 3];
    let peaks: Vec<f32> = [0.25, 0.5, 1.0]
        .iter()
        .map(|&r| {
            let c = ibl::prefilter_ggx(&sun, 8, r);
            c.faces[2].iter().map(|p| p[0]).fold(0.0, f32::max)
        })
        .collect();
    assert!(peaks[0] > peaks[1] && peaks[1] > peaks[2], "{peaks:?}");
}

/// Babylon.js `toRGBD` (shaders/ShadersInclude/helperFunctions.fx) in f64, transliterated.
fn babylon_to_rgbd(c: [f64; 3]) -> [f64; 4] {
    let max_rgb = c[0].max(c[1]).max(c[2]).max(0.0000001);
    let d = (255.0 / max_rgb).max(1.0);
    let d = ((d.floor()) / 255.0).clamp(0.0, 1.0);
    let g = |v: f64| (v * d).powf(1.0 / 2.2).clamp(0.0, 1.0);
    [g(c[0]), g(c[1]), g(c[2]), d]
}

#[test]
fn rgbd_matches_babylons_encoder_and_round_trips() {
    let mut rng = Lcg(11);
    let mut worst = 0.0_f32;
    for _ in 0..2000 {
        let scale = 10f64.powf(rng.next() * 2.5 + 0.1); // ~0.02 … 400
        let c = [
            (rng.next() * 0.5 + 0.5) * scale,
            (rng.next() * 0.5 + 0.5) * scale,
            (rng.next() * 0.5 + 0.5) * scale,
        ];
        let cf = c.map(|v| v as f32);
        let (bytes, clamped) = ibl::rgbd_encode(cf);
        let b = babylon_to_rgbd(c);
        for k in 0..4 {
            assert!(
                (f64::from(bytes[k]) - b[k] * 255.0).abs() <= 0.5 + 1e-6,
                "{c:?} {bytes:?} {b:?}"
            );
        }
        let max = c[0].max(c[1]).max(c[2]);
        assert_eq!(clamped, max > 255.0);
        if (0.05..=255.0).contains(&max) {
            let back = ibl::rgbd_decode(bytes);
            for k in 0..3 {
                // 8-bit quantisation after a 1/2.2 power: relative error of the largest
                // channel ≲ 2.2/(2·255·v'), channels well below the max are coarser.
                let rel = (back[k] - cf[k]).abs() / cf[0].max(cf[1]).max(cf[2]);
                worst = worst.max(rel);
            }
        }
    }
    eprintln!("RGBD round trip: max error {worst:.2e} of the texel's largest channel");
    assert!(worst < 0.02, "{worst}");
    assert_eq!(ibl::rgbd_encode([f32::NAN, -1.0, 0.0]).0, [0, 0, 0, 255]);
    assert_eq!(ibl::rgbd_encode([1e6, 0.0, 0.0]), ([255, 0, 0, 1], true));
}

#[test]
fn mip_chain_sizes_and_roughness() {
    assert_eq!(ibl::mip_sizes(128), [128, 64, 32, 16]);
    assert_eq!(ibl::mip_sizes(32), [32, 16]);
    assert_eq!(ibl::mip_sizes(8), [8, 4]);
    assert_eq!(ibl::mip_sizes(1), [1]);
}

fn decode_png(bytes: &[u8]) -> (u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba);
    assert_eq!(info.width, info.height);
    (info.width, buf[..info.buffer_size()].to_vec())
}

#[test]
fn bake_writes_a_valid_ext_lights_image_based_light() {
    let dir = common::tempdir();
    let input = box_glb(dir.path());
    let out = dir.path().join("box.baked.glb");
    let mut env = EnvInput::default_env(128, 64);
    env.rotation = shbake::math::rotate::quat_from_euler_xyz_deg(10.0, 35.0, 0.0);
    env.scale = 1.5;
    let opts = BakeOptions {
        transfer: TransferOptions {
            kind: TransferKind::Unshadowed,
            bands: 3,
            ..TransferOptions::default()
        },
        ibl: Some(IblOptions { size: 32 }),
        // The stored coefficients are the whole map, as the light's (tests/env_lights.rs: a light
        // taken out of the SH stays in the EXT_lights_image_based light).
        lights: shbake::bake::LightOptions {
            choice: shbake::bake::LightChoice::Off,
            ..Default::default()
        },
        ..BakeOptions::default()
    };
    let report =
        shbake::bake::bake(&input, &out, std::slice::from_ref(&env), &opts, &|_, _| {}).unwrap();
    assert!(
        report.write.warnings.iter().any(|w| w.contains("clamped")),
        "the sun exceeds the RGBD range: {:?}",
        report.write.warnings
    );
    common::validate(&out);

    let doc = common::read_doc(&out);
    let j = &doc.json;
    let used: Vec<&str> = j["extensionsUsed"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    assert!(used.contains(&ibl::NAME) && used.contains(&shbake::extension::NAME));
    assert!(j.get("extensionsRequired").is_none());
    let scene = j["scene"].as_u64().unwrap_or(0) as usize;
    assert_eq!(j["scenes"][scene]["extensions"][ibl::NAME]["light"], 0);
    let light = &j["extensions"][ibl::NAME]["lights"][0];
    assert_eq!(light["name"], "default");
    assert_eq!(light["intensity"].as_f64(), Some(1.0));
    assert_eq!(light["specularImageSize"], 32);
    let q = env.rotation;
    let rot: Vec<f64> = light["rotation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (a, b) in rot.iter().zip([q.x, q.y, q.z, q.w]) {
        assert!((a - b).abs() < 1e-12);
    }

    // The irradiance coefficients, rotated by the light's rotation, give the irradiance of the
    // stored (rotated, scaled) SH environment: E_sh(n) = E_ibl(R⁻¹n).
    let e: Vec<[f64; 3]> = light["irradianceCoefficients"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let c = c.as_array().unwrap();
            [
                c[0].as_f64().unwrap(),
                c[1].as_f64().unwrap(),
                c[2].as_f64().unwrap(),
            ]
        })
        .collect();
    let e: [[f64; 3]; 9] = e.try_into().unwrap();
    let root: shbake::extension::Root =
        serde_json::from_value(j["extensions"][shbake::extension::NAME].clone()).unwrap();
    let stored = &root.environments[0].coefficients;
    let mut rng = Lcg(21);
    for _ in 0..100 {
        let n = rng.dir();
        let a = our_irradiance(stored, n);
        let b = ibl::irradiance_at(&e, q.inverse() * n);
        for ch in 0..3 {
            assert!(
                (a[ch] - b[ch]).abs() < 1e-9 * (1.0 + a[ch].abs()),
                "{a:?} {b:?}"
            );
        }
    }

    // The images: 2 mips × 6 RGBD PNG faces, decoding to the library's levels.
    let expected = ibl::build(
        "default",
        &env.map,
        env.scale,
        &shbake::env::ShRgb {
            bands: 3,
            coeffs: stored.clone(),
        },
        env.rotation,
        &IblOptions { size: 32 },
    )
    .unwrap();
    assert_eq!(expected.irradiance, e);
    let mips = light["specularImages"].as_array().unwrap();
    assert_eq!(mips.len(), 2);
    let bin = &doc.buffers[0];
    for (k, mip) in mips.iter().enumerate() {
        let faces = mip.as_array().unwrap();
        assert_eq!(faces.len(), 6);
        for (f, img) in faces.iter().enumerate() {
            let image = &j["images"][img.as_u64().unwrap() as usize];
            assert_eq!(image["mimeType"], "image/png");
            let view = &j["bufferViews"][image["bufferView"].as_u64().unwrap() as usize];
            let off = view["byteOffset"].as_u64().unwrap_or(0) as usize;
            let len = view["byteLength"].as_u64().unwrap() as usize;
            let (w, rgba) = decode_png(&bin[off..off + len]);
            assert_eq!(w as usize, 32 >> k);
            let want = &expected.levels[k].cube.faces[f];
            for (px, t) in rgba.chunks_exact(4).zip(want) {
                let got = ibl::rgbd_decode([px[0], px[1], px[2], px[3]]);
                // Channels above the RGBD range clamp (the default sky's sun at mip 0).
                let t = t.map(|v| v.min(ibl::RGBD_MAX));
                let m = t[0].max(t[1]).max(t[2]).max(1e-3);
                for ch in 0..3 {
                    assert!(
                        (got[ch] - t[ch]).abs() < 0.02 * m,
                        "mip {k} face {f}: {got:?} vs {t:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn cli_flag_writes_the_light_and_checks_the_size() {
    let dir = common::tempdir();
    let input = box_glb(dir.path());
    let out = dir.path().join("o.gltf");
    let args = [
        "bake",
        input.to_str().unwrap(),
        "--transfer",
        "unshadowed",
        "--ibl-compat",
        "--ibl-size",
        "32",
        "-o",
        out.to_str().unwrap(),
    ];
    let run = common::shbake(&args);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let doc = common::read_doc(&out);
    assert_eq!(
        doc.json["extensions"][ibl::NAME]["lights"][0]["specularImageSize"],
        32
    );
    common::validate(&out);
    let bad = [
        "bake",
        input.to_str().unwrap(),
        "--ibl-compat",
        "--ibl-size",
        "48",
        "-o",
        out.to_str().unwrap(),
    ];
    let run = common::shbake(&bad);
    common::assert_fails(&run, &bad, 2, &["--ibl-size 48"]);
}

/// Every bufferView is used by an accessor or an image, and every image by the light.
fn assert_no_orphans(doc: &common::Doc) {
    let j = &doc.json;
    let mut used = std::collections::BTreeSet::new();
    for a in j["accessors"].as_array().into_iter().flatten() {
        used.extend(a["bufferView"].as_u64());
    }
    for im in j["images"].as_array().into_iter().flatten() {
        used.extend(im["bufferView"].as_u64());
    }
    let views = j["bufferViews"].as_array().map_or(0, Vec::len) as u64;
    assert_eq!(used, (0..views).collect(), "unused bufferViews");
    let mut images = std::collections::BTreeSet::new();
    for l in j["extensions"][ibl::NAME]["lights"]
        .as_array()
        .into_iter()
        .flatten()
    {
        for mip in l["specularImages"].as_array().unwrap() {
            images.extend(mip.as_array().unwrap().iter().filter_map(|v| v.as_u64()));
        }
    }
    let n = j["images"].as_array().map_or(0, Vec::len) as u64;
    assert_eq!(images, (0..n).collect(), "unused images");
}

#[test]
fn rebake_replaces_the_light_and_a_plain_rebake_removes_it() {
    let dir = common::tempdir();
    let input = box_glb(dir.path());
    let plain_opts = BakeOptions {
        transfer: TransferOptions {
            kind: TransferKind::Unshadowed,
            bands: 3,
            ..TransferOptions::default()
        },
        ..BakeOptions::default()
    };
    let ibl_opts = BakeOptions {
        ibl: Some(IblOptions { size: 16 }),
        ..plain_opts.clone()
    };
    let env = EnvInput::default_env(64, 32);
    let mut turned = env.clone();
    turned.rotation = DQuat::from_rotation_y(0.7);
    let bake = |i: &std::path::Path, o: &str, e: &EnvInput, opts: &BakeOptions| {
        let out = dir.path().join(o);
        let r = shbake::bake::bake(i, &out, std::slice::from_ref(e), opts, &|_, _| {}).unwrap();
        (out, r.write)
    };
    let lights = |d: &common::Doc| {
        d.json["extensions"][ibl::NAME]["lights"]
            .as_array()
            .map_or(0, Vec::len)
    };
    let images = |d: &common::Doc| d.json["images"].as_array().map_or(0, Vec::len);

    let (first, _) = bake(&input, "first.glb", &env, &ibl_opts);
    let d1 = common::read_doc(&first);
    assert_eq!((lights(&d1), images(&d1)), (1, 12));
    assert_no_orphans(&d1);

    // Re-bake with --ibl-compat under a turned environment: the light is replaced.
    let (second, w2) = bake(&first, "second.glb", &turned, &ibl_opts);
    assert_eq!(w2.ibl_removed, (1, 12, 12));
    common::validate(&second);
    let d2 = common::read_doc(&second);
    assert_eq!((lights(&d2), images(&d2)), (1, 12));
    assert_no_orphans(&d2);
    let light = &d2.json["extensions"][ibl::NAME]["lights"][0];
    assert_eq!(light["rotation"][1].as_f64(), Some(turned.rotation.y));
    assert_eq!(light["extras"]["shbake"], "ibl-compat");
    let scene = d2.json["scene"].as_u64().unwrap_or(0) as usize;
    assert_eq!(
        d2.json["scenes"][scene]["extensions"][ibl::NAME]["light"],
        0
    );
    // Used extensions listed once; the old light's bytes are gone from the buffer.
    let used: Vec<&str> = d2.json["extensionsUsed"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    assert_eq!(used.iter().filter(|&&e| e == ibl::NAME).count(), 1);
    let (_, w1b) = bake(&input, "first_again.glb", &turned, &ibl_opts);
    assert_eq!(w2.buffer_bytes, w1b.buffer_bytes, "no stale image bytes");

    // Re-bake without --ibl-compat: the light shbake wrote is removed, and the file is the
    // one a plain bake of the original gives, byte for byte.
    let (third, w3) = bake(&second, "third.glb", &env, &plain_opts);
    assert_eq!(w3.ibl_removed, (1, 12, 12));
    common::validate(&third);
    let d3 = common::read_doc(&third);
    assert_eq!((lights(&d3), images(&d3)), (0, 0));
    assert!(d3.json["extensions"].get(ibl::NAME).is_none());
    assert_no_orphans(&d3);
    let (plain, _) = bake(&input, "plain.glb", &env, &plain_opts);
    assert!(
        std::fs::read(&third).unwrap() == std::fs::read(&plain).unwrap(),
        "{}\nvs\n{}",
        serde_json::to_string_pretty(&d3.json).unwrap(),
        serde_json::to_string_pretty(&common::read_doc(&plain).json).unwrap()
    );
}

#[test]
fn rebake_keeps_lights_shbake_did_not_write() {
    // A user's own light (no marker) and its image survive a re-bake with --ibl-compat; the
    // new light is appended after it and the scene refers to the new one.
    let dir = common::tempdir();
    let input = box_glb(dir.path());
    let opts = BakeOptions {
        transfer: TransferOptions {
            kind: TransferKind::Unshadowed,
            bands: 3,
            ..TransferOptions::default()
        },
        ibl: Some(IblOptions { size: 16 }),
        ..BakeOptions::default()
    };
    let env = EnvInput::default_env(64, 32);
    let first = dir.path().join("first.gltf");
    shbake::bake::bake(
        &input,
        &first,
        std::slice::from_ref(&env),
        &opts,
        &|_, _| {},
    )
    .unwrap();
    // Make the light and its images the user's: drop the markers.
    let mut j: serde_json::Value = serde_json::from_slice(&std::fs::read(&first).unwrap()).unwrap();
    j["extensions"][ibl::NAME]["lights"][0]
        .as_object_mut()
        .unwrap()
        .remove("extras");
    j["extensions"][ibl::NAME]["lights"][0]["name"] = "mine".into();
    for im in j["images"].as_array_mut().unwrap() {
        im.as_object_mut().unwrap().remove("extras");
    }
    std::fs::write(&first, serde_json::to_vec_pretty(&j).unwrap()).unwrap();
    let second = dir.path().join("second.gltf");
    let r = shbake::bake::bake(
        &first,
        &second,
        std::slice::from_ref(&env),
        &opts,
        &|_, _| {},
    )
    .unwrap();
    assert_eq!(r.write.ibl_removed, (0, 0, 0));
    let third = dir.path().join("third.gltf");
    let r = shbake::bake::bake(
        &second,
        &third,
        std::slice::from_ref(&env),
        &opts,
        &|_, _| {},
    )
    .unwrap();
    assert_eq!(r.write.ibl_removed, (1, 12, 12));
    common::validate(&third);
    let d = common::read_doc(&third);
    let lights = d.json["extensions"][ibl::NAME]["lights"]
        .as_array()
        .unwrap();
    assert_eq!(lights.len(), 2);
    assert_eq!(lights[0]["name"], "mine");
    assert_eq!(d.json["images"].as_array().unwrap().len(), 24);
    let scene = d.json["scene"].as_u64().unwrap_or(0) as usize;
    assert_eq!(d.json["scenes"][scene]["extensions"][ibl::NAME]["light"], 1);
    assert_no_orphans(&d);
}
