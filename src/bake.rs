//! The bake recipe: the stages of shbake as one function, data in → data out, I/O only at the ends.
//!
//! read asset → import scene → transfer (BVH + sampling) ─┐
//! environment maps → project to SH ──────────────────────┴→ export (edit JSON, write atomically)

use crate::env::{self, EnvMap};
use crate::error::Result;
use crate::export::{self, Baked, WriteSummary};
use crate::extension::{self, Environment};
use crate::pack::Packing;
use crate::scene::{self, Skipped};
use crate::transfer::{self, TransferOptions};
use std::path::Path;
use std::time::{Duration, Instant};

/// A lighting environment to project and store in the extension.
#[derive(Debug, Clone)]
pub struct EnvInput {
    /// Name stored in the extension (file stem or "default").
    pub name: String,
    /// Source file name (no directories) or "default".
    pub source: String,
    /// The map.
    pub map: EnvMap,
    /// Rotation about +Y before projection, degrees, counter-clockwise seen from above.
    pub rotate_y_deg: f64,
}

impl EnvInput {
    /// The embedded default environment at `width`×`height`.
    #[must_use]
    pub fn default_env(width: usize, height: usize) -> Self {
        EnvInput {
            name: "default".into(),
            source: "default".into(),
            map: env::default::default_env(width, height),
            rotate_y_deg: 0.0,
        }
    }

    /// Projects the map onto `bands` bands as an extension environment object.
    #[must_use]
    pub fn project(&self, bands: usize) -> Environment {
        let sh = env::project::project(&self.map, bands, self.rotate_y_deg);
        // Rotation about +Y by a: q = (0, sin(a/2), 0, cos(a/2)).
        let half = self.rotate_y_deg.to_radians() * 0.5;
        Environment {
            name: self.name.clone(),
            source: self.source.clone(),
            basis: extension::BASIS.into(),
            bands,
            coefficients: sh.coeffs,
            rotation: [0.0, half.sin(), 0.0, half.cos()],
        }
    }
}

/// Options of one bake.
#[derive(Debug, Clone)]
pub struct BakeOptions {
    pub transfer: TransferOptions,
    pub packing: Packing,
    /// glTF scene index; the asset's default scene when `None`.
    pub scene: Option<usize>,
}

/// What a bake did and measured.
#[derive(Debug, Clone)]
pub struct BakeReport {
    /// Triangle primitive placements baked.
    pub placements: usize,
    pub vertices: usize,
    pub triangles: usize,
    /// Non-triangle primitives passed through untouched.
    pub skipped: Vec<Skipped>,
    pub rays: u64,
    /// Per-bounce statistics of an interreflected bake.
    pub interreflection: Option<transfer::Interreflection>,
    /// 1, or 3 when the transfer is RGB (coloured interreflection).
    pub channels: usize,
    /// Time spent reading + importing, tracing transfer, projecting environments, writing.
    pub import_time: Duration,
    pub transfer_time: Duration,
    pub project_time: Duration,
    pub write_time: Duration,
    pub write: WriteSummary,
}

/// Bakes `input` into `output`. `progress(done, total)` is called from any thread as vertices
/// finish.
pub fn bake(
    input: &Path,
    output: &Path,
    environments: &[EnvInput],
    opts: &BakeOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BakeReport> {
    let t0 = Instant::now();
    let asset = scene::asset::read(input)?;
    let scene = scene::import::import(&asset, opts.scene)?;
    let import_time = t0.elapsed();

    let total: usize = scene.placements.iter().map(|p| p.positions.len()).sum();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let t1 = Instant::now();
    let report_progress = |n: usize| {
        let d = done.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n;
        progress(d, total);
    };
    let transfer = match opts.transfer.kind {
        // Bounced light carries the albedo of the surfaces it bounced from (spec eq. 11–14).
        transfer::TransferKind::Interreflected => {
            let albedo = scene::albedo::scene_albedo(&asset, &scene)?;
            transfer::bake_interreflected(
                &scene,
                Some((&albedo).into()),
                &opts.transfer,
                &report_progress,
            )
        }
        _ => transfer::bake(&scene, &opts.transfer, &report_progress),
    };
    let transfer_time = t1.elapsed();

    let t2 = Instant::now();
    let envs: Vec<Environment> = environments
        .iter()
        .map(|e| e.project(opts.transfer.bands))
        .collect();
    let project_time = t2.elapsed();

    let t3 = Instant::now();
    let baked = Baked {
        placements: &scene.placements,
        transfer: &transfer,
        kind: opts.transfer.kind.name(),
        samples: match opts.transfer.kind {
            transfer::TransferKind::Unshadowed => 0,
            _ => opts.transfer.samples,
        },
        environments: envs,
        default_environment: 0,
        packing: opts.packing,
    };
    let write = export::write(&asset, &baked, output)?;
    Ok(BakeReport {
        placements: scene.placements.len(),
        vertices: total,
        triangles: scene.placements.iter().map(|p| p.triangles.len()).sum(),
        skipped: scene.skipped,
        rays: transfer.rays,
        interreflection: transfer.interreflection.clone(),
        channels: transfer.channels,
        import_time,
        transfer_time,
        project_time,
        write_time: t3.elapsed(),
        write,
    })
}
