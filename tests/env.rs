//! Environment maps: equirect convention, exact-solid-angle SH projection, .hdr/.exr loading and
//! the default sky (spec/environment.md).

use crate::common;

use glam::DVec3;
use shbake::env::{
    self, default::SUN_DIR, load, load_with_report, pixel_dir, project, reconstruct,
    row_solid_angle, write_exr, write_hdr, EnvMap, ShRgb,
};
use shbake::math::sh::{index, Basis};
use shbake::{Error, ErrorClass};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

const C1: f64 = 0.488_602_511_902_919_9; // √(3/(4π))

fn corpus_env() -> Option<PathBuf> {
    common::corpus_path("env")
}

fn f32x3(v: [f64; 3]) -> [f32; 3] {
    [v[0] as f32, v[1] as f32, v[2] as f32]
}

/// Red lobe around +X, green around +Y, blue around +Z: max(d·axis, 0)^4.
fn axis_lobes(width: usize, height: usize) -> EnvMap {
    EnvMap::from_fn(width, height, |d| {
        f32x3([
            d.x.max(0.0).powi(4),
            d.y.max(0.0).powi(4),
            d.z.max(0.0).powi(4),
        ])
    })
}

/// A deterministic, non-smooth test map (hash noise plus a gradient).
fn noisy(width: usize, height: usize) -> EnvMap {
    let mut state = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    EnvMap::from_fn(width, height, |d| {
        [
            next() * 3.0 + d.y as f32,
            next(),
            next() * 0.5 + d.x.abs() as f32,
        ]
    })
}

fn max_abs_diff(a: &ShRgb, b: &ShRgb) -> f64 {
    a.coeffs
        .iter()
        .zip(&b.coeffs)
        .flat_map(|(x, y)| (0..3).map(move |c| (x[c] - y[c]).abs()))
        .fold(0.0, f64::max)
}

fn max_abs(a: &ShRgb) -> f64 {
    a.coeffs
        .iter()
        .flat_map(|x| x.iter().map(|v| v.abs()))
        .fold(0.0, f64::max)
}

#[test]
fn solid_angle_weights_sum_to_4pi() {
    for (w, h) in [(1, 1), (8, 4), (37, 19), (2048, 1024), (5, 3000)] {
        let total: f64 = (0..h).map(|r| row_solid_angle(r, w, h) * w as f64).sum();
        assert!(
            (total - 4.0 * PI).abs() < 1e-9,
            "{w}x{h}: {total} vs {}",
            4.0 * PI
        );
    }
    // Each row's weight is the exact area of its latitude band: Δφ·(sin lat1 − sin lat0).
    let (w, h) = (16, 8);
    for r in 0..h {
        let lat0 = PI / 2.0 - (r + 1) as f64 * PI / h as f64;
        let lat1 = PI / 2.0 - r as f64 * PI / h as f64;
        let want = 2.0 * PI / w as f64 * (lat1.sin() - lat0.sin());
        assert!((row_solid_angle(r, w, h) - want).abs() < 1e-15);
    }
}

#[test]
fn equirect_landmarks() {
    // Image centre column looks along +X, u = 0.75 along +Z, row 0 is the top.
    let (w, h) = (64, 32);
    let centre = pixel_dir(w / 2, h / 2, w, h); // just right of u = 0.5, just below the horizon
    assert!(centre.x > 0.99 && centre.y < 0.0 && centre.z > 0.0);
    let three_quarter = pixel_dir(3 * w / 4, h / 2, w, h);
    assert!(three_quarter.z > 0.9);
    assert!(pixel_dir(0, 0, w, h).y > 0.9);
    assert!(pixel_dir(0, h - 1, w, h).y < -0.9);
    let (u, v) = env::dir_to_uv(DVec3::Z);
    assert!((u - 0.75).abs() < 1e-15 && (v - 0.5).abs() < 1e-15);
}

#[test]
fn constant_environment_projects_to_dc_only() {
    let c = [0.5_f32, 1.0, 2.0];
    // Exact pixel-patch integration: every non-DC coefficient of a constant map vanishes to
    // rounding (the row integrals of even-m latitude factors are exact and telescope; the
    // column integrals of cos mφ, sin mφ sum to zero exactly), at any size.
    for (w, h, bands) in [
        (2048, 1024, 3),
        (64, 4096, 3),
        (37, 19, 9),
        (8, 4, 5),
        (3, 1, 2),
    ] {
        let sh = project(&EnvMap::constant(w, h, c), bands, 0.0);
        let mut worst = 0.0_f64;
        for (i, v) in sh.coeffs.iter().enumerate() {
            for ch in 0..3 {
                let cc = f64::from(c[ch]);
                if i == 0 {
                    let want = cc * (4.0 * PI).sqrt();
                    assert!((v[ch] - want).abs() < 1e-12 * want, "{} vs {want}", v[ch]);
                } else {
                    worst = worst.max(v[ch].abs() / cc);
                }
            }
        }
        eprintln!("constant {w}x{h}, {bands} bands: worst non-DC {worst:.3e}·c");
        assert!(worst < 1e-6, "{w}x{h}: non-DC {worst:e}·c");
        assert!(
            worst < 1e-13,
            "{w}x{h}: non-DC {worst:e}·c (should be rounding only)"
        );
    }
}

#[test]
fn single_basis_function_projects_to_unit_vector() {
    let bands = 3;
    let (w, h) = (256, 128);
    let basis = Basis::new(bands);
    // The basis is integrated exactly over each pixel; the only error is that the map holds
    // y_k at pixel centres, not its pixel average: O(1/h²) (a midpoint-rule error), bounded by
    // 5/h² (3.1e-4 at h = 128); the measured worst case is printed.
    let tol = 5.0 / (h * h) as f64;
    let mut worst = 0.0_f64;
    for k in 0..basis.len() {
        let mut y = vec![0.0; basis.len()];
        let env = EnvMap::from_fn(w, h, |d| {
            basis.eval(d, &mut y);
            [y[k] as f32, (2.0 * y[k]) as f32, (-y[k]) as f32]
        });
        let sh = project(&env, bands, 0.0);
        for (i, v) in sh.coeffs.iter().enumerate() {
            let e = if i == k { 1.0 } else { 0.0 };
            for (ch, s) in [1.0, 2.0, -1.0].iter().enumerate() {
                let err = (v[ch] - s * e).abs() / s.abs();
                worst = worst.max(err);
                assert!(
                    err < tol,
                    "y_{k} → coeff {i} ch {ch}: {} (tol {tol:e})",
                    v[ch]
                );
            }
        }
    }
    eprintln!("basis functions at {w}x{h}: worst |L − e_k| = {worst:.3e} (tol {tol:.3e})");
}

#[test]
fn axis_lobes_give_the_conventions_band1_signs() {
    let sh = project(&axis_lobes(256, 128), 2, 0.0);
    let l = |m: i64| sh.coeffs[index(1, m)];
    // ∫ max(cos γ, 0)^4 · cos γ dω = 2π/6, so |L_1| = C1·π/3 for the lobe's own axis.
    let a = C1 * PI / 3.0;
    assert!(l(-1)[0] < 0.0, "red at +X: y_1^-1 = −C1·X");
    assert!(l(0)[1] > 0.0, "green at +Y: y_1^0 = +C1·Y");
    assert!(l(1)[2] < 0.0, "blue at +Z: y_1^1 = −C1·Z");
    let rel = |x: f64, want: f64| ((x - want) / want).abs();
    assert!(rel(l(-1)[0], -a) < 2e-3, "{} vs {}", l(-1)[0], -a);
    assert!(rel(l(0)[1], a) < 2e-3);
    assert!(rel(l(1)[2], -a) < 2e-3);
    // A lobe has no component along the other two axes.
    for (m, off) in [(-1, [1, 2]), (0, [0, 2]), (1, [0, 1])] {
        for ch in off {
            assert!(l(m)[ch].abs() < 1e-3 * a, "L_1,{m} ch {ch} = {}", l(m)[ch]);
        }
    }
    // Reconstruction agrees in sign: red is brighter towards +X than towards −X.
    assert!(reconstruct(&sh, DVec3::X)[0] > reconstruct(&sh, -DVec3::X)[0]);
}

#[test]
fn rotation_about_y_moves_band1_energy_between_x_and_z() {
    let (w, h) = (128, 64);
    let env = axis_lobes(w, h);
    let base = project(&env, 3, 0.0);
    let rot = project(&env, 3, 90.0);
    let a = C1 * PI / 3.0;
    // +90° CCW from above turns +X toward −Z: the red lobe moves to −Z, so the red energy leaves
    // y_1^-1 (−C1·X) and appears in y_1^1 (−C1·Z) with a positive sign.
    assert!((rot.coeffs[index(1, 1)][0] - a).abs() < 2e-3 * a);
    assert!(rot.coeffs[index(1, -1)][0].abs() < 1e-3 * a);
    // The blue lobe at +Z moves to +X: y_1^-1 = −C1·X turns negative.
    assert!((rot.coeffs[index(1, -1)][2] + a).abs() < 2e-3 * a);
    // Green (the +Y lobe) and every DC and zonal term are invariant.
    for l in 0..3 {
        for ch in 0..3 {
            let (x, y) = (base.coeffs[index(l, 0)][ch], rot.coeffs[index(l, 0)][ch]);
            assert!((x - y).abs() < 1e-12, "zonal l={l} ch={ch}");
        }
    }
    // Exactly: L'(ω) = L(R⁻¹ω) shows, in column c, the old column c + w/4.
    let shifted = EnvMap {
        width: w,
        height: h,
        data: (0..w * h)
            .map(|i| env.data[(i / w) * w + (i % w + w / 4) % w])
            .collect(),
    };
    let d = max_abs_diff(&project(&shifted, 3, 0.0), &rot);
    assert!(d < 1e-12, "rotation vs column shift: {d:e}");
    // Rotating by −90° is the opposite shift; and 360° is the identity.
    assert!(max_abs_diff(&project(&env, 3, 360.0), &base) < 1e-12);
}

#[test]
fn projection_is_bit_identical_at_any_thread_count() {
    let env = noisy(257, 130);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map(|pool| pool.install(|| project(&env, 5, 17.0)))
    };
    let (Ok(one), Ok(two)) = (run(1), run(2)) else {
        panic!("could not build thread pools");
    };
    for (a, b) in one.coeffs.iter().zip(&two.coeffs) {
        for c in 0..3 {
            assert_eq!(a[c].to_bits(), b[c].to_bits());
        }
    }
}

#[test]
fn hdr_and_exr_round_trips_give_the_same_coefficients() {
    let dir = common::tempdir();
    let env = axis_lobes(128, 64);
    let (hdr, exr) = (dir.path().join("lobes.hdr"), dir.path().join("lobes.exr"));
    write_hdr(&hdr, &env).expect("write hdr");
    write_exr(&exr, &env).expect("write exr");
    let from_exr = load(&exr).expect("load exr");
    assert_eq!(from_exr, env, "float EXR is lossless");
    let from_hdr = load(&hdr).expect("load hdr");
    assert_eq!((from_hdr.width, from_hdr.height), (128, 64));
    let (a, b) = (project(&from_hdr, 3, 0.0), project(&from_exr, 3, 0.0));
    // RGBE has an 8-bit mantissa: ≤ 2^-8 relative per pixel (≈ 0.4%), well inside 1%.
    let d = max_abs_diff(&a, &b);
    assert!(
        d < 0.01 * max_abs(&b),
        "hdr vs exr: {d:e} of {:e}",
        max_abs(&b)
    );
    // Formats are also recognised by magic bytes when the extension says nothing.
    let odd = dir.path().join("lobes.bin");
    std::fs::copy(&exr, &odd).expect("copy");
    assert_eq!(load(&odd).expect("magic exr"), env);
    let odd = dir.path().join("lobes.dat");
    std::fs::copy(&hdr, &odd).expect("copy");
    assert_eq!(load(&odd).expect("magic hdr"), from_hdr);
}

fn err_of(r: shbake::Result<EnvMap>) -> Error {
    match r {
        Ok(e) => panic!("expected an error, got a {}x{} map", e.width, e.height),
        Err(e) => e,
    }
}

#[test]
fn bad_inputs_are_errors_naming_the_file() {
    let dir = common::tempdir();
    let check = |path: &Path, class: ErrorClass, needle: &str| {
        let e = err_of(load(path));
        let msg = e.to_string();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("?");
        assert!(msg.contains(name), "message lacks file name: {msg}");
        assert!(msg.contains(needle), "message lacks {needle:?}: {msg}");
        assert_eq!(e.class(), class, "{msg}");
        eprintln!("{msg}");
    };

    check(
        &dir.path().join("missing.hdr"),
        ErrorClass::Input,
        "missing.hdr",
    );

    // Truncated .hdr: a valid file cut in half.
    let good = dir.path().join("good.hdr");
    write_hdr(&good, &noisy(64, 32)).expect("write");
    let bytes = std::fs::read(&good).expect("read");
    let cut = dir.path().join("cut.hdr");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    check(&cut, ErrorClass::Input, "truncated");
    // Cut inside the header.
    let cut_header = dir.path().join("cut_header.hdr");
    std::fs::write(&cut_header, &bytes[..20]).expect("write");
    check(&cut_header, ErrorClass::Input, "hdr");

    // Zero-sized .hdr.
    let zero = dir.path().join("zero.hdr");
    std::fs::write(&zero, b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 0 +X 0\n").expect("write");
    check(&zero, ErrorClass::Input, "zero size");

    // .exr with only a luminance channel.
    let luma = dir.path().join("luma.exr");
    {
        use exr::prelude::*;
        let ch = AnyChannel::new("Y", FlatSamples::F32(vec![0.5; 8 * 4]));
        let layer = Layer::new(
            (8, 4),
            LayerAttributes::default(),
            Encoding::UNCOMPRESSED,
            AnyChannels::sort(SmallVec::from_vec(vec![ch])),
        );
        Image::from_layer(layer)
            .write()
            .to_file(&luma)
            .expect("write Y exr");
    }
    check(&luma, ErrorClass::Input, "no layer with R, G, B");

    // NaN and Inf pixels: counted, first one located.
    let mut env = EnvMap::constant(16, 8, [1.0; 3]);
    env.data[2 * 16 + 3][1] = f32::NAN;
    env.data[5 * 16 + 9][0] = f32::INFINITY;
    let nan = dir.path().join("nan.exr");
    write_exr(&nan, &env).expect("write");
    check(&nan, ErrorClass::Input, "2 pixel(s) are NaN or infinite");
    check(&nan, ErrorClass::Input, "column 3, row 2");

    // Not an environment map at all.
    let junk = dir.path().join("junk.txt");
    std::fs::write(&junk, b"GIF89a not really").expect("write");
    check(
        &junk,
        ErrorClass::Unsupported,
        "unknown environment map format",
    );
    // PNG is an LDR map format now: a corrupt one is invalid input.
    let junk = dir.path().join("junk.png");
    std::fs::write(&junk, b"\x89PNG\r\n\x1a\nnot really").expect("write");
    check(&junk, ErrorClass::Input, "invalid image");
    let bad_exr = dir.path().join("bad.exr");
    std::fs::write(&bad_exr, b"v/1\x01garbage garbage garbage").expect("write");
    check(&bad_exr, ErrorClass::Input, "OpenEXR");
    let not_hdr = dir.path().join("not.hdr");
    std::fs::write(&not_hdr, b"P6 1 1 255\n\0\0\0").expect("write");
    check(&not_hdr, ErrorClass::Input, "hdr");
}

#[test]
fn negative_pixels_are_clamped_and_counted() {
    let dir = common::tempdir();
    let mut env = EnvMap::constant(16, 8, [1.0; 3]);
    env.data[16 + 4] = [-0.5, 2.0, 1.0];
    env.data[3 * 16 + 1] = [0.5, -1e-3, -2.0];
    let p = dir.path().join("neg.exr");
    write_exr(&p, &env).expect("write");
    let (got, report) = load_with_report(&p).expect("load");
    assert_eq!(report.negative_pixels, 2);
    assert_eq!(report.first_negative, Some((4, 1)));
    assert_eq!(got.data[16 + 4], [0.0, 2.0, 1.0]);
    assert_eq!(got.data[3 * 16 + 1], [0.5, 0.0, 0.0]);
    assert!(report
        .notes
        .iter()
        .any(|n| n.contains("clamped 2 pixel(s)")));
    assert!(got.data.iter().all(|p| p.iter().all(|&c| c >= 0.0)));
}

#[test]
fn default_environment_is_a_plausible_sky() {
    let (w, h) = (512, 256);
    let env = env::default_env(w, h);
    assert_eq!((env.width, env.height, env.data.len()), (w, h, w * h));
    // The brightest pixel is the sun, at its documented direction.
    let (imax, _) = env
        .data
        .iter()
        .enumerate()
        .map(|(i, p)| (i, p[0] + p[1] + p[2]))
        .fold((0, f32::MIN), |a, b| if b.1 > a.1 { b } else { a });
    let d = pixel_dir(imax % w, imax / w, w, h);
    assert!(
        d.angle_between(SUN_DIR).to_degrees() < 1.5,
        "brightest at {d}"
    );
    // Documented placement: elevation 35°, azimuth 30° from +X toward +Z.
    let (u, v) = env::dir_to_uv(SUN_DIR);
    assert!((u - (0.5 + 30.0 / 360.0)).abs() < 1e-12 && (v - (0.5 + 35.0 / 180.0)).abs() < 1e-12);

    // Irradiance at the sun-facing normal: sun disc vs the rest (sky, glow, ground).
    let cos_r = env::default::SUN_RADIUS_DEG.to_radians().cos();
    let (mut sun, mut sky) = (0.0, 0.0);
    let mut sky_mean = 0.0;
    for row in 0..h {
        let dw = row_solid_angle(row, w, h);
        for col in 0..w {
            let d = pixel_dir(col, row, w, h);
            let p = env.data[row * w + col];
            let lum =
                0.2126 * f64::from(p[0]) + 0.7152 * f64::from(p[1]) + 0.0722 * f64::from(p[2]);
            let e = lum * d.dot(SUN_DIR).max(0.0) * dw;
            if d.dot(SUN_DIR) > (cos_r.acos() + 0.05).cos() {
                sun += e;
            } else {
                sky += e;
            }
            if d.y > 0.0 && d.dot(SUN_DIR) < 0.5 {
                sky_mean += lum * dw;
            }
        }
    }
    let ratio = sun / sky;
    eprintln!("default env: sun/sky irradiance at the sun normal = {ratio:.2}");
    assert!((1.5..8.0).contains(&ratio), "sun/sky = {ratio}");
    // Analytic sun power: SUN_RADIANCE·2π(1 − cos r), area-sampled to ~1%.
    let want = env::default::SUN_RADIANCE;
    let lum_want = 0.2126 * want[0] + 0.7152 * want[1] + 0.0722 * want[2];
    let omega = 2.0 * PI * (1.0 - cos_r);
    let sun_only: f64 = (0..h)
        .flat_map(|row| (0..w).map(move |col| (row, col)))
        .filter(|&(row, col)| pixel_dir(col, row, w, h).dot(SUN_DIR) > (cos_r.acos() + 0.05).cos())
        .map(|(row, col)| {
            let d = pixel_dir(col, row, w, h);
            let sky = env::default::sky_radiance(d);
            let p = env.data[row * w + col];
            let l: f64 = (0..3)
                .map(|c| [0.2126, 0.7152, 0.0722][c] * (f64::from(p[c]) - sky[c]))
                .sum();
            l * row_solid_angle(row, w, h)
        })
        .sum();
    assert!(((sun_only - lum_want * omega) / (lum_want * omega)).abs() < 0.02);
    // The sky is about 0.4 (exposed so that an upward white surface reflects ≈ 1), bluer at the
    // zenith, and the ground is darker and warm.
    assert!(sky_mean > 0.0);
    let zen = env.data[w / 3];
    assert!(
        zen[2] > zen[0] * 2.0 && zen[2] > 0.2 && zen[2] < 0.8,
        "zenith {zen:?}"
    );
    let ground = env.data[(h - 10) * w + w / 3];
    let horizon = env.data[(h / 2 - 1) * w + w / 3];
    assert!(
        ground[0] > ground[2] && ground[1] < horizon[1] * 0.5,
        "{ground:?} vs {horizon:?}"
    );
    // Reconstruction from 3 bands is brightest toward the sun's side.
    let sh = project(&env, 3, 0.0);
    assert!(reconstruct(&sh, SUN_DIR)[1] > reconstruct(&sh, -SUN_DIR)[1]);
}

#[test]
fn committed_samples_match_the_generator() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples");
    let want = env::default_env(512, 256);
    let exr = load(&dir.join("default_env.exr")).expect("samples/default_env.exr");
    assert_eq!(exr, want);
    let hdr = load(&dir.join("default_env.hdr")).expect("samples/default_env.hdr");
    let (a, b) = (project(&hdr, 3, 0.0), project(&want, 3, 0.0));
    assert!(max_abs_diff(&a, &b) < 0.01 * max_abs(&b));
}

fn files_with_ext(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().and_then(|e| e.to_str()) == Some(ext))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn corpus_hdr_maps_load() {
    let Some(root) = corpus_env() else { return };
    let mut n = 0;
    for sub in ["hdr_polyhaven_1k", "hdr_probulator_256x128"] {
        for p in files_with_ext(&root.join(sub), "hdr") {
            let (env, report) = load_with_report(&p).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(env.width, 2 * env.height, "{}", p.display());
            assert_eq!(report.negative_pixels, 0);
            let sh = project(&env, 3, 0.0);
            assert!(sh.coeffs[0].iter().all(|&c| c > 0.0), "{}", p.display());
            n += 1;
        }
    }
    assert!(n >= 10, "found only {n} .hdr files");
}

#[test]
fn corpus_spot_light_is_a_single_pixel() {
    // spot1Lux.hdr: one non-zero pixel, so L_i = L_p·∫_patch y_i exactly (pixel-patch
    // integration); the reference integrates y_i over the patch by a 12×12 Gauss–Legendre rule
    // in (θ, ψ). The centre-sampled L_p·ΔΩ_p·y_i(ω_p) differs from it by O(Δ²) only.
    let Some(root) = corpus_env() else { return };
    let env = load(&root.join("hdr_polyhaven_1k/spot1Lux.hdr")).unwrap_or_else(|e| panic!("{e}"));
    let nz: Vec<usize> = (0..env.data.len())
        .filter(|&i| env.data[i] != [0.0; 3])
        .collect();
    assert_eq!(nz.len(), 1);
    let (col, row) = (nz[0] % env.width, nz[0] / env.width);
    let sh = project(&env, 3, 0.0);
    let basis = Basis::new(3);
    let (xs, ws) = shbake::math::quadrature::gauss_legendre(12);
    let (w, h) = (env.width as f64, env.height as f64);
    let mut y = [0.0; 9];
    let mut yv = vec![0.0; 9];
    for (&xt, &wt) in xs.iter().zip(&ws) {
        let th = (row as f64 + 0.5 + 0.5 * xt) * PI / h;
        for (&xp, &wp) in xs.iter().zip(&ws) {
            let psi = ((col as f64 + 0.5 + 0.5 * xp) / w - 0.5) * 2.0 * PI;
            let d = DVec3::new(th.sin() * psi.cos(), th.cos(), th.sin() * psi.sin());
            basis.eval(d, &mut yv);
            let dw = 0.25 * wt * wp * (PI / h) * (2.0 * PI / w) * th.sin();
            for (a, b) in y.iter_mut().zip(&yv) {
                *a += b * dw;
            }
        }
    }
    let p = env.data[nz[0]];
    let centre = basis.eval_vec(pixel_dir(col, row, env.width, env.height));
    let d_omega = row_solid_angle(row, env.width, env.height);
    assert!((centre[0] * d_omega - y[0]).abs() < 1e-12 * y[0]);
    for (i, c) in sh.coeffs.iter().enumerate() {
        let want = f64::from(p[0]) * y[i];
        assert!(
            (c[0] - want).abs() <= 1e-12 * want.abs().max(1e-3),
            "coeff {i}"
        );
    }
}

#[test]
fn corpus_exr_maps_load() {
    let Some(root) = corpus_env() else { return };
    let exr = root.join("exr");
    let mut n = 0;
    for p in files_with_ext(&exr, "exr") {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        let r = load(&p);
        if name == "KernerEnvCube.exr" {
            // A cube-face layout must not be read as lat-long.
            let e = err_of(r);
            assert_eq!(e.class(), ErrorClass::Unsupported, "{e}");
            assert!(e.to_string().contains("KernerEnvCube.exr"));
            continue;
        }
        let env = r.unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((env.width, env.height), (1024, 512), "{name}");
        n += 1;
    }
    assert!(n >= 3, "found only {n} lat-long .exr files");
}

#[test]
fn corpus_exr_compressions_and_precisions_agree() {
    let Some(root) = corpus_env() else { return };
    let dir = root.join("exr/compression_methods");
    let files = files_with_ext(&dir, "exr");
    assert!(
        files.len() >= 8,
        "compression_methods has {} files",
        files.len()
    );
    let mut f16_ref: Option<EnvMap> = None;
    let mut f32_ref: Option<EnvMap> = None;
    for p in &files {
        let env = load(&p.clone()).unwrap_or_else(|e| panic!("{e}"));
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        let slot = if name.starts_with("f16") {
            &mut f16_ref
        } else {
            &mut f32_ref
        };
        match slot {
            // Every compression is lossless: identical pixels within a precision.
            Some(r) => assert!(
                *r == env,
                "{name} differs from the other {} files",
                &name[..3]
            ),
            None => *slot = Some(env),
        }
    }
    let (Some(a), Some(b)) = (f16_ref, f32_ref) else {
        panic!("missing f16 or f32 files");
    };
    let (sa, sb) = (project(&a, 3, 0.0), project(&b, 3, 0.0));
    // Half floats round to an 11-bit significand: |ΔL_p| ≤ 2^-11·L_p, hence
    // |ΔL_i| ≤ 2^-11·max|y_i|·Σ L_p ΔΩ_p = 2^-11·max|y_i|·√(4π)·L_0 (L ≥ 0), max|y_i| = y_2^0(+Y)
    // = 0.6308 for 3 bands.
    assert!(b.data.iter().all(|p| p.iter().all(|&c| c >= 0.0)));
    let mut worst = 0.0_f64;
    for (x, y) in sa.coeffs.iter().zip(&sb.coeffs) {
        for c in 0..3 {
            let bound = 2f64.powi(-11) * 0.630_8 * (4.0 * PI).sqrt() * sb.coeffs[0][c];
            let d = (x[c] - y[c]).abs();
            worst = worst.max(d / bound);
            assert!(d <= bound, "f16 vs f32 ch {c}: {d:e} > {bound:e}");
        }
    }
    eprintln!("f16 vs f32 coefficients: worst diff = {worst:.3} of the rounding bound");
}

#[test]
fn corpus_orientation_latlong_is_tiled_mipmapped() {
    let Some(root) = corpus_env() else { return };
    let env = load(&root.join("exr/OrientationLatLong.exr")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((env.width, env.height), (1024, 512));
    assert!(env.data.iter().any(|p| p.iter().any(|&c| c > 0.0)));
}

/// The default sky's sun is found where `env::default` puts it, with the disc's analytic
/// energy SUN_RADIANCE·2π(1 − cos r) (its glow excepted: within 10%), and `shbake env --lights`
/// lists it; of the corpus maps, the sunny `pedestrian_overpass_1k.hdr` has one light and the
/// soft `royal_esplanade_1k.hdr` none.
#[test]
fn lights_of_the_default_sky_and_the_corpus_maps() {
    use shbake::env::default::{SUN_DIR, SUN_RADIANCE, SUN_RADIUS_DEG};
    let mut input = shbake::bake::EnvInput::default_env(1024, 512);
    input.take_lights(4).unwrap();
    let lights = input.lights();
    assert_eq!(lights.len(), 1);
    let l = &lights[0];
    assert!(
        l.direction.angle_between(SUN_DIR) < 0.1f64.to_radians(),
        "{}",
        l.direction
    );
    let disc = 2.0 * PI * (1.0 - SUN_RADIUS_DEG.to_radians().cos());
    for (ch, (e, l_sun)) in l.irradiance.iter().zip(SUN_RADIANCE).enumerate() {
        let ratio = e / (l_sun * disc);
        assert!((1.0..1.1).contains(&ratio), "channel {ch}: {ratio}");
    }
    let run = common::shbake(&["env", "--lights", "auto"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(
        run.stdout.contains("lights: 1\n  [0] direction 0.709")
            && run.stdout.contains("(elevation 35.00°, azimuth 30.00°)"),
        "{}",
        run.stdout
    );
    let run = common::shbake(&["env", "--lights", "many"]);
    assert_eq!(run.code, 2, "{}", run.stderr);
    let Some(dir) = corpus_env() else { return };
    for (map, count) in [
        ("pedestrian_overpass_1k.hdr", 1),
        ("royal_esplanade_1k.hdr", 0),
    ] {
        let p = dir.join("hdr_polyhaven_1k").join(map);
        let run = common::shbake(&[
            "env".to_string(),
            p.display().to_string(),
            "--lights".into(),
            "auto".into(),
        ]);
        assert_eq!(run.code, 0, "{}", run.stderr);
        assert!(
            run.stdout.contains(&format!("lights: {count}\n")),
            "{map}: {}",
            run.stdout
        );
    }
}
