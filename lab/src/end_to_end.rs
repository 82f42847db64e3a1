//! The end-to-end comparison: what a bake costs at the rays it needs to meet an error.

use crate::embree::Rate;
use crate::table::{time_bake, Row};
use shbake::error::{Error, Result};
use shbake::scene::{asset, import};
use std::fmt::Write as _;

/// The end-to-end comparison: a bake's cost is the rays it *needs*. For one mesh, the
/// rays per vertex each sampling strategy needs to reach a shaded-radiance error (from an
/// [`shbake::accuracy::sweep`] on a subset of the vertices, default environment, 3 bands), the
/// time Embree's best mode would spend on just the rays of a plain bake with that strategy (all
/// vertices × K ÷ Embree's measured rate: a lower bound for an Embree-based baker, which still
/// has to generate rays and accumulate SH), and shbake's whole bake at the K its default
/// sampler needs (BVH build, ray starts, clear-hemisphere test, tracing, accumulation).
#[derive(Debug, Clone)]
pub struct EndToEnd {
    pub mesh: String,
    pub verts: usize,
    pub target: f64,
    pub threads: usize,
    /// (strategy, rays per vertex to reach `target`, or `None` when not reached by the largest
    /// count measured, which is then the value used as a lower bound).
    pub needed: Vec<(String, Option<f64>)>,
    /// Largest count measured.
    pub max_samples: usize,
    /// Embree's best mode at `threads` (name, Mrays/s).
    pub embree_best: (String, f64),
    /// Rays per vertex shbake baked with (its default sampler's need, rounded up).
    pub shbake_k: usize,
    /// Median wall time of shbake's whole bake at `shbake_k`, seconds.
    pub shbake_seconds: f64,
}

/// Measures [`EndToEnd`] for `row` (which must have Embree figures) at `target` error.
pub fn end_to_end(
    row: &Row,
    target: f64,
    threads: usize,
    reps: usize,
    vertices: usize,
) -> Result<Option<EndToEnd>> {
    use shbake::accuracy::{samples_to_reach, sweep, Strategy, SweepOptions};
    use shbake::math::sequence::PointSet;
    use shbake::transfer::Importance;
    let Some(embree) = &row.embree else {
        return Ok(None);
    };
    let scene = import::import(&asset::read(&row.file)?, None)?;
    let env = shbake::bake::EnvInput::default_env(1024, 512);
    let sh = env.project(3)?.sh();
    let strategy = |sampler| Strategy {
        sampler,
        importance: Importance::Cosine,
    };
    let samples: Vec<usize> = (4..=14).map(|p| 1 << p).collect();
    let max_samples = *samples.last().unwrap_or(&1);
    let strategies = vec![
        strategy(PointSet::Uniform),
        strategy(PointSet::Stratified),
        strategy(shbake::transfer::DEFAULT_SAMPLER),
    ];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| Error::invalid("bench", format!("thread pool: {e}")))?;
    let report = pool.install(|| {
        sweep(
            &scene,
            &sh,
            &env.map.image,
            &SweepOptions {
                bands: 3,
                strategies: strategies.clone(),
                samples,
                reference_samples: 4 * max_samples,
                max_vertices: vertices,
                min_seconds: 0.0,
                max_repetitions: 1,
                max_bands: 0,
                ..SweepOptions::default()
            },
        )
    })?;
    let needed: Vec<(String, Option<f64>)> = strategies
        .iter()
        .map(|s| {
            let name = s.name();
            let reach = samples_to_reach(&report.records, &name, target).map(|r| r.samples);
            (name, reach)
        })
        .collect();
    // shbake bakes with its default sampler, at the count that strategy needs.
    let default_name = strategy(shbake::transfer::DEFAULT_SAMPLER).name();
    let fib = needed
        .iter()
        .find(|(name, _)| *name == default_name)
        .and_then(|(_, k)| *k)
        .map_or(max_samples, |k| k.ceil() as usize);
    let seconds = Rate::of(time_bake(&scene, fib, threads, reps, 0)?).median;
    Ok(Some(EndToEnd {
        mesh: row.mesh.clone(),
        verts: row.verts,
        target,
        threads,
        needed,
        max_samples,
        embree_best: embree.best(usize::from(threads > 1)),
        shbake_k: fib,
        shbake_seconds: seconds,
    }))
}

/// A Markdown table of [`EndToEnd`] rows: per strategy, the rays per vertex it needs and the
/// Embree ray time of a plain bake with it, against shbake's whole bake.
#[must_use]
pub fn end_to_end_table(rows: &[EndToEnd]) -> String {
    let mut s = String::new();
    s.push_str(&crate::table::markdown_head(
        "| mesh | verts | threads | error target | strategy | rays/vertex needed | Embree best Mrays/s | Embree ray time of a plain bake s | shbake rays/vertex | shbake whole bake s | Embree time ÷ shbake time |",
    ));
    for r in rows {
        for (name, k) in &r.needed {
            let (kv, shown) = match k {
                Some(k) => (*k, format!("{k:.0}")),
                None => (r.max_samples as f64, format!("> {}", r.max_samples)),
            };
            let embree_s = r.verts as f64 * kv / (r.embree_best.1 * 1e6);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {}% | {} | {} | {:.2} ({}) | {}{:.2} | {} | {:.2} | {}{:.1} |",
                r.mesh,
                r.verts,
                r.threads,
                100.0 * r.target,
                name,
                shown,
                r.embree_best.1,
                r.embree_best.0,
                if k.is_none() { "> " } else { "" },
                embree_s,
                r.shbake_k,
                r.shbake_seconds,
                if k.is_none() { "> " } else { "" },
                embree_s / r.shbake_seconds.max(1e-12),
            );
        }
    }
    s
}
