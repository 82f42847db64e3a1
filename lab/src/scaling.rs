//! Scaling: the whole shadowed bake's time per vertex·sample against mesh size, K and threads.

use crate::embree::Rate;
use crate::table::time_bake;
use shbake::chart::Sweep;
use shbake::error::Result;
use std::fmt::Write as _;

/// One measurement of the scaling table: a whole shadowed bake of `mesh` at `k` samples on
/// `threads` threads.
#[derive(Debug, Clone)]
pub struct ScalingRow {
    pub mesh: String,
    pub verts: usize,
    pub triangles: usize,
    pub k: usize,
    pub threads: usize,
    /// Median wall time (s).
    pub seconds: f64,
}

impl ScalingRow {
    /// Nanoseconds per vertex·sample.
    #[must_use]
    pub fn ns_per_vs(&self) -> f64 {
        self.seconds * 1e9 / (self.verts as f64 * self.k as f64).max(1.0)
    }
}

/// Whole-bake time of `scene` at each `k` of `ks` and each thread count of `threads` (median of
/// `reps` rounds).
pub fn scaling(
    name: &str,
    scene: &shbake::scene::Scene,
    ks: &[usize],
    threads: &[usize],
    reps: usize,
) -> Result<Vec<ScalingRow>> {
    let verts = scene.placements.iter().map(|p| p.positions.len()).sum();
    let triangles = scene.placements.iter().map(|p| p.triangles.len()).sum();
    let mut rows = Vec::new();
    for &k in ks {
        // The thread counts take turns, one bake each per round (as the ray table's rounds), so
        // a slow minute does not land on one side of a speed-up.
        let mut secs = vec![Vec::new(); threads.len()];
        for _ in 0..reps.max(1) {
            for (s, &t) in secs.iter_mut().zip(threads) {
                s.extend(time_bake(scene, k, t, 1, 0)?);
            }
        }
        for (s, &t) in secs.into_iter().zip(threads) {
            rows.push(ScalingRow {
                mesh: name.to_string(),
                verts,
                triangles,
                k,
                threads: t,
                seconds: Rate::of(s).median,
            });
        }
    }
    Ok(rows)
}

/// A Markdown table of scaling measurements: time, ns per vertex·sample (flat = linear in
/// vertices and samples) and the speed-up over 1 thread of the same mesh and K.
#[must_use]
pub fn scaling_table(rows: &[ScalingRow]) -> String {
    let mut s = String::new();
    s.push_str(&crate::table::markdown_head(
        "| mesh | tris | verts | K | threads | bake s | ns / vertex·sample | speed-up vs 1T |",
    ));
    for r in rows {
        let one = rows
            .iter()
            .find(|o| o.mesh == r.mesh && o.k == r.k && o.threads == 1)
            .map_or(f64::NAN, |o| o.seconds / r.seconds.max(1e-12));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.3} | {:.1} | {:.2} |",
            r.mesh,
            r.triangles,
            r.verts,
            r.k,
            r.threads,
            r.seconds,
            r.ns_per_vs(),
            one
        );
    }
    s
}

/// The sweeps of the scaling chart. Samples: every mesh measured at more than one K, per
/// thread count. Vertices: the K that every mesh was measured at, across meshes, per thread
/// count (when there are several meshes).
#[must_use]
pub fn scaling_sweeps(rows: &[ScalingRow]) -> Vec<Sweep> {
    let mut meshes: Vec<&str> = Vec::new();
    let mut threads: Vec<usize> = Vec::new();
    for r in rows {
        if !meshes.contains(&r.mesh.as_str()) {
            meshes.push(&r.mesh);
        }
        if !threads.contains(&r.threads) {
            threads.push(r.threads);
        }
    }
    threads.sort_unstable();
    // (vertices × K, seconds) of the rows `keep` selects, by increasing work.
    let points = |keep: &dyn Fn(&ScalingRow) -> bool| {
        let mut pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| keep(r))
            .map(|r| (r.verts as f64 * r.k as f64, r.seconds))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        pts
    };
    let ks_of = |m: &str| {
        let mut ks: Vec<usize> = rows.iter().filter(|r| r.mesh == m).map(|r| r.k).collect();
        ks.sort_unstable();
        ks.dedup();
        ks
    };
    // The K every mesh was measured at (the vertex sweep's), when there are several meshes.
    let common = ks_of(meshes.first().copied().unwrap_or_default())
        .into_iter()
        .find(|&k| meshes.iter().all(|m| ks_of(m).contains(&k)))
        .filter(|_| meshes.len() > 1);
    let mut out = Vec::new();
    for &t in &threads {
        let th = if t == 1 { "thread" } else { "threads" };
        for &m in &meshes {
            let ks = ks_of(m);
            if ks.len() > 1 {
                let pts = points(&|r| r.mesh == m && r.threads == t);
                let (k0, k1) = (ks[0], ks[ks.len() - 1]);
                out.push(Sweep {
                    label: format!("{m}, K = {k0}…{k1}, {t} {th}"),
                    threads: t,
                    across_meshes: false,
                    points: pts,
                });
            }
        }
        if let Some(k) = common {
            let pts = points(&|r| r.k == k && r.threads == t);
            let (v0, v1) = (
                pts.first().map_or(0.0, |p| p.0),
                pts.last().map_or(0.0, |p| p.0),
            );
            out.push(Sweep {
                label: format!(
                    "K = {k}, {:.0}k → {:.0}k vertices, {t} {th}",
                    v0 / k as f64 / 1e3,
                    v1 / k as f64 / 1e3
                ),
                threads: t,
                across_meshes: true,
                points: pts,
            });
        }
    }
    out
}
