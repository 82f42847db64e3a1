//! "Model no more than a scene needs": rays skipped where they cannot matter
//! (`Accel::hemisphere_clear`), `--samples auto`, `--bands auto`, `--report`.
//!
//! `cargo test --release --test integration adaptive:: -- --nocapture` prints the measured numbers.

use crate::common;

use glam::{DVec3, Vec3};
use serde_json::Value;
use shbake::accel::Accel;
use shbake::bake::{self, EnvInput};
use shbake::env::{EnvMap, Layout, LayoutMap, ShRgb};
use shbake::math::sampling::{frame, to_world, uniform_hemisphere};
use shbake::math::sequence::{PointSet, Rng};
use shbake::samples::{self, MeshData};
use shbake::scene::Scene;
use shbake::transfer::adaptive::{bake_adaptive, AdaptiveOptions, SampleStats};
use shbake::transfer::{self, Transfer, TransferKind, TransferOptions};
use std::path::Path;

fn scene(meshes: Vec<MeshData>) -> Scene {
    common::scene_of(meshes)
}

/// The sample scene's objects (samples::sample_scene) — at full resolution in release builds,
/// coarser in debug builds so the suite stays quick there.
fn sample_objects() -> Vec<(&'static str, MeshData, [f32; 4])> {
    if !cfg!(debug_assertions) {
        return samples::sample_scene();
    }
    vec![
        ("ground", samples::plane(2.0, 20), [0.8; 4]),
        (
            "sphere",
            samples::sphere(Vec3::new(-0.6, 0.5, 0.3), 0.5, 10),
            [0.8; 4],
        ),
        (
            "box",
            samples::cuboid(Vec3::new(0.35, 0.0, -0.9), Vec3::new(1.05, 0.9, -0.3)),
            [0.8; 4],
        ),
        (
            "torus",
            samples::torus(Vec3::new(0.7, 0.18, 0.8), 0.4, 0.18, 20, 8),
            [0.8; 4],
        ),
    ]
}

fn sample_scene() -> Scene {
    scene(sample_objects().into_iter().map(|(_, m, _)| m).collect())
}

fn opts(kind: TransferKind, bands: usize, samples: usize, sampler: PointSet) -> TransferOptions {
    TransferOptions {
        kind,
        bands,
        samples,
        sampler,
        seed: 1,
        ..TransferOptions::default()
    }
}

fn sh(e: &EnvInput, bands: usize) -> ShRgb {
    ShRgb {
        bands,
        coeffs: e.project(bands).unwrap().coefficients,
    }
}

fn default_env() -> EnvInput {
    EnvInput::default_env(512, 256)
}

/// An environment of radiance `f(direction)` (grey), 256×128.
fn env_of(name: &str, f: impl Fn(DVec3) -> f64) -> EnvInput {
    let map = EnvMap::from_fn(256, 128, |d| [f(d) as f32; 3]);
    EnvInput {
        name: name.into(),
        source: name.into(),
        map: LayoutMap {
            layout: Layout::Equirect,
            image: map,
        },
        ..default_env()
    }
}

/// Shaded RGB (ρ = 1) of every vertex, scene order.
fn shaded(t: &Transfer, env: &ShRgb) -> Vec<[f32; 3]> {
    let nc = t.channels * t.bands * t.bands;
    t.coeffs
        .iter()
        .flat_map(|c| c.chunks_exact(nc))
        .map(|g| transfer::radiance_channels(g, t.channels, env))
        .collect()
}

/// Relative RMS error √(Σ|a−r|²/Σ|r|²) over the vertices `pick` selects.
fn rel_rms(a: &[[f32; 3]], r: &[[f32; 3]], pick: impl Fn(usize) -> bool) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (v, (a, r)) in a.iter().zip(r).enumerate() {
        if pick(v) {
            for c in 0..3 {
                let (a, r) = (f64::from(a[c]), f64::from(r[c]));
                num += (a - r) * (a - r);
                den += r * r;
            }
        }
    }
    (num / den).sqrt()
}

/// Every placement's positions and triangles in one list (like the bake's world mesh).
fn world(s: &Scene) -> (Vec<Vec3>, Vec<Vec3>, Vec<[u32; 3]>) {
    let (mut p, mut n, mut t) = (Vec::new(), Vec::new(), Vec::new());
    for pl in &s.placements {
        let base = p.len() as u32;
        p.extend_from_slice(&pl.positions);
        n.extend_from_slice(&pl.normals);
        t.extend(pl.triangles.iter().map(|x| x.map(|i| i + base)));
    }
    (p, n, t)
}

#[test]
fn every_vertex_of_a_convex_mesh_is_clear_at_any_scale() {
    for (scale, offset) in [
        (1.0, Vec3::ZERO),
        (1e-3, Vec3::ZERO),
        (1e3, Vec3::ZERO),
        (1.0, Vec3::new(1e3, -2e3, 5e2)),
    ] {
        for mesh in [
            samples::sphere(Vec3::ZERO, 1.0, 12),
            samples::cuboid(Vec3::splat(-1.0), Vec3::new(1.0, 0.5, 2.0)),
        ] {
            let mut s = scene(vec![mesh]);
            for p in &mut s.placements[0].positions {
                *p = *p * scale + offset;
            }
            let (p, n, t) = world(&s);
            let accel = Accel::build(&p, &t);
            let clear = p
                .iter()
                .zip(&n)
                .filter(|(p, n)| accel.hemisphere_clear(**p, **n))
                .count();
            assert_eq!(clear, p.len(), "scale {scale}, offset {offset}");

            // Through the bake: no rays, and exactly the unshadowed transfer, for shadowed and
            // interreflected transfer alike.
            let un = transfer::bake(
                &s,
                &opts(TransferKind::Unshadowed, 3, 0, PointSet::Stratified),
                &|_| {},
            );
            for kind in [TransferKind::Shadowed, TransferKind::Interreflected] {
                let t = transfer::bake(&s, &opts(kind, 3, 64, PointSet::Stratified), &|_| {});
                assert_eq!(t.rays, 0, "{kind:?}");
                assert_eq!(t.clear_vertices, p.len() as u64, "{kind:?}");
                assert_eq!(t.coeffs, un.coeffs, "{kind:?}");
            }
        }
    }
}

#[test]
fn concave_vertices_are_not_clear() {
    // Every vertex of a box seen from inside (normals inward) sees the opposite walls.
    let mut inside = samples::cuboid(Vec3::splat(-1.0), Vec3::splat(1.0));
    for n in &mut inside.normals {
        *n = -*n;
    }
    let s = scene(vec![inside]);
    let (p, n, t) = world(&s);
    let accel = Accel::build(&p, &t);
    assert!(p
        .iter()
        .zip(&n)
        .all(|(p, n)| !accel.hemisphere_clear(*p, *n)));
    // Zero, non-finite normals and non-finite points are never clear.
    assert!(!accel.hemisphere_clear(Vec3::splat(5.0), Vec3::ZERO));
    assert!(!accel.hemisphere_clear(Vec3::splat(5.0), Vec3::splat(f32::NAN)));
    assert!(!accel.hemisphere_clear(Vec3::splat(f32::INFINITY), Vec3::Y));
    // Far outside, facing away: clear; facing the box: not.
    assert!(accel.hemisphere_clear(Vec3::new(0.0, 5.0, 0.0), Vec3::Y));
    assert!(!accel.hemisphere_clear(Vec3::new(0.0, 5.0, 0.0), -Vec3::Y));
}

/// Exact (f64, no slack) Möller–Trumbore: does origin + t·d, t > 0, hit triangle (a, b, c)?
fn exact_hit(o: DVec3, d: DVec3, a: DVec3, b: DVec3, c: DVec3) -> bool {
    let (e1, e2) = (b - a, c - a);
    let pv = d.cross(e2);
    let det = e1.dot(pv);
    if det == 0.0 {
        return false;
    }
    let tv = o - a;
    let u = tv.dot(pv) / det;
    let qv = tv.cross(e1);
    let v = d.dot(qv) / det;
    let t = e2.dot(qv) / det;
    (0.0..=1.0).contains(&u) && v >= 0.0 && u + v <= 1.0 && t > 0.0
}

/// Property test over random triangle soups and random query points: a point reported clear
/// has no occluded ray among many random upper-hemisphere directions (both traversals), and
/// the answer agrees with a brute-force "some triangle vertex lies above the plane" test
/// wherever that vertex is not within a few ε of the plane.
#[test]
fn hemisphere_clear_is_conservative_on_random_meshes() {
    let mut rng = Rng::for_element(2026, 7);
    let (mut clear_cases, mut blocked_cases, mut rays, mut slack_hits) = (0, 0, 0_u64, 0);
    let meshes = if cfg!(debug_assertions) { 60 } else { 300 };
    for _ in 0..meshes {
        let mut pos = Vec::new();
        let ntri = 5 + (rng.next_u32() % 30) as usize;
        for _ in 0..3 * ntri {
            pos.push(Vec3::new(
                (2.0 * rng.next_f64() - 1.0) as f32,
                (2.0 * rng.next_f64() - 1.0) as f32,
                (2.0 * rng.next_f64() - 1.0) as f32,
            ));
        }
        let tris: Vec<[u32; 3]> = (0..ntri as u32)
            .map(|k| [3 * k, 3 * k + 1, 3 * k + 2])
            .collect();
        let accel = Accel::build(&pos, &tris);
        for q in 0..20 {
            // Half the points on a triangle vertex (a mesh vertex), half in the open.
            let p = if q % 2 == 0 {
                pos[(rng.next_u32() as usize) % pos.len()]
            } else {
                Vec3::new(
                    (3.0 * rng.next_f64() - 1.5) as f32,
                    (3.0 * rng.next_f64() - 1.5) as f32,
                    (3.0 * rng.next_f64() - 1.5) as f32,
                )
            };
            // Normals biased outward, so a fair share of points is clear.
            let r = shbake::math::sampling::uniform_sphere(rng.next_dvec2());
            let n = (p.as_dvec3().normalize_or_zero() * 1.5 + r)
                .normalize()
                .as_vec3();
            let clear = accel.hemisphere_clear(p, n);
            // Brute force on the triangle vertices, in f64.
            let eps = f64::from(accel.offset_abs()) * 4.0;
            let top = pos
                .iter()
                .map(|v| (v.as_dvec3() - p.as_dvec3()).dot(n.as_dvec3()))
                .fold(f64::NEG_INFINITY, f64::max);
            if top > eps {
                assert!(
                    !clear,
                    "a vertex is {top} above the plane, yet reported clear"
                );
            }
            if top <= 0.0 {
                assert!(
                    clear,
                    "every vertex is below the plane ({top}), yet not clear"
                );
            }
            let origin = accel.offset_origin(p, n);
            let (t, b, nn) = frame(n.as_dvec3());
            let mut any = false;
            for _ in 0..128 {
                let d = to_world(uniform_hemisphere(rng.next_dvec2()), t, b, nn);
                let hit = tris.iter().any(|t| {
                    let v = |k: u32| pos[k as usize].as_dvec3();
                    exact_hit(origin.as_dvec3(), d, v(t[0]), v(t[1]), v(t[2]))
                });
                if clear && accel.occluded(origin, d.as_vec3(), f32::INFINITY) {
                    // Only the tracer's barycentric slack (triangles enlarged by 2⁻²⁰ so rays
                    // cannot slip through shared edges) reaches above a vertex's tangent plane,
                    // at grazing angles on the vertex's own, steeply tilted triangle.
                    slack_hits += 1;
                }
                any |= hit;
                rays += 1;
            }
            if clear {
                assert!(!any, "reported clear but a ray is occluded (p {p}, n {n})");
                clear_cases += 1;
            }
            if any {
                blocked_cases += 1;
            }
        }
    }
    eprintln!(
        "hemisphere_clear: {clear_cases} clear, {blocked_cases} occluded points, {rays} exact \
         rays; {slack_hits} rays from clear points hit in the f32 tracer (edge slack)"
    );
    assert!(
        clear_cases > meshes * 2,
        "too few clear cases: {clear_cases}"
    );
    assert!(
        blocked_cases > meshes * 5,
        "too few occluded cases: {blocked_cases}"
    );
}

/// `--bands auto` bakes the most bands once and truncates: the n-band transfer must be the
/// prefix of the higher-band one. It is bit for bit while both band counts use the same SH
/// evaluation path (f32 polynomials up to 4 bands, the f64 recurrence above), and within f32
/// rounding of the basis (2e-7 per ray) across the paths.
#[test]
fn lower_band_transfer_is_a_prefix_of_higher_band_transfer() {
    let s = scene(vec![
        samples::plane(1.0, 6),
        samples::sphere(Vec3::new(0.0, 0.5, 0.0), 0.4, 6),
    ]);
    for (kind, sampler) in [
        (TransferKind::Unshadowed, PointSet::Stratified),
        (TransferKind::Shadowed, PointSet::Stratified),
        (TransferKind::Shadowed, PointSet::Sobol),
        (TransferKind::Interreflected, PointSet::Stratified),
    ] {
        let lo = transfer::bake(&s, &opts(kind, 2, 64, sampler), &|_| {});
        let same_path = transfer::bake(&s, &opts(kind, 4, 64, sampler), &|_| {});
        // (Whole-struct equality would compare the bounce timings of interreflected bakes.)
        let cut = bake::truncate(&same_path, 2);
        let key = |t: &Transfer| {
            (
                t.bands,
                t.channels,
                t.coeffs.clone(),
                t.rays,
                t.clear_vertices,
            )
        };
        assert_eq!(key(&cut), key(&lo), "{kind:?} {sampler:?}");
        assert_eq!(same_path.rays > 0, kind != TransferKind::Unshadowed);
        let other_path =
            bake::truncate(&transfer::bake(&s, &opts(kind, 5, 64, sampler), &|_| {}), 2);
        let worst = other_path
            .coeffs
            .concat()
            .iter()
            .zip(lo.coeffs.concat())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0_f32, f32::max);
        assert!(worst < 1e-6, "{kind:?} {sampler:?}: {worst}");
    }
}

#[test]
fn bands_auto_picks_few_bands_for_a_diffuse_sky_and_more_for_a_sun() {
    let s = sample_scene();
    // Diffuse skies: uniform (a furnace), a sky-to-ground gradient, and the CIE standard
    // overcast sky (1 + 2·sin elevation)/3 continued by its horizon value below.
    let uniform = env_of("uniform", |_| 1.0);
    let gradient = env_of("gradient", |d| 0.6 + 0.4 * d.y);
    let overcast = env_of("overcast", |d| (1.0 + 2.0 * d.y.max(0.0)) / 3.0);
    for kind in [TransferKind::Unshadowed, TransferKind::Shadowed] {
        let t = transfer::bake(&s, &opts(kind, 6, 64, PointSet::Sobol), &|_| {});
        let pick = |e: &EnvInput| {
            bake::choose_bands(&t, std::slice::from_ref(e), &Default::default(), 0.01).unwrap()
        };
        let (u, g, o, sun) = (
            pick(&uniform),
            pick(&gradient),
            pick(&overcast),
            pick(&default_env()),
        );
        let both = bake::choose_bands(
            &t,
            &[gradient.clone(), default_env()],
            &Default::default(),
            0.01,
        )
        .unwrap();
        for (name, c) in [
            ("uniform", &u),
            ("gradient", &g),
            ("overcast", &o),
            ("default (sun)", &sun),
        ] {
            let errs: Vec<String> = c
                .candidates
                .iter()
                .map(|(n, e)| format!("{n}: {:.2}%", 100.0 * e))
                .collect();
            eprintln!(
                "{kind:?} under {name}: {} → {} bands",
                errs.join(", "),
                c.bands
            );
        }
        assert_eq!(u.bands, 1, "{u:?}");
        assert!(g.bands <= 2, "{g:?}");
        assert!(o.bands <= sun.bands, "{o:?}");
        assert!(sun.bands >= 3, "sun: {sun:?}");
        // Worst environment decides; errors decrease to 0 at the reference band count.
        assert_eq!(both.bands, sun.bands.max(g.bands));
        assert_eq!(sun.candidates.len(), 6);
        assert_eq!(sun.candidates[5], (6, 0.0));
        let chosen = sun.candidates[sun.bands - 1].1;
        assert!(chosen <= 0.01 && sun.candidates[sun.bands - 2].1 > 0.01);
        // The stored result is the truncation, and its error is what was reported.
        let cut = bake::truncate(&t, sun.bands);
        let e = rel_rms(
            &shaded(&cut, &sh(&default_env(), sun.bands)),
            &shaded(&t, &sh(&default_env(), 6)),
            |_| true,
        );
        assert!(
            (e - chosen).abs() < 1e-6 * (1.0 + chosen),
            "{e} vs {chosen}"
        );
    }
}

#[test]
fn samples_auto_meets_the_tolerance_with_fewer_rays_than_the_fixed_default() {
    let s = sample_scene();
    let env = sh(&default_env(), 3);
    // Reference: 8192 Sobol rays at every 16th vertex, another seed.
    let sub = |g: u64| g % 16 == 0;
    let reference = transfer::bake_vertices(
        &s,
        &TransferOptions {
            seed: 99,
            ..opts(TransferKind::Shadowed, 3, 8192, PointSet::Sobol)
        },
        &sub,
        &|_| {},
    );
    let r = shaded(&reference, &env);
    let fixed = transfer::bake(
        &s,
        &opts(
            TransferKind::Shadowed,
            3,
            transfer::DEFAULT_SAMPLES,
            PointSet::Stratified,
        ),
        &|_| {},
    );
    let e_fixed = rel_rms(&shaded(&fixed, &env), &r, |v| sub(v as u64));
    let tol = 0.01;
    let a = AdaptiveOptions {
        tolerance: tol,
        ..AdaptiveOptions::default()
    };
    let auto = bake_adaptive(
        &s,
        &opts(TransferKind::Shadowed, 3, 0, PointSet::Sobol),
        &a,
        std::slice::from_ref(&env),
        &|_| {},
    );
    let e_auto = rel_rms(&shaded(&auto.transfer, &env), &r, |v| sub(v as u64));
    let st = SampleStats::from_counts(&auto.samples);
    eprintln!(
        "sample scene ({} vertices): fixed 512 stratified {} rays, error {e_fixed:.4}; auto (T = {tol}) {} rays \
         (pilot {}), error {e_auto:.4}, {} clear, {} unconverged, rays per vertex min {} median {} mean {:.1} max {}, \
         histogram {:?}",
        auto.samples.len(),
        fixed.rays,
        auto.transfer.rays,
        auto.pilot_rays,
        auto.transfer.clear_vertices,
        auto.unconverged,
        st.min,
        st.median,
        st.mean,
        st.max,
        st.histogram
    );
    assert!(e_auto <= tol, "auto error {e_auto} above {tol}");
    assert!(
        auto.transfer.rays < fixed.rays,
        "{} vs {}",
        auto.transfer.rays,
        fixed.rays
    );
    assert_eq!(
        auto.transfer.rays,
        auto.pilot_rays + auto.samples.iter().map(|&n| u64::from(n)).sum::<u64>()
    );
    // Something was adapted: several bucket sizes are in use.
    assert!(st.histogram.len() >= 4, "{:?}", st.histogram);
}

#[test]
fn an_auto_vertex_has_exactly_the_fixed_sobol_value_at_its_count_and_any_thread_count() {
    let s = scene(vec![
        samples::plane(1.0, 8),
        samples::sphere(Vec3::new(0.0, 0.45, 0.0), 0.4, 8),
    ]);
    let env = sh(&default_env(), 3);
    let o = opts(TransferKind::Shadowed, 3, 0, PointSet::Sobol);
    let a = AdaptiveOptions::default();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| bake_adaptive(&s, &o, &a, std::slice::from_ref(&env), &|_| {}))
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one.transfer, two.transfer);
    assert_eq!(one.samples, two.samples);
    let nc = 9;
    let flat: Vec<f32> = one.transfer.coeffs.concat();
    let mut checked = 0;
    for n in [64_u32, 128, 256] {
        let fixed = transfer::bake(
            &s,
            &TransferOptions {
                samples: n as usize,
                ..o.clone()
            },
            &|_| {},
        );
        let ff: Vec<f32> = fixed.coeffs.concat();
        for (v, &k) in one.samples.iter().enumerate() {
            if k == n {
                assert_eq!(
                    flat[v * nc..(v + 1) * nc],
                    ff[v * nc..(v + 1) * nc],
                    "vertex {v}, {n} rays"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 10, "{checked}");
}

/// Writes the (debug-coarse) sample scene as a .glb and a convex sphere as another.
fn write_assets(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let scene = dir.join("scene.glb");
    samples::write_glb(&scene, &sample_objects()).unwrap();
    let ball = dir.join("ball.glb");
    samples::write_glb(
        &ball,
        &[("ball", samples::sphere(Vec3::ZERO, 1.0, 16), [1.0; 4])],
    )
    .unwrap();
    (scene, ball)
}

fn report(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `shbake bake INPUT -o DIR/o.glb ARGS --report DIR/r.json`, which must succeed: its stderr
/// and the report.
fn bake_reporting(input: &Path, dir: &Path, args: &[&str]) -> (String, Value) {
    let (out, rep) = (dir.join("o.glb"), dir.join("r.json"));
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let (input, out, rep) = (s(input), s(&out), s(&rep));
    let mut all = vec!["bake", input.as_str(), "-o", out.as_str()];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--report", rep.as_str()]);
    let run = common::shbake(&all);
    assert_eq!(run.code, 0, "{}", run.stderr);
    (run.stderr, report(&dir.join("r.json")))
}

#[test]
fn a_convex_asset_under_samples_auto_traces_no_rays() {
    let d = common::tempdir();
    let (_, ball) = write_assets(d.path());
    let (stderr, r) = bake_reporting(&ball, d.path(), &["--samples", "auto"]);
    assert_eq!(r["rays"], 0, "{r}");
    assert_eq!(r["samples"]["mode"], "auto");
    assert_eq!(r["samples"]["clear_vertices"], r["vertices"]);
    assert_eq!(r["samples"]["max"], 0);
    assert!(stderr.contains("vertices clear"), "{stderr}");
}

#[test]
fn samples_auto_refuses_a_sampler_it_would_ignore() {
    // --samples auto always draws progressive Sobol' points: another --sampler is an error that
    // names the option and writes nothing; --sampler sobol is accepted.
    let d = common::tempdir();
    let (_, ball) = write_assets(d.path());
    let out = d.path().join("refused.glb");
    let (ball_s, out_s) = (ball.to_string_lossy(), out.to_string_lossy());
    for sampler in ["uniform", "stratified", "fibonacci"] {
        let run = common::shbake(&[
            "bake",
            &ball_s,
            "-o",
            &out_s,
            "--samples",
            "auto",
            "--sampler",
            sampler,
        ]);
        assert_eq!(run.code, 2, "{sampler}: {}", run.stderr);
        assert!(
            run.stderr.contains(&format!("--sampler {sampler}")) && run.stderr.contains("sobol"),
            "{}",
            run.stderr
        );
        assert!(!out.exists(), "{sampler}: wrote an output");
    }
    let (_, r) = bake_reporting(
        &ball,
        d.path(),
        &["--samples", "auto", "--sampler", "sobol"],
    );
    assert_eq!(r["samples"]["mode"], "auto");
}

#[test]
fn the_report_is_byte_identical_across_runs_and_thread_counts() {
    let d = common::tempdir();
    let (scene, _) = write_assets(d.path());
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let mut reports = Vec::new();
    let mut outputs = Vec::new();
    for (k, threads) in ["1", "2", "2"].iter().enumerate() {
        let (out, rep) = (
            d.path().join(format!("o{k}.glb")),
            d.path().join(format!("r{k}.json")),
        );
        let run = common::shbake(&[
            "bake",
            &s(&scene),
            "-o",
            &s(&out),
            "--samples",
            "auto",
            "--bands",
            "auto",
            "--max-bands",
            "4",
            "--quantize",
            "auto",
            "--threads",
            threads,
            "--report",
            &s(&rep),
        ]);
        assert_eq!(run.code, 0, "{}", run.stderr);
        assert!(
            run.stderr.contains("bands auto: truncation error"),
            "{}",
            run.stderr
        );
        reports.push(std::fs::read(&rep).unwrap());
        outputs.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(reports[0], reports[1]);
    assert_eq!(reports[1], reports[2]);
    assert_eq!(outputs[0], outputs[1]);
    assert_eq!(outputs[1], outputs[2]);
    let r = report(&d.path().join("r0.json"));
    eprintln!("{}", serde_json::to_string(&r).unwrap());
    assert!(r.get("timing").is_none());
    assert_eq!(r["bands"]["mode"], "auto");
    assert_eq!(r["bands"]["candidates"].as_array().unwrap().len(), 4);
    let chosen = r["bands"]["bands"].as_u64().unwrap();
    assert!((1..=4).contains(&chosen));
    assert!(r["bands"]["error"].as_f64().unwrap() <= 0.01);
    let hist: u64 = r["samples"]["histogram"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["vertices"].as_u64().unwrap())
        .sum();
    assert_eq!(Some(hist), r["vertices"].as_u64());
    assert!(r["bytes_added"].as_u64().unwrap() > 0);
    assert!(r["memory_estimate"].as_u64().unwrap() > 0);
    // --quantize auto: every candidate measured, the chosen one within the tolerance.
    let q = &r["quantization"];
    let cands = q["candidates"].as_array().unwrap();
    assert_eq!(cands.len(), 3, "{q}");
    let chosen_q = cands
        .iter()
        .find(|c| c["storage"] == q["storage"])
        .expect("chosen candidate listed");
    assert!(chosen_q["error"].as_f64().unwrap() <= 0.01, "{q}");
    // The stored band count is the chosen one.
    let doc = common::read_doc(&d.path().join("o0.glb"));
    let ext = &doc.prim(0, 0)["extensions"]["EXT_sh_radiance_transfer"];
    assert_eq!(ext["bands"].as_u64(), Some(chosen), "{ext}");
    assert_eq!(
        ext["quantization"]["componentType"], 5123,
        "u16 chosen: {ext}"
    );
    // --report-timing adds (only) the timing key.
    let rep = d.path().join("t.json");
    let run = common::shbake(&[
        "bake",
        &s(&scene),
        "-o",
        &s(&d.path().join("t.glb")),
        "--samples",
        "64",
        "--report",
        &s(&rep),
        "--report-timing",
    ]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let t = report(&rep);
    assert!(t["timing"]["transfer"].as_f64().is_some());
    assert_eq!(t["samples"]["mode"], "fixed");
    assert_eq!(t["samples"]["requested"], 64);
    // Refused combinations.
    let run = common::shbake(&[
        "bake",
        &s(&scene),
        "-o",
        &s(&d.path().join("x.glb")),
        "--samples",
        "auto",
        "--transfer",
        "interreflected",
    ]);
    assert_eq!(run.code, 4, "{}", run.stderr);
}

/// `choose_bands` projects each map once at the most bands and truncates: an n-band projection
/// equals the first n² coefficients of a higher-band one to rounding (not bit for bit: the
/// rotated projection sums in a different order).
#[test]
fn lower_band_projection_is_the_prefix_of_a_higher_band_one() {
    let mut e = shbake::bake::EnvInput::default_env(256, 128);
    e.rotation = shbake::math::rotate::quat_from_euler_xyz_deg(20.0, -35.0, 10.0);
    e.scale = 1.7;
    let full = e.project(6).unwrap();
    for n in 1..6 {
        let low = e.project(n).unwrap();
        assert_eq!(low.coefficients.len(), n * n);
        for (i, (a, b)) in low.coefficients.iter().zip(&full.coefficients).enumerate() {
            for c in 0..3 {
                let scale = b[c].abs().max(full.coefficients[0][c].abs());
                assert!(
                    (a[c] - b[c]).abs() <= 1e-12 * scale,
                    "{n} bands, coefficient {i}, channel {c}: {} vs {}",
                    a[c],
                    b[c]
                );
            }
        }
    }
}

/// Shaded radiance of every baked vertex of a written asset, as an engine shows it (each
/// primitive under its stored environment, dequantized).
fn shaded_file(path: &Path) -> Vec<[f32; 3]> {
    shbake::preview::shade_file(path, None)
        .unwrap()
        .into_iter()
        .flat_map(|s| s.radiance)
        .collect()
}

#[test]
fn all_auto_choices_together_meet_the_tolerance_against_a_many_band_reference() {
    // `--bands auto --samples auto --quantize auto` share the tolerance (spec eq. 22),
    // so the stored result as a whole — truncation, noise and rounding — is within T of a
    // bake with more bands and far more rays. CIE overcast sky, shadowed.
    let d = common::tempdir();
    let (scene, _) = write_assets(d.path());
    let env = env_of("overcast", |d| (1.0 + 2.0 * d.y.max(0.0)) / 3.0);
    let tol = 0.02;
    let base = bake::BakeOptions {
        transfer: opts(TransferKind::Shadowed, 3, 0, PointSet::Sobol),
        tolerance: tol,
        ..bake::BakeOptions::default()
    };
    let auto_opts = bake::BakeOptions {
        quantize: shbake::pack::QuantizeChoice::Auto,
        auto: bake::AutoOptions {
            samples: Some(AdaptiveOptions::default()),
            max_bands: Some(6),
        },
        ..base.clone()
    };
    let run = |out: &Path, o: &bake::BakeOptions| {
        bake::bake(&scene, out, std::slice::from_ref(&env), o, &|_, _| {}).unwrap()
    };
    let auto_out = d.path().join("auto.glb");
    let r = run(&auto_out, &auto_opts);
    let budget = bake::Budget::of(&auto_opts);
    let sq = |x: f64| (x / tol) * (x / tol);
    assert!((sq(budget.bands) + sq(budget.samples) + sq(budget.quantize) - 1.0).abs() < 1e-12);
    assert!(r.choices.bands.converged(), "{:?}", r.choices.bands);
    assert!(r.choices.bands.bands < 6);

    let reference_out = d.path().join("reference.glb");
    let reference_opts = bake::BakeOptions {
        transfer: TransferOptions {
            seed: 99,
            ..opts(TransferKind::Shadowed, 8, 4096, PointSet::Sobol)
        },
        ..base
    };
    let reference = run(&reference_out, &reference_opts);
    let (a, b) = (shaded_file(&auto_out), shaded_file(&reference_out));
    assert_eq!(a.len(), b.len());
    let err = rel_rms(&a, &b, |_| true);
    eprintln!(
        "all auto at T = {tol}: {} bands, {} rays ({} for the reference), {} B added \
         ({} for the reference), storage {}, error against 8 bands × 4096 rays {err:.4}",
        r.choices.bands.bands,
        r.rays,
        reference.rays,
        r.write.bytes_added,
        reference.write.bytes_added,
        r.quantization.chosen.name(),
    );
    assert!(err <= tol, "{err} > {tol}");
}

#[test]
fn bands_auto_says_when_no_band_count_below_the_maximum_meets_the_tolerance() {
    // Under the default sky's sun, 2 bands are far from 3: the choice is the maximum, and the
    // report and the warning say it is not shown to meet the tolerance.
    let d = common::tempdir();
    let (scene, _) = write_assets(d.path());
    let args = ["--samples", "64", "--bands", "auto"];
    let (stderr, r) = bake_reporting(
        &scene,
        d.path(),
        &[&args[..], &["--max-bands", "3"]].concat(),
    );
    assert_eq!(r["bands"]["bands"], 3, "{r}");
    assert_eq!(r["bands"]["converged"], false, "{r}");
    assert_eq!(r["bands"]["tolerance"], 0.01, "{r}");
    assert!(stderr.contains("bands auto did not converge"), "{stderr}");
    // With room to converge, the same scene under a uniform sky converges at once.
    let white = d.path().join("white.hdr");
    shbake::env::load::write_hdr(&white, &EnvMap::from_fn(64, 32, |_| [1.0; 3])).unwrap();
    let white = white.to_string_lossy().into_owned();
    let (stderr, r) = bake_reporting(&scene, d.path(), &[&args[..], &["--env", &white]].concat());
    assert_eq!(r["bands"]["converged"], true, "{r}");
    assert!(!stderr.contains("did not converge"), "{stderr}");
}

#[test]
fn a_vanishing_odd_band_does_not_count_as_convergence() {
    // Unshadowed transfer is the clamped cosine: its bands l = 3, 5 vanish, so 5 bands (l ≤ 4)
    // equal 6 exactly while l = 6 still matters under a peaked sky. Choosing 5 of 6 must not
    // be called converged.
    let s = scene(vec![samples::sphere(Vec3::ZERO, 1.0, 24)]);
    let lobe = env_of("lobe", |d| (12.0 * (d.y - 1.0)).exp());
    let t = transfer::bake(
        &s,
        &opts(TransferKind::Unshadowed, 6, 0, PointSet::Sobol),
        &|_| {},
    );
    let c = bake::choose_bands(&t, std::slice::from_ref(&lobe), &Default::default(), 0.01).unwrap();
    let e = |n: usize| c.candidates[n - 1].1;
    assert!(e(5) < 1e-6, "{:?}", c.candidates);
    assert!(e(4) > 0.01, "{:?}", c.candidates);
    assert_eq!(c.bands, 5);
    assert!(!c.converged(), "{c:?}");
    // With two more bands to compare against, 7 of 8 (l = 7 vanishes) is not converged either,
    // and the measured l = 6 band is what 5 bands lack.
    let t8 = transfer::bake(
        &s,
        &opts(TransferKind::Unshadowed, 8, 0, PointSet::Sobol),
        &|_| {},
    );
    let c8 =
        bake::choose_bands(&t8, std::slice::from_ref(&lobe), &Default::default(), 0.01).unwrap();
    assert!(c8.candidates[4].1 > 1e-4, "{:?}", c8.candidates);
    assert!(c8.bands == 7 || c8.converged(), "{c8:?}");
    // Every odd l > 1 vanishes: n = 3, 5, 7 bands equal n + 1 to rounding. Measured against 8,
    // 5 bands (missing only l = 6) are within 1%, and with l = 6 and 7 beyond them that counts
    // as converged.
    let e8 = |n: usize| c8.candidates[n - 1].1;
    for n in [3, 5, 7] {
        assert!((e8(n) - e8(n + 1)).abs() < 1e-6, "{:?}", c8.candidates);
    }
    assert_eq!(c8.bands, 5, "{c8:?}");
    assert!(c8.converged(), "{c8:?}");
}
