//! Criterion micro-benchmarks of `Accel`: build (full and light reinsertion, `Accel::build_for`),
//! and occlusion of one vertex's 256 bake rays (ray-stream bundles on both trees, single rays
//! through the wide BVH, the stock obvhs traversal) on a generated 100k-triangle torus knot.
//! `cargo bench --bench trace` (`SHBAKE_SIMD` picks the path).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use shbake::accel::Accel;
use shbake_lab::{torus_knot, RayBatch};
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let m = torus_knot(100_000);
    let accel = Accel::build(&m.positions, &m.triangles);
    // Zero expected rays: the light reinsertion pass of a short bake.
    let light = Accel::build_for(&m.positions, &m.triangles, 0);
    let step = (m.positions.len() / 64).max(1);
    let batches: Vec<RayBatch> = (0..64)
        .map(|i| RayBatch::generate(&accel, &m, i * step..i * step + 1, 256, 0))
        .collect();
    let rays: usize = batches.iter().map(|b| b.dirs.len()).sum();
    let mut g = c.benchmark_group("occlusion_torusknot100k_k256");
    g.throughput(Throughput::Elements(rays as u64));
    let mut out = vec![false; 256];
    g.bench_function("wide_single", |b| {
        b.iter(|| {
            for bt in &batches {
                for d in &bt.dirs {
                    black_box(accel.occluded(bt.origins[0], *d, f32::INFINITY));
                }
            }
        })
    });
    g.bench_function("bundle", |b| {
        b.iter(|| {
            for bt in &batches {
                accel.occluded_bundle(bt.origins[0], &bt.dirs, f32::INFINITY, &mut out);
                black_box(&out);
            }
        })
    });
    g.bench_function("bundle_light_tree", |b| {
        b.iter(|| {
            for bt in &batches {
                light.occluded_bundle(bt.origins[0], &bt.dirs, f32::INFINITY, &mut out);
                black_box(&out);
            }
        })
    });
    g.bench_function("obvhs_reference", |b| {
        b.iter(|| {
            for bt in &batches {
                for d in &bt.dirs {
                    black_box(accel.occluded_reference(bt.origins[0], *d, f32::INFINITY));
                }
            }
        })
    });
    g.finish();
    let small = torus_knot(10_000);
    let mut g = c.benchmark_group("build");
    g.sample_size(10);
    g.bench_function("torusknot10k", |b| {
        b.iter(|| black_box(Accel::build(&small.positions, &small.triangles)))
    });
    g.bench_function("torusknot10k_light", |b| {
        b.iter(|| black_box(Accel::build_for(&small.positions, &small.triangles, 0)))
    });
    g.finish();
}

criterion_group!(trace, benches);
criterion_main!(trace);
