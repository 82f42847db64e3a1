//! `bake --report FILE.json`: everything a bake chose and measured, as JSON that is
//! stable for diffs — fields in fixed struct order, no paths beyond the input's file name, no
//! timestamps, and timings only under `"timing"` when asked for (`--report-timing`). The same
//! input, options and seed give the same bytes at any thread count.

use crate::bake::{BakeOptions, BakeReport};
use crate::error::{Error, Result};
use serde::Serialize;
use std::path::Path;

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// shbake's version.
    pub shbake: String,
    /// The input's file name (no folders, so reports of the same asset compare equal).
    pub input: String,
    /// "unshadowed", "shadowed" or "interreflected".
    pub transfer: String,
    /// `--engine`: "three", "babylon", "bevy", "godot", "gltfast" or "any".
    pub engine: String,
    /// "texcoord" or "custom".
    pub packing: String,
    /// `--tolerance`: relative RMS error of the shaded radiance.
    pub tolerance: f64,
    pub seed: u64,
    pub placements: u64,
    pub vertices: u64,
    pub triangles: u64,
    pub bands: Bands,
    pub samples: Samples,
    /// Occlusion rays traced.
    pub rays: u64,
    /// Bytes appended to the asset's buffer (coefficients, de-indexed attributes, padding).
    pub bytes_added: u64,
    /// Length of the output's consolidated buffer.
    pub buffer_bytes: u64,
    /// Meshes copied because several nodes placed them with different transfers.
    pub duplicated_meshes: u64,
    /// `--quantize`: the storage chosen and every measured candidate's error.
    pub quantization: Quantization,
    /// Estimated peak memory of the bake in bytes (`--max-memory` is checked against it).
    pub memory_estimate: u64,
    /// Nodes sharing another node's baked mesh (instancing; same transfer).
    pub shared_meshes: u64,
    /// Coefficient bytes the shared meshes did not add.
    pub instancing_bytes_saved: u64,
    /// Largest relative RMS shaded-radiance difference a shared mesh costs (0: bit-identical).
    pub instancing_max_error: f64,
    /// `EXT_mesh_gpu_instancing` nodes and their instance groups (absent without any).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub instance_groups: Vec<InstanceGroupsReport>,
    /// Lights taken out of the environments (absent without any).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lights: Option<LightsReport>,
    /// Warnings of the writer, each naming its mesh/primitive.
    pub warnings: Vec<String>,
    /// Wall times in seconds (`--report-timing` only; absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
}

/// `--lights`: what was taken out of each environment and how it is rendered.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LightsReport {
    /// "light" or "baked".
    pub mode: String,
    /// Baked mode: rays per vertex and light, and rays traced for the lights.
    pub samples: usize,
    pub rays: u64,
    /// Per environment, its lights as written in the extension.
    pub environments: Vec<Vec<crate::extension::Light>>,
}

/// One `EXT_mesh_gpu_instancing` node of the report ([`crate::export::InstanceGroups`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InstanceGroupsReport {
    pub node: u64,
    pub instances: u64,
    /// Groups of instances that share one baked mesh.
    pub groups: u64,
    /// The child nodes that hold the groups after the first.
    pub nodes_added: Vec<u64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Quantization {
    /// "f32", "u16" or "u8".
    pub storage: String,
    /// The tolerance `auto` chose against.
    pub tolerance: f64,
    pub candidates: Vec<QuantizationCandidate>,
}

/// One storage `--quantize` measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QuantizationCandidate {
    pub storage: String,
    pub bytes_per_vertex: usize,
    /// Relative RMS error of the shaded radiance, worst over the environments.
    pub error: f64,
}

/// Band count of the asset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bands {
    /// "fixed" or "auto".
    pub mode: String,
    /// Bands stored.
    pub bands: usize,
    /// Bands baked (the reference of the candidates' errors).
    pub max_bands: usize,
    /// `--bands auto`: the chosen candidate's error (0 for fixed).
    pub error: f64,
    /// `--bands auto`: every candidate's truncation error of the shaded result.
    pub candidates: Vec<BandCandidate>,
    /// `--bands auto`: the error the choice was held to (its share of the tolerance).
    pub tolerance: f64,
    /// False when no band count below `max_bands` met `tolerance`: the stored bands are the
    /// most allowed, not a result measured to be within the tolerance of more bands.
    pub converged: bool,
    /// Automatic choices: the error of each band count against the lighting itself (absent
    /// when not measured; [`crate::bake::truth_check`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth: Option<TruthReport>,
}

/// The error against the ground truth of [`crate::bake::truth_check`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TruthReport {
    /// Vertices measured and the truth's own relative noise (taken out of each error).
    pub vertices: usize,
    pub noise: f64,
    pub candidates: Vec<BandCandidate>,
}

/// One candidate band count of `--bands auto`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BandCandidate {
    pub bands: usize,
    /// Relative RMS error of the shaded result against `max_bands`, worst environment.
    pub error: f64,
}

/// Rays per vertex.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Samples {
    /// "fixed", "auto" or "none" (unshadowed).
    pub mode: String,
    /// `--samples N`, or `--min-samples` / `--max-samples` / replicas of `--samples auto`.
    pub requested: Option<usize>,
    pub min_samples: Option<usize>,
    pub max_samples: Option<usize>,
    pub replicas: Option<usize>,
    /// Vertices whose hemisphere was clear: exact unshadowed transfer, no rays.
    pub clear_vertices: u64,
    /// `--samples auto`: vertices that stopped at `max_samples` above the tolerance.
    pub unconverged_vertices: u64,
    /// `--samples auto`: the standard error the vertices were held to (share of the tolerance).
    pub tolerance: Option<f64>,
    pub min: u64,
    pub median: u64,
    pub mean: f64,
    pub max: u64,
    /// Vertices per power-of-two bucket: `up_to` b counts b/2 < rays ≤ b (0: no rays).
    pub histogram: Vec<Bucket>,
}

/// One histogram bucket.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bucket {
    pub up_to: u64,
    pub vertices: u64,
}

/// Wall times of the stages, seconds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Timing {
    pub import: f64,
    pub transfer: f64,
    pub project: f64,
    /// Baked lights' transfer.
    pub lights: f64,
    pub write: f64,
}

impl Report {
    /// The report of a bake of `input` with `opts` that returned `r`; timings when `timing`.
    #[must_use]
    pub fn new(input: &Path, opts: &BakeOptions, r: &BakeReport, timing: bool) -> Self {
        let c = &r.choices;
        let unshadowed = opts.transfer.kind == crate::transfer::TransferKind::Unshadowed;
        let auto = opts.auto.samples.filter(|_| c.samples_auto);
        let s = &c.samples;
        Report {
            shbake: env!("CARGO_PKG_VERSION").into(),
            input: input
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            transfer: opts.transfer.kind.name().into(),
            engine: opts.engine.name().into(),
            packing: opts.packing.name().into(),
            tolerance: opts.tolerance,
            seed: opts.transfer.seed,
            placements: r.placements as u64,
            vertices: r.vertices as u64,
            triangles: r.triangles as u64,
            bands: Bands {
                mode: if c.bands.auto { "auto" } else { "fixed" }.into(),
                bands: c.bands.bands,
                max_bands: c.bands.max_bands,
                error: c
                    .bands
                    .candidates
                    .iter()
                    .find(|(n, _)| *n == c.bands.bands)
                    .map_or(0.0, |(_, e)| *e),
                candidates: c
                    .bands
                    .candidates
                    .iter()
                    .map(|&(bands, error)| BandCandidate { bands, error })
                    .collect(),
                tolerance: c.bands.tolerance,
                converged: c.bands.converged(),
                truth: c.bands.truth.as_ref().map(|t| TruthReport {
                    vertices: t.first().map_or(0, |(_, e)| e.vertices),
                    noise: t.first().map_or(0.0, |(_, e)| e.noise),
                    candidates: t
                        .iter()
                        .map(|(bands, e)| BandCandidate {
                            bands: *bands,
                            error: e.corrected(),
                        })
                        .collect(),
                }),
            },
            samples: Samples {
                mode: if unshadowed {
                    "none"
                } else if auto.is_some() {
                    "auto"
                } else {
                    "fixed"
                }
                .into(),
                requested: (!unshadowed && auto.is_none()).then_some(opts.transfer.samples),
                min_samples: auto.map(|a| a.min_samples),
                max_samples: auto.map(|a| a.max_samples),
                replicas: auto.map(|a| a.replicas),
                clear_vertices: c.clear_vertices,
                unconverged_vertices: c.unconverged_vertices,
                tolerance: auto.map(|_| crate::bake::Budget::of(opts).samples),
                min: s.min,
                median: s.median,
                mean: s.mean,
                max: s.max,
                histogram: s
                    .histogram
                    .iter()
                    .map(|&(up_to, vertices)| Bucket { up_to, vertices })
                    .collect(),
            },
            rays: r.rays,
            bytes_added: r.write.bytes_added,
            buffer_bytes: r.write.buffer_bytes,
            duplicated_meshes: r.write.duplicated_meshes as u64,
            quantization: Quantization {
                storage: r.quantization.chosen.name().into(),
                tolerance: r.quantization.tolerance,
                candidates: r
                    .quantization
                    .candidates
                    .iter()
                    .map(|c| QuantizationCandidate {
                        storage: c.storage.name().into(),
                        bytes_per_vertex: c.bytes_per_vertex,
                        error: c.error,
                    })
                    .collect(),
            },
            memory_estimate: r.memory.total(),
            shared_meshes: r.write.shared_meshes as u64,
            instancing_bytes_saved: r.write.bytes_saved,
            instancing_max_error: r.write.shared.iter().map(|s| s.error).fold(0.0, f64::max),
            instance_groups: r
                .write
                .instance_groups
                .iter()
                .map(|g| InstanceGroupsReport {
                    node: g.node as u64,
                    instances: g.instances as u64,
                    groups: g.groups as u64,
                    nodes_added: g.nodes_added.iter().map(|&n| n as u64).collect(),
                })
                .collect(),
            lights: r.lights.iter().any(|l| !l.is_empty()).then(|| {
                let mut environments = r.lights.clone();
                let mut nodes = r.write.light_nodes.iter();
                for l in environments.first_mut().into_iter().flatten() {
                    if l.mode == crate::extension::LightsMode::Light {
                        l.node = nodes.next().copied();
                    }
                }
                LightsReport {
                    mode: crate::extension::Named::name(opts.lights.mode).into(),
                    samples: opts.lights.samples,
                    rays: r.light_rays,
                    environments,
                }
            }),
            warnings: r.write.warnings.clone(),
            timing: timing.then_some(Timing {
                import: r.import_time.as_secs_f64(),
                transfer: r.transfer_time.as_secs_f64(),
                project: r.project_time.as_secs_f64(),
                lights: r.lights_time.as_secs_f64(),
                write: r.write_time.as_secs_f64(),
            }),
        }
    }

    /// Pretty JSON with a trailing newline.
    pub fn to_json(&self) -> Result<String> {
        let mut text =
            serde_json::to_string_pretty(self).map_err(|e| Error::Internal(e.to_string()))?;
        text.push('\n');
        Ok(text)
    }

    /// Writes the report to `path` atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::fsutil::write_bytes_atomically(path, self.to_json()?.as_bytes())
    }
}
