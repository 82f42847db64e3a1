//! The fast 8-wide traversal of `Accel` against the simple obvhs BVH2 traversal it replaced
//! (`occluded_reference`, `closest_hit_reference`), on the bake's own rays and on random rays,
//! over a generated self-shadowing mesh and (when `../shared` is present) real corpus meshes.
//! Both traversals share the leaf test, so the answers must be identical: the only tolerated
//! difference is which of two triangles hit at the same t (a shared edge) `closest_hit` reports.

use crate::common;

use glam::Vec3;
use shbake::accel::{Accel, Hit, Simd};
use shbake::math::sequence::Rng;
use shbake_lab::{self as bench, BenchMesh, RayBatch};
use std::path::PathBuf;

fn corpus_model(rel: &str) -> Option<PathBuf> {
    common::corpus_path(&format!("models/{rel}"))
}

/// One `Accel` per traversal path this CPU can run (`Simd::available`, fastest first: the
/// streams of AVX-512, AVX2 and portable code, and the scalar path), all checked against the
/// simple reference traversal.
struct Paths {
    all: Vec<Accel>,
}

impl Paths {
    fn new(m: &BenchMesh) -> Self {
        let all: Vec<Accel> = Simd::available()
            .into_iter()
            .map(|s| {
                let mut a = Accel::build(&m.positions, &m.triangles);
                a.set_simd(s).expect("an available path");
                assert!(a.is_wide());
                a
            })
            .collect();
        assert!(all.len() >= 2, "portable and scalar run everywhere");
        Paths { all }
    }

    /// The fastest path.
    fn best(&self) -> &Accel {
        &self.all[0]
    }

    /// Asserts all occlusion answers agree; returns whether occluded.
    fn occluded(&self, o: Vec3, d: Vec3, tmax: f32) -> bool {
        let r = self.best().occluded_reference(o, d, tmax);
        for acc in &self.all {
            assert_eq!(
                acc.occluded(o, d, tmax),
                r,
                "{} and reference disagree: o {o:?} d {d:?} tmax {tmax}",
                acc.simd()
            );
        }
        r
    }

    /// Asserts the closest hits agree; returns 1 for a tie between different triangles.
    fn closest(&self, o: Vec3, d: Vec3, tmax: f32) -> u32 {
        let r = self.best().closest_hit_reference(o, d, tmax);
        let mut ties = 0;
        for acc in &self.all {
            let f = acc.closest_hit(o, d, tmax);
            match (f, r) {
                (None, None) => {}
                (Some(f), Some(r)) if f == r => {}
                (Some(f), Some(r)) => {
                    // Only a tie at a shared edge/vertex may differ: same t up to rounding.
                    assert!(
                        (f.t - r.t).abs() <= 1e-6 * r.t.max(1.0),
                        "closest t differs: {f:?} vs {r:?} (o {o:?} d {d:?})"
                    );
                    ties = 1;
                }
                (f, r) => panic!("closest hit fast {f:?} reference {r:?} (o {o:?} d {d:?})"),
            }
        }
        ties
    }
}

/// The bake's rays (offset origins, cosine-weighted stratified directions) of every `stride`-th
/// vertex: occlusion must agree ray by ray, and the occluded fraction is returned.
fn check_bake_rays(m: &BenchMesh, t: &Paths, stride: usize, k: usize) -> f64 {
    let (mut n, mut occ) = (0_u64, 0_u64);
    for v in (0..m.positions.len()).step_by(stride) {
        let b = RayBatch::generate(t.best(), m, v..v + 1, k, 7);
        let o = b.origins[0];
        let mut bundles: Vec<Vec<bool>> = Vec::new();
        for acc in &t.all {
            let mut bundle = vec![false; b.dirs.len()];
            acc.occluded_bundle(o, &b.dirs, f32::INFINITY, &mut bundle);
            bundles.push(bundle);
        }
        for (k, d) in b.dirs.iter().enumerate() {
            let r = t.occluded(o, *d, f32::INFINITY);
            for (acc, bundle) in t.all.iter().zip(&bundles) {
                assert_eq!(
                    bundle[k],
                    r,
                    "{} bundle differs from single ray",
                    acc.simd()
                );
            }
            occ += u64::from(r);
            n += 1;
        }
    }
    assert!(n > 0);
    occ as f64 / n as f64
}

/// Random rays from inside a box around the mesh, random directions, finite and infinite tmax.
fn check_random_rays(m: &BenchMesh, t: &Paths, count: usize) -> (usize, usize, u32) {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for p in &m.positions {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let ext = hi - lo;
    let mut rng = Rng::for_element(3, m.triangles.len() as u64);
    let mut u = || rng.next_f64() as f32;
    let (mut occ, mut hits, mut ties) = (0, 0, 0);
    for i in 0..count {
        let o = lo - 0.1 * ext + Vec3::new(u(), u(), u()) * 1.2 * ext;
        let d = Vec3::new(u() - 0.5, u() - 0.5, u() - 0.5);
        // Axis-aligned directions exercise the 1/d clamp.
        let d = if i % 17 == 0 {
            Vec3::new(0.0, d.y, 0.0)
        } else {
            d
        };
        let tmax = if i % 3 == 0 {
            u() * ext.length()
        } else {
            f32::INFINITY
        };
        occ += usize::from(t.occluded(o, d, tmax));
        ties += t.closest(o, d, tmax);
        hits += usize::from(t.best().closest_hit(o, d, tmax).is_some());
    }
    (occ, hits, ties)
}

#[test]
fn fast_traversal_matches_reference_on_a_torus_knot() {
    let m = bench::torus_knot(20_000);
    let t = Paths::new(&m);
    let frac = check_bake_rays(&m, &t, 97, 64);
    // A torus knot shadows itself: neither all-miss nor all-hit (a test that could not fail
    // would be meaningless).
    assert!(frac > 0.05 && frac < 0.95, "occluded fraction {frac}");
    let (occ, hits, ties) = check_random_rays(&m, &t, 4000);
    eprintln!("torus knot: bake rays occluded {frac:.4}; random: {occ} occluded, {hits} hits, {ties} ties");
    assert!(occ > 400 && hits > 400 && ties < 20);
}

#[test]
fn fast_traversal_matches_reference_on_damaged_helmet() {
    let Some(p) = corpus_model("DamagedHelmet/glTF-Binary/DamagedHelmet.glb") else {
        return;
    };
    let m = bench::load(&p).expect("load helmet");
    let t = Paths::new(&m);
    let frac = check_bake_rays(&m, &t, 61, 64);
    let (occ, hits, ties) = check_random_rays(&m, &t, 3000);
    eprintln!(
        "helmet: bake rays occluded {frac:.4}; random: {occ} occluded, {hits} hits, {ties} ties"
    );
    assert!(frac > 0.05 && frac < 0.95 && occ > 100 && ties < 20);
}

#[test]
fn fast_traversal_matches_reference_on_reciprocating_saw_subset() {
    let Some(p) = corpus_model("ReciprocatingSaw/glTF-Binary/ReciprocatingSaw.glb") else {
        return;
    };
    let m = bench::load(&p).expect("load saw");
    let t = Paths::new(&m);
    let frac = check_bake_rays(&m, &t, 1999, 64);
    let (occ, _, ties) = check_random_rays(&m, &t, 1500);
    eprintln!("saw: bake rays occluded {frac:.4}; random: {occ} occluded, {ties} ties");
    assert!(frac > 0.05 && ties < 20);
}

/// A mesh big enough for several wide levels plus extra triangles appended at `extra`.
fn knot_with(extra_pos: &[Vec3], extra_tris: &[[u32; 3]]) -> (Accel, usize) {
    let m = bench::torus_knot(5_000);
    let base = m.positions.len() as u32;
    let mut pos = m.positions.clone();
    pos.extend_from_slice(extra_pos);
    let mut tris = m.triangles.clone();
    tris.extend(extra_tris.iter().map(|t| t.map(|i| i.saturating_add(base))));
    let a = Accel::build(&pos, &tris);
    assert!(a.is_wide());
    (a, m.triangles.len())
}

#[test]
fn near_hits_are_not_lost_in_the_wide_traversal() {
    // A small triangle far from the knot, 1e-6 below ray origins (CWBVH would drop t < 1e-4).
    let c = Vec3::new(20.0, 0.0, 0.0);
    let s = 1e-3;
    let extra = [c, c + Vec3::new(s, 0.0, 0.0), c + Vec3::new(0.0, s, 0.0)];
    let (a, n) = knot_with(&extra, &[[0, 1, 2]]);
    for gap in [1e-6_f32, 1e-5, 5e-5] {
        let o = c + Vec3::new(s * 0.25, s * 0.25, gap);
        let h: Hit = a.closest_hit(o, -Vec3::Z, 1.0).expect("near hit");
        assert_eq!(h.triangle as usize, n);
        assert!((h.t - gap).abs() <= 1e-6 * 20.0, "t {} gap {gap}", h.t);
        assert!(a.occluded(o, -Vec3::Z, 1.0));
        assert!(a.occluded(o, -Vec3::Z, f32::INFINITY));
        // The segment stops short of it.
        assert!(!a.occluded(o, -Vec3::Z, gap * 0.5));
        assert_eq!(
            a.occluded(o, -Vec3::Z, 1.0),
            a.occluded_reference(o, -Vec3::Z, 1.0)
        );
    }
}

#[test]
fn degenerate_triangles_are_never_hit_by_the_wide_traversal() {
    let c = Vec3::new(0.0, 0.0, 30.0);
    let e = Vec3::new(0.01, 0.0, 0.0);
    let extra = [
        c,
        c + e,
        c + 2.0 * e,                    // collinear
        Vec3::new(f32::NAN, 0.0, 30.0), // non-finite
        c + Vec3::new(0.0, 0.01, 0.0),
    ];
    // Collinear, repeated vertex, NaN vertex, out-of-range index (saturates past the end).
    let tris = [[0, 1, 2], [0, 0, 4], [3, 0, 4], [0, 4, u32::MAX - 10_000]];
    let (a, _) = knot_with(&extra, &tris);
    for k in 0..50 {
        // Rays through points of the segment, along ±y and ±z (the knot lies far below).
        let p = c + e * (2.0 * k as f32 / 49.0);
        for d in [Vec3::Y, -Vec3::Y, Vec3::Z] {
            let o = p - d;
            assert!(
                !a.occluded(o, d, f32::INFINITY),
                "hit a degenerate triangle at {p:?}"
            );
            assert!(a.closest_hit(o, d, f32::INFINITY).is_none());
        }
    }
    // Non-finite rays never hit in the wide path either.
    assert!(!a.occluded(Vec3::NAN, Vec3::Z, 1.0));
    assert!(a.closest_hit(Vec3::ZERO, Vec3::ZERO, 1.0).is_none());
}

#[test]
fn occlusion_is_a_pure_function_of_the_ray() {
    // Two builds of the same mesh answer identically, in any order of queries.
    let m = bench::torus_knot(3_000);
    let a = Accel::build(&m.positions, &m.triangles);
    let b = Accel::build(&m.positions, &m.triangles);
    let batch = RayBatch::generate(&a, &m, 0..200, 32, 11);
    let fwd: Vec<bool> = (0..batch.len())
        .flat_map(|v| {
            let o = batch.origins[v];
            batch.dirs[batch.starts[v]..batch.starts[v + 1]]
                .iter()
                .map(move |d| (o, *d))
        })
        .map(|(o, d)| a.occluded(o, d, f32::INFINITY))
        .collect();
    let mut rev = Vec::new();
    for v in (0..batch.len()).rev() {
        let o = batch.origins[v];
        for d in batch.dirs[batch.starts[v]..batch.starts[v + 1]]
            .iter()
            .rev()
        {
            rev.push(b.occluded(o, *d, f32::INFINITY));
        }
    }
    rev.reverse();
    assert_eq!(fwd, rev);
}

#[test]
fn bundles_answer_like_single_rays_including_bad_rays() {
    // Packets of 16 with dead lanes (NaN, infinite, zero directions), partial last packets,
    // bundles longer than one regrouping chunk,
    // finite tmax, `out` shorter or longer than `dirs`, and a non-finite origin.
    let m = bench::torus_knot(5_000);
    let t = Paths::new(&m);
    eprintln!("paths: {:?}", Simd::available());
    let mut rng = Rng::for_element(5, 1);
    let mut u = || rng.next_f64() as f32;
    let (mut occ, mut n) = (0, 0);
    for v in (0..m.positions.len()).step_by(41) {
        let o = m.positions[v] + m.normals[v] * 0.01;
        // Mostly short bundles; every fifth one crosses the 256-ray regrouping chunk.
        let len = if v % 5 == 0 {
            257 + v % 300
        } else {
            1 + (v % 53)
        };
        let dirs: Vec<Vec3> = (0..len)
            .map(|i| match i % 11 {
                3 => Vec3::new(f32::NAN, 1.0, 0.0),
                5 => Vec3::ZERO,
                7 => Vec3::new(f32::INFINITY, 0.0, 0.0),
                _ => Vec3::new(u() - 0.5, u() - 0.5, u() - 0.5),
            })
            .collect();
        let tmax = if v % 2 == 0 { f32::INFINITY } else { 0.5 + u() };
        for acc in &t.all {
            let mut out = vec![true; len + 3];
            acc.occluded_bundle(o, &dirs, tmax, &mut out);
            for (k, d) in dirs.iter().enumerate() {
                let want = t.occluded(o, *d, tmax);
                assert_eq!(out[k], want, "vertex {v} ray {k} d {d:?} tmax {tmax}");
                occ += usize::from(want);
                n += 1;
            }
            // Entries past the rays are left alone.
            assert!(out[len..].iter().all(|&b| b));
            let mut short = vec![false; len / 2];
            acc.occluded_bundle(o, &dirs, tmax, &mut short);
            for (k, got) in short.iter().enumerate() {
                assert_eq!(*got, acc.occluded(o, dirs[k], tmax));
            }
        }
    }
    assert!(occ > n / 20 && occ < n * 19 / 20, "{occ}/{n}");
    let mut out = vec![true; 4];
    t.best()
        .occluded_bundle(Vec3::NAN, &[Vec3::X; 4], f32::INFINITY, &mut out);
    assert_eq!(out, [false; 4]);
}

#[test]
fn gnu_time_peak_memory_line_is_parsed() {
    // The peak-memory column of the bench table comes from `/usr/bin/time -v`.
    let report = "\tCommand being timed: \"shbake bake x.glb\"\n\tMaximum resident set size (kbytes): 123456\n\tAverage resident set size (kbytes): 0\n";
    assert_eq!(bench::parse_max_rss(report), Some(123_456 * 1024));
    assert_eq!(
        bench::parse_max_rss("Average resident set size (kbytes): 7"),
        None
    );
}

/// One harness run's JSON lines: `(mode, threads, Mrays/s)` trace lines and a build line.
fn embree_json(traces: &[(&str, usize, f64)], build_s: f64) -> String {
    let mut s = String::new();
    for (mode, threads, m) in traces {
        s += &format!(
            "{{\"kind\":\"trace\",\"mode\":\"{mode}\",\"threads\":{threads},\"mrays_median\":{m},\"occluded_fraction\":0.5,\"verts\":10}}\n"
        );
    }
    s + &format!("{{\"kind\":\"build\",\"quality\":\"high\",\"build_s_median\":{build_s}}}\n")
}

#[test]
fn embree_runs_are_combined_mode_by_mode_by_median() {
    // The bench runs the Embree harness once per round; the table shows per-mode medians and
    // calls best the mode with the highest median, not the highest single run.
    let run = |single: f64, stream: (f64, f64), build: f64| {
        let json = embree_json(
            &[
                ("single", 1, single),
                ("single", 2, 2.0 * single),
                ("stream", 1, stream.0),
                ("stream", 2, stream.1),
            ],
            build,
        );
        bench::parse_embree(&json, 2).expect("trace lines")
    };
    // Round 2's stream 1T (20) is the best single figure, but single has the higher median.
    let runs = [
        run(10.0, (8.0, 30.0), 0.1),
        run(12.0, (20.0, 31.0), 0.3),
        run(11.0, (9.0, 29.0), 0.2),
    ];
    assert_eq!(runs[1].mode("stream", 0), 20.0);
    assert_eq!(runs[1].best(0), ("stream".to_string(), 20.0));
    let m = bench::EmbreeRates::median(&runs).expect("three runs");
    assert_eq!([m.mode("single", 0), m.mode("single", 1)], [11.0, 22.0]);
    assert_eq!([m.mode("stream", 0), m.mode("stream", 1)], [9.0, 30.0]);
    assert_eq!(m.best(0), ("single".to_string(), 11.0));
    assert_eq!(m.best(1), ("stream".to_string(), 30.0));
    assert!((m.build_ms - 200.0).abs() < 1e-9, "{}", m.build_ms);
    assert_eq!(m.occluded_fraction, 0.5);
    assert!(bench::EmbreeRates::median(&[]).is_none());
    // Each Embree run sits between two shbake runs: round i is their mean over run i.
    let ratios = bench::round_ratios(&[20.0, 24.0, 24.0, 42.0], &runs, "single", 0);
    assert_eq!(ratios, [2.2, 2.0, 3.0]);
    assert_eq!(
        bench::round_ratios(&[50.0, 70.0], &runs, "stream", 1),
        [2.0]
    );
    // The peak ratio divides the fastest runs of both sides, wherever they fall.
    assert_eq!(
        bench::peak_ratio(&[20.0, 60.0, 24.0], &runs, "stream", 0),
        3.0
    );
    assert_eq!(bench::peak_ratio(&[62.0], &runs, "stream", 1), 2.0);
}
