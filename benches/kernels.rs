//! Criterion benchmarks of the bake's kernels: SH basis evaluation (directions/s by band count
//! 2…8 and 10, f64 recurrence and f32 fast path), environment projection (pixels/s at 2048×1024),
//! BVH build (triangles/s, generated torus knots) and the whole shadowed transfer of the sample
//! scene for every point set (vertex·samples/s). Occlusion rays (Mrays/s, wide vs stock obvhs
//! traversal) are in `benches/trace.rs`. `cargo bench --bench kernels`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::{DVec3, Vec3};
use shbake::accel::Accel;
use shbake::math::sequence::PointSet;
use shbake::math::sh::Basis;
use shbake::scene::{Placement, Scene};
use shbake::transfer::{self, TransferKind, TransferOptions};
use std::hint::black_box;

fn directions(n: usize) -> Vec<DVec3> {
    let mut rng = shbake::math::sequence::Rng::for_element(1, 2);
    (0..n)
        .map(|_| shbake::math::sampling::uniform_sphere(rng.next_dvec2()))
        .collect()
}

fn basis(c: &mut Criterion) {
    let dirs = directions(4096);
    let dirs32: Vec<Vec3> = dirs.iter().map(|d| d.as_vec3()).collect();
    let mut g = c.benchmark_group("sh_basis");
    g.throughput(Throughput::Elements(dirs.len() as u64));
    for bands in [2, 3, 4, 5, 6, 7, 8, 10] {
        let b = Basis::new(bands);
        let mut out = vec![0.0; b.len()];
        let mut out32 = vec![0.0f32; b.len()];
        g.bench_with_input(BenchmarkId::new("f64", bands), &bands, |bench, _| {
            bench.iter(|| {
                for d in &dirs {
                    b.eval(*d, &mut out);
                    black_box(&out);
                }
            })
        });
        g.bench_with_input(BenchmarkId::new("f32", bands), &bands, |bench, _| {
            bench.iter(|| {
                for d in &dirs32 {
                    b.eval_f32(*d, &mut out32);
                    black_box(&out32);
                }
            })
        });
    }
    g.finish();
}

fn projection(c: &mut Criterion) {
    let env = shbake::env::default::default_env(2048, 1024);
    let mut g = c.benchmark_group("env_projection_2048x1024");
    g.throughput(Throughput::Elements((env.width * env.height) as u64));
    g.sample_size(20);
    for bands in [3, 5, 9] {
        g.bench_with_input(BenchmarkId::from_parameter(bands), &bands, |bench, &n| {
            bench.iter(|| black_box(shbake::env::project::project(&env, n, 0.0)))
        });
    }
    g.finish();
}

fn bvh_build(c: &mut Criterion) {
    let mut g = c.benchmark_group("bvh_build");
    g.sample_size(10);
    for triangles in [10_000, 100_000] {
        let m = shbake_lab::torus_knot(triangles);
        g.throughput(Throughput::Elements(m.triangles.len() as u64));
        g.bench_with_input(
            BenchmarkId::new("torus_knot", m.triangles.len()),
            &m,
            |bench, m| bench.iter(|| black_box(Accel::build(&m.positions, &m.triangles))),
        );
    }
    g.finish();
}

fn bake(c: &mut Criterion) {
    let placements: Vec<Placement> = shbake::samples::sample_scene()
        .into_iter()
        .enumerate()
        .map(|(k, (_, m, _))| Placement {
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
    let scene = Scene {
        placements,
        skipped: Vec::new(),
    };
    let vertices: usize = scene.placements.iter().map(|p| p.positions.len()).sum();
    let samples = 64;
    let mut g = c.benchmark_group("shadowed_bake_sample_scene_k64");
    g.throughput(Throughput::Elements((vertices * samples) as u64));
    g.sample_size(10);
    for sampler in PointSet::ALL {
        let opts = TransferOptions {
            kind: TransferKind::Shadowed,
            bands: 3,
            samples,
            seed: 0,
            sampler,
            ..TransferOptions::default()
        };
        g.bench_function(sampler.name(), |bench| {
            bench.iter(|| black_box(transfer::bake(&scene, &opts, &|_| {})))
        });
    }
    g.finish();
}

criterion_group!(kernels, basis, projection, bvh_build, bake);
criterion_main!(kernels);
