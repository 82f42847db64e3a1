//! The accuracy sweep (src/accuracy.rs) and its charts (src/chart.rs) on tiny generated scenes:
//! errors fall with samples at a fitted rate, the reference is much better than what it judges,
//! the band sweep reproduces closed forms, a sun taken out as a light brings three bands within 2%
//! of the ground truth, and the chart files are valid PNG / SVG.
//! `cargo test --release --test integration accuracy:: -- --nocapture` prints the measured numbers.

use crate::common;

use glam::Vec3;
use shbake::accuracy::{self, Strategy, SweepOptions};
use shbake::env::{self, EnvMap};
use shbake::samples::{cuboid, plane, MeshData};
use shbake::scene::{Placement, Scene};

fn scene_of(meshes: Vec<MeshData>) -> Scene {
    let placements = meshes
        .into_iter()
        .enumerate()
        .map(|(k, m)| Placement {
            node: k,
            mesh: k,
            primitive: 0,
            instance: None,
            positions: m.positions,
            normals: m.normals,
            triangles: m.indices.chunks(3).map(|t| [t[0], t[1], t[2]]).collect(),
            unweld: None,
            material: None,
        })
        .collect();
    Scene {
        placements,
        skipped: Vec::new(),
    }
}

/// A ground plane with a box standing on it: contact shadows on both.
fn box_on_plane() -> Scene {
    scene_of(vec![
        plane(1.5, 6),
        cuboid(Vec3::new(-0.4, 0.0, -0.4), Vec3::new(0.4, 0.8, 0.4)),
    ])
}

/// Few samples and no repetitions, so debug-mode tests stay fast.
fn quick(samples: Vec<usize>, reference_samples: usize, max_bands: usize) -> SweepOptions {
    SweepOptions {
        samples,
        reference_samples,
        min_seconds: 0.0,
        max_repetitions: 1,
        max_bands,
        band_vertices: 12,
        band_env_width: 64,
        truth_samples: 2048,
        ..SweepOptions::default()
    }
}

#[test]
fn sweep_errors_fall_with_samples_and_the_reference_is_far_better() {
    let scene = box_on_plane();
    let map = env::default::default_env(128, 64);
    let sh = env::project(&map, 3, 0.0);
    let opts = quick(vec![16, 64, 256], 4096, 0);
    let report = accuracy::sweep(&scene, &sh, &map, &opts).expect("sweep");
    print!("{}", accuracy::table(&report));
    let strategies = Strategy::all();
    assert_eq!(report.records.len(), strategies.len() * 3);
    assert_eq!(report.measured_vertices, report.vertices);
    for r in &report.records {
        assert!(
            r.coeff_rms.is_finite() && r.radiance_rms > 0.0 && r.max_vertex >= r.radiance_rms,
            "{r:?}"
        );
        // Clear vertices (nothing above their tangent plane) take the exact path and trace none.
        assert!(r.clear_vertices < report.vertices as u64, "{r:?}");
        assert_eq!(
            r.rays,
            (report.vertices as u64 - r.clear_vertices) * r.samples as u64,
            "{r:?}"
        );
        assert!(r.seconds > 0.0);
    }
    for s in &strategies {
        let slope = accuracy::fit_slope(&report.records, &s.name()).expect("slope");
        println!("{:<20} slope {slope:.3}", s.name());
        assert!(slope < -0.3, "{}: slope {slope}", s.name());
    }
    let smallest = report
        .records
        .iter()
        .map(|r| r.radiance_rms)
        .fold(f64::INFINITY, f64::min);
    let reference = report.reference.error.radiance_rms;
    println!("reference error {reference:.3e}, smallest measured {smallest:.3e}");
    assert!(reference > 0.0, "two independent references must differ");
    assert!(
        reference < smallest / 3.0,
        "reference {reference} vs smallest {smallest}"
    );
    // Same seed → the same numbers (timings aside).
    let again = accuracy::sweep(&scene, &sh, &map, &opts).expect("sweep");
    for (a, b) in report.records.iter().zip(&again.records) {
        assert_eq!(
            (a.coeff_rms, a.radiance_rms, a.max_vertex),
            (b.coeff_rms, b.radiance_rms, b.max_vertex)
        );
    }
}

#[test]
fn band_sweep_of_a_linear_sky_matches_the_closed_form() {
    // An upward quad alone under L = 1 + y: the brute-force radiance is
    // ∫ (1 + y)·max(y, 0)/π dω = 1 + 2/3; one band (DC only) gives exactly 1, so its relative
    // error is 0.4; L has bands 0 and 1 only, so from n = 2 on the error is MC noise.
    let scene = scene_of(vec![plane(1.0, 1)]);
    let map = EnvMap::from_fn(128, 64, |d| [(1.0 + d.y) as f32; 3]);
    let sh = env::project(&map, 3, 0.0);
    let mut opts = quick(vec![64], 1024, 4);
    opts.band_env_width = 128;
    let report = accuracy::sweep(&scene, &sh, &map, &opts).expect("sweep");
    let b = report.band_sweep.expect("band sweep");
    print!("{:#?}", b.records);
    assert_eq!(b.vertices, 4);
    assert_eq!(b.records.len(), 4);
    assert!(
        (b.records[0].radiance_rms - 0.4).abs() < 2e-3,
        "{:?}",
        b.records[0]
    );
    for r in &b.records[1..] {
        assert!(r.radiance_rms < 2e-3, "{r:?}");
    }
    // The ground truth (full map, its own MIS rays) sees the same closed form, to its noise.
    let noise = b.truth.expect("truth").noise;
    assert!(noise > 0.0 && noise < 0.02, "{noise}");
    let slack = 4.0 * noise + 2e-3;
    let truth: Vec<f64> = b
        .records
        .iter()
        .map(|r| r.truth_rms.expect("truth"))
        .collect();
    assert!((truth[0] - 0.4).abs() < slack, "{truth:?} ± {slack}");
    assert!(truth[1..].iter().all(|&t| t < slack), "{truth:?} ± {slack}");
}

#[test]
fn band_sweep_under_a_constant_sky_sees_only_noise_even_with_shadows() {
    // A constant environment is band 0 only: Σ L_i g_i = L·∫V cos/π exactly for every n, so
    // the brute force (same ray starts, its own rays) may differ only by the Monte Carlo noise
    // of g and its own pixel quadrature of V — a check that both see the same occluders.
    let scene = box_on_plane();
    let map = EnvMap::constant(64, 32, [0.5, 1.0, 2.0]);
    let sh = env::project(&map, 3, 0.0);
    let opts = quick(vec![64], 2048, 3);
    let report = accuracy::sweep(&scene, &sh, &map, &opts).expect("sweep");
    let b = report.band_sweep.expect("band sweep");
    print!("noise {:.3e} {:#?}", b.noise_radiance_rms, b.records);
    assert_eq!(b.vertices, 12);
    for r in &b.records {
        assert!(r.radiance_rms < 0.01, "{r:?}");
    }
    assert!(b.records[0].max_vertex < 0.03, "{:?}", b.records[0]);
    // And the scene is not trivially unoccluded: the box darkens some vertex's g_0 well below
    // the unoccluded √π/2.
    let t = shbake::transfer::bake(
        &scene,
        &shbake::transfer::TransferOptions {
            samples: 256,
            ..Default::default()
        },
        &|_| {},
    );
    let min_g0 = t
        .coeffs
        .iter()
        .flat_map(|c| c.chunks(9).map(|v| v[0]))
        .fold(f32::INFINITY, f32::min);
    assert!(min_g0 < 0.7 * 0.886, "{min_g0}");
}

#[test]
fn band_sweep_under_a_sun_falls_with_bands() {
    let scene = box_on_plane();
    let map = env::default::default_env(128, 64);
    let sh = env::project(&map, 3, 0.0);
    let opts = quick(vec![16], 1024, 6);
    let report = accuracy::sweep(&scene, &sh, &map, &opts).expect("sweep");
    let b = report.band_sweep.expect("band sweep");
    print!("{:#?}", b.records);
    let first = b.records[0].radiance_rms;
    let last = b.records[5].radiance_rms;
    assert!(first > 0.1, "one band cannot shade a sun: {first}");
    assert!(last < 0.6 * first, "{first} → {last}");
}

/// A blue sky over a brown ground with a 0.5° sun at 42° elevation carrying 64% of the power
/// (the generated sky of src/env/lights.rs's unit tests).
fn sunny_sky() -> (EnvMap, glam::DVec3) {
    let sun = glam::DVec3::new(1.0, 1.0, 0.5).normalize();
    let cos_r = 0.5f64.to_radians().cos();
    let map = EnvMap::from_fn(1024, 512, |d| {
        let base = if d.y > 0.0 {
            [0.4 + 0.4 * d.y as f32, 0.6 + 0.3 * d.y as f32, 1.0]
        } else {
            [0.3, 0.25, 0.2]
        };
        if d.dot(sun) >= cos_r {
            base.map(|b| b + 40_000.0)
        } else {
            base
        }
    });
    (map, sun)
}

/// The goal of taking lights out: with the sun as a light (extraction, its shadowed disc
/// transfer, the shading that adds E·t), three bands come close to the lighting itself, where
/// SH alone is far off. A regression in any of the three moves the 3-band error.
#[test]
fn with_its_sun_as_a_light_the_three_band_bake_meets_the_ground_truth() {
    let scene = box_on_plane();
    let (map, sun) = sunny_sky();
    let sh = env::project(&map, 3, 0.0);
    let opts = SweepOptions {
        strategies: vec![Strategy::from_name("sobol+cosine").expect("name")],
        band_vertices: 24,
        truth_samples: 16384,
        ..quick(vec![16], 4096, 3)
    };
    let report = accuracy::sweep(&scene, &sh, &map, &opts).expect("sweep");
    print!("{}", accuracy::table(&report));
    let b = report.band_sweep.expect("band sweep");
    let lights = b.lights.expect("lights");
    assert_eq!(lights.lights.len(), 1);
    let l = &lights.lights[0];
    assert!(
        glam::DVec3::from_array(l.direction).angle_between(sun) < 0.5f64.to_radians(),
        "{l:?}"
    );
    let noise = b.truth.expect("truth").noise;
    let r = &b.records[2];
    let (alone, lit) = (r.truth_rms.expect("truth"), r.lit_truth_rms.expect("lit"));
    println!("3 bands vs the truth: SH alone {alone:.4}, with the light {lit:.4}, truth noise {noise:.4}");
    assert!(noise < 0.01, "{noise}");
    assert!(lit < 0.02, "with the light: {lit}");
    assert!(alone > 8.0 * lit, "SH alone {alone}, with the light {lit}");
    // Each term against its part of the truth (the truth of the sun's excess alone, and the
    // rest): both small, so neither hides a fault of the other.
    let light = lights.light_rms.expect("light term");
    let residual = r.residual_rms.expect("residual term");
    println!("of which the light's E·t {light:.4}, the residual's SH {residual:.4}");
    assert!(light < 0.003 && residual < 0.02, "{light} {residual}");
    // So does the bake's default transfer (512 rays, one seed), whose noise adds to it.
    let d = b.bake.expect("default bake");
    let (d_alone, d_lit) = (d.truth_rms, d.lit_truth_rms.expect("lit"));
    println!("default bake: SH alone {d_alone:.4}, with the light {d_lit:.4}");
    assert!(d_lit < 0.025 && d_alone > 6.0 * d_lit, "{d:?}");
}

#[test]
fn bad_options_are_usage_errors() {
    let scene = box_on_plane();
    let map = EnvMap::constant(16, 8, [1.0; 3]);
    let sh = env::project(&map, 3, 0.0);
    let cases = [
        quick(vec![], 64, 0),
        quick(vec![0, 16], 64, 0),
        SweepOptions {
            strategies: Vec::new(),
            ..quick(vec![16], 64, 0)
        },
        SweepOptions {
            bands: 4,
            ..quick(vec![16], 64, 0)
        },
    ];
    for o in &cases {
        let err = accuracy::sweep(&scene, &sh, &map, o).expect_err("must fail");
        assert!(matches!(err, shbake::Error::Usage(_)), "{err}");
    }
    let black = EnvMap::constant(16, 8, [0.0; 3]);
    let sh0 = env::project(&black, 3, 0.0);
    assert!(accuracy::sweep(&scene, &sh0, &black, &quick(vec![16], 64, 0)).is_err());
    let empty = Scene::default();
    assert!(accuracy::sweep(&empty, &sh, &map, &quick(vec![16], 64, 0)).is_err());
}

#[test]
fn charts_are_valid_png_and_svg() {
    let scene = box_on_plane();
    let map = env::default::default_env(64, 32);
    let sh = env::project(&map, 3, 0.0);
    let mut opts = quick(vec![16, 64], 256, 3);
    opts.strategies = vec![
        Strategy::from_name("sobol+cosine").expect("name"),
        Strategy::from_name("uniform+uniform").expect("name"),
    ];
    let mut report = accuracy::sweep(&scene, &sh, &map, &opts).expect("sweep");
    report.asset = "box_on_plane".into();
    let dir = common::tempdir();
    let written = shbake::chart::write_charts(&report, dir.path(), "t_").expect("charts");
    assert_eq!(written.len(), 6);
    accuracy::write_json(&report, &dir.path().join("accuracy.json")).expect("json");
    let json: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.path().join("accuracy.json")).expect("read json"),
    )
    .expect("parse json");
    assert_eq!(json["records"].as_array().map(Vec::len), Some(4));
    // The JSON holds the whole report: `shbake accuracy --redraw` draws the same charts from it.
    let back = accuracy::read_json(&dir.path().join("accuracy.json")).expect("read back");
    assert_eq!(back, report);
    let redrawn = common::tempdir();
    shbake::chart::write_charts(&back, redrawn.path(), "t_").expect("charts");
    for kind in ["error_time", "error_samples", "error_bands"] {
        let name = format!("t_{kind}.svg");
        assert_eq!(
            std::fs::read(dir.path().join(&name)).expect("svg"),
            std::fs::read(redrawn.path().join(&name)).expect("redrawn svg"),
            "{name}"
        );
    }
    assert_eq!(
        json["band_sweep"]["records"].as_array().map(Vec::len),
        Some(3)
    );
    for path in &written {
        let bytes = std::fs::read(path).expect("read chart");
        assert!(
            bytes.len() > 1000,
            "{}: {} bytes",
            path.display(),
            bytes.len()
        );
        match path.extension().and_then(|e| e.to_str()) {
            Some("png") => {
                let decoder = png::Decoder::new(std::io::Cursor::new(&bytes));
                let mut reader = decoder.read_info().expect("png header");
                let mut buf = vec![0; reader.output_buffer_size().expect("size")];
                let info = reader.next_frame(&mut buf).expect("png data");
                assert_eq!((info.width, info.height), shbake::chart::SIZE);
                let px = &buf[..info.buffer_size()];
                // Not blank: white background plus coloured lines and dark text.
                let dark = px.chunks(3).filter(|p| p.iter().all(|&c| c < 80)).count();
                let white = px.chunks(3).filter(|p| p.iter().all(|&c| c == 255)).count();
                assert!(dark > 500, "{}: {dark} dark pixels", path.display());
                assert!(white > px.len() / 6, "{}", path.display());
            }
            Some("svg") => {
                let text = String::from_utf8(bytes).expect("utf-8 svg");
                assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
                assert!(text.contains("<text"), "{}: no text", path.display());
                if !path.to_string_lossy().contains("bands") {
                    assert!(text.contains("sobol+cosine"), "{}", path.display());
                }
            }
            other => panic!("unexpected chart {other:?}"),
        }
    }
}

#[test]
fn cli_writes_json_charts_and_a_table_and_refuses_bad_arguments() {
    let dir = common::tempdir();
    let scene = box_on_plane();
    // One .gltf with both meshes merged (the helper writes one primitive).
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut indices = Vec::new();
    for pl in &scene.placements {
        let base = positions.len() as u32;
        positions.extend(pl.positions.iter().map(|p| p.to_array()));
        normals.extend(pl.normals.iter().map(|n| n.to_array()));
        indices.extend(pl.triangles.iter().flatten().map(|i| base + i));
    }
    let input = dir.path().join("tiny.gltf");
    common::write_mesh_gltf(&input, &positions, Some(&normals), &indices);
    let out = dir.path().join("acc");
    let args = [
        "accuracy".to_string(),
        input.display().to_string(),
        "--samples".into(),
        "16,64".into(),
        "--reference-samples".into(),
        "512".into(),
        "--strategies".into(),
        "sobol+cosine,uniform+uniform".into(),
        "--max-bands".into(),
        "2".into(),
        "--band-vertices".into(),
        "4".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    let run = common::shbake(&args);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(run.stdout.contains("sobol+cosine") && run.stdout.contains("reference:"));
    // The default sky's sun is taken out for the second curve.
    assert!(
        run.stdout.contains("with lights: 1 taken out") && run.stdout.contains("the default bake"),
        "{}",
        run.stdout
    );
    for name in [
        "accuracy.json",
        "error_time.png",
        "error_time.svg",
        "error_samples.png",
        "error_samples.svg",
        "error_bands.png",
        "error_bands.svg",
    ] {
        let len = std::fs::metadata(out.join(name)).map_or(0, |m| m.len());
        assert!(len > 1000, "{name}: {len} bytes");
    }
    let input_s = input.display().to_string();
    for (bad, code, needle) in [
        (vec!["accuracy", &input_s, "--samples", "0"], 2, "--samples"),
        (
            vec!["accuracy", &input_s, "--strategies", "nope"],
            2,
            "--strategies",
        ),
        (vec!["accuracy", &input_s, "--bands", "0"], 2, "--bands"),
        (
            vec!["accuracy", &input_s, "--light-samples", "0"],
            2,
            "--light-samples",
        ),
        (
            vec!["accuracy", &input_s, "--lights", "many"],
            2,
            "--lights",
        ),
        (vec!["accuracy", "missing.gltf"], 3, "missing.gltf"),
    ] {
        let run = common::shbake(&bad);
        common::assert_fails(&run, &bad, code, &[needle]);
    }
}

#[test]
fn scaling_chart_has_one_line_per_sweep_and_thread_count() {
    use shbake_lab::{scaling_sweeps, ScalingRow};
    let row = |mesh: &str, verts: usize, k: usize, threads: usize, seconds: f64| ScalingRow {
        mesh: mesh.into(),
        verts,
        triangles: verts * 2,
        k,
        threads,
        seconds,
    };
    // The bench's shape: the small mesh at three K, the large one at K = 256; 1 and 2 threads.
    let mut rows = Vec::new();
    for t in [1, 2] {
        for k in [64, 256, 1024] {
            rows.push(row("knot-10k", 5000, k, t, k as f64 * 1e-3 / t as f64));
        }
        rows.push(row("knot-100k", 50_000, 256, t, 2.7 / t as f64));
    }
    let sweeps = scaling_sweeps(&rows);
    let labels: Vec<&str> = sweeps.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "knot-10k, K = 64…1024, 1 thread",
            "K = 256, 5k → 50k vertices, 1 thread",
            "knot-10k, K = 64…1024, 2 threads",
            "K = 256, 5k → 50k vertices, 2 threads",
        ]
    );
    // Samples sweep: x = vertices × K in increasing order; vertex sweep: the two meshes at 256.
    let xs = |i: usize| sweeps[i].points.iter().map(|p| p.0).collect::<Vec<_>>();
    assert_eq!(xs(0), [320_000.0, 1_280_000.0, 5_120_000.0]);
    assert_eq!(xs(1), [1_280_000.0, 12_800_000.0]);
    assert_eq!(sweeps[3].points[1].1, 1.35);
    assert!(sweeps[1].across_meshes && !sweeps[0].across_meshes);
    let dir = common::tempdir();
    let written = shbake::chart::write_scaling_chart(&sweeps, dir.path()).expect("chart");
    assert_eq!(written.len(), 2);
    let svg = std::fs::read_to_string(dir.path().join("scaling.svg")).expect("svg");
    assert!(svg.starts_with("<svg") && svg.contains("slope 1"));
    assert!(svg.contains("5k → 50k vertices, 2 threads"));
    let png = std::fs::read(dir.path().join("scaling.png")).expect("png");
    let mut reader = png::Decoder::new(std::io::Cursor::new(&png))
        .read_info()
        .expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("png data");
    assert_eq!((info.width, info.height), shbake::chart::SIZE);
    // A single mesh at a single K has no sweep to draw.
    assert!(scaling_sweeps(&rows[3..4]).is_empty());
}
