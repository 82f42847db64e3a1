//! Peak-memory estimate of a bake, checked against a limit (`--max-memory`) after import and
//! before the large allocations (BVH, transfer arrays, interreflection hit store, output).
//!
//! The model is a sum of per-vertex, per-triangle and per-pixel byte counts, one term per stage,
//! each an upper bound derived from the data structures that stage allocates (the comments give
//! the count). `tests/memory.rs` checks it against the peak resident set of real bakes: never
//! below it, and not wildly above.

use crate::error::{Error, Result};
use crate::transfer::{TransferKind, TransferOptions, HIT_BYTES};
use std::path::Path;

/// The sizes a bake's memory depends on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Footprint {
    /// Vertices to bake (over every placement).
    pub vertices: u64,
    /// Triangles in the scene (over every placement).
    pub triangles: u64,
    /// Bytes of the asset as read: JSON text plus every buffer.
    pub input_bytes: u64,
    /// Pixels of every environment map, summed.
    pub env_pixels: u64,
    /// Environments to project and store.
    pub environments: u64,
    /// Interreflected bakes: pixels of every base-colour texture decoded for albedo, summed, and
    /// of the largest one.
    pub texture_pixels: u64,
    pub largest_texture_pixels: u64,
}

/// Bytes of the process before any input is read (binary, allocator, thread stacks).
pub const BASE_BYTES: u64 = 16 << 20;
/// Imported scene per vertex: position + normal (24 B), the unweld map (4 B), and the f64
/// copies import reads them through (48 B).
pub const SCENE_BYTES_PER_VERTEX: u64 = 76;
/// Imported scene: 3 u32 indices per triangle.
pub const SCENE_BYTES_PER_TRIANGLE: u64 = 12;
/// The concatenated world mesh handed to the tracer: positions, normals and ray starts (36 B),
/// plus ray-start sums and counts (16 B), per vertex; 3 u32 indices per triangle.
pub const WORLD_BYTES_PER_VERTEX: u64 = 52;
/// See [`WORLD_BYTES_PER_VERTEX`].
pub const WORLD_BYTES_PER_TRIANGLE: u64 = 12;
/// BVH per triangle, at the peak of the build: the prepared triangles (48 B) and their input
/// indices, obvhs's binary tree over ≈ 1.06 pre-split boxes per triangle (one box per leaf, so
/// ≈ 2.1 nodes of 32 B) and its primitive indices, the collapse's per-node plan (≈ 10 B per
/// node once its costs are dropped), the triangle packs (≈ 46 B, shared between a node's
/// leaves) and 8-wide nodes, and the reordered triangles; measured 202 B on the saw (shadowed −
/// unshadowed peak; 228 B before the packs were shared).
pub const BVH_BYTES_PER_TRIANGLE: u64 = 256;
/// Per coefficient, channel and vertex: the f32 result array and its per-placement copy.
pub const TRANSFER_BYTES_PER_COEFFICIENT: u64 = 8;
/// Export holds the input's buffers and the new coefficient bytes (f32, padded to whole
/// VEC2/VEC4 elements) about 3.5 times over at its peak: the edited document's buffers, the
/// consolidated buffer (with `Vec` growth slack) and the assembled file. Times 2 here.
pub const OUTPUT_COPIES_X2: u64 = 7;
/// Interreflection per coefficient, channel and vertex: the previous and next bounce (f32) and
/// the running total (f64).
pub const BOUNCE_BYTES_PER_COEFFICIENT: u64 = 16;
/// Albedo textures: each decoded one is kept as linear RGB f32 (12 B per pixel); while one is
/// decoded it also exists as 8-bit RGBA, RGBA f32 and its RGBA f32 copy (4 + 16 + 16 B).
pub const TEXTURE_BYTES_PER_PIXEL: u64 = 12;
/// See [`TEXTURE_BYTES_PER_PIXEL`].
pub const TEXTURE_DECODE_BYTES_PER_PIXEL: u64 = 36;
/// Environment map: RGB f32 per pixel.
pub const ENV_BYTES_PER_PIXEL: u64 = 12;

/// One term of an [`Estimate`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Part {
    pub name: &'static str,
    pub bytes: u64,
}

/// Estimated peak bytes of a bake, by stage.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Estimate {
    pub parts: Vec<Part>,
}

impl Estimate {
    /// The sum of the parts.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.parts.iter().fold(0, |a, p| a.saturating_add(p.bytes))
    }

    /// "1.2 GiB (input 10 MiB, scene 4 MiB, …)", the biggest parts first.
    #[must_use]
    pub fn describe(&self) -> String {
        let mut parts: Vec<&Part> = self.parts.iter().filter(|p| p.bytes > 0).collect();
        parts.sort_by(|a, b| b.bytes.cmp(&a.bytes).then(a.name.cmp(b.name)));
        let list: Vec<String> = parts
            .iter()
            .map(|p| format!("{} {}", p.name, format_size(p.bytes)))
            .collect();
        format!("{} ({})", format_size(self.total()), list.join(", "))
    }
}

/// The estimated peak memory of baking a scene of footprint `fp` with `opts`.
#[must_use]
pub fn estimate(fp: &Footprint, opts: &TransferOptions) -> Estimate {
    let (v, t) = (fp.vertices, fp.triangles);
    let nc = (opts.bands as u64).saturating_mul(opts.bands as u64);
    let traced = opts.kind != TransferKind::Unshadowed;
    let interreflected = opts.kind == TransferKind::Interreflected;
    let channels = if interreflected { 3 } else { 1 };
    let mul = |a: u64, b: u64| a.saturating_mul(b);
    // Coefficients as stored: padded to whole VEC4s (the larger of the two packings).
    let stored = mul(
        nc.saturating_mul(channels).div_ceil(4).saturating_mul(16),
        v,
    );
    let mut parts = vec![
        Part {
            name: "base",
            bytes: BASE_BYTES,
        },
        Part {
            name: "input",
            bytes: fp.input_bytes,
        },
        Part {
            name: "environments",
            bytes: mul(fp.env_pixels, ENV_BYTES_PER_PIXEL),
        },
        Part {
            name: "scene",
            bytes: mul(v, SCENE_BYTES_PER_VERTEX).saturating_add(mul(t, SCENE_BYTES_PER_TRIANGLE)),
        },
        Part {
            name: "world mesh",
            bytes: mul(v, WORLD_BYTES_PER_VERTEX).saturating_add(mul(t, WORLD_BYTES_PER_TRIANGLE)),
        },
        Part {
            name: "BVH",
            bytes: if traced {
                mul(t, BVH_BYTES_PER_TRIANGLE)
            } else {
                0
            },
        },
        Part {
            name: "transfer",
            bytes: mul(mul(v, nc), mul(channels, TRANSFER_BYTES_PER_COEFFICIENT)),
        },
        Part {
            name: "output",
            bytes: mul(fp.input_bytes.saturating_add(stored), OUTPUT_COPIES_X2) / 2,
        },
    ];
    if interreflected {
        parts.push(Part {
            name: "textures",
            bytes: mul(fp.texture_pixels, TEXTURE_BYTES_PER_PIXEL).saturating_add(mul(
                fp.largest_texture_pixels,
                TEXTURE_DECODE_BYTES_PER_PIXEL,
            )),
        });
        // Worst case: every ray hits a reflecting surface and is stored.
        parts.push(Part {
            name: "hit store",
            bytes: mul(mul(v, opts.samples as u64), HIT_BYTES as u64).saturating_add(mul(v, 4)),
        });
        parts.push(Part {
            name: "bounces",
            bytes: mul(mul(v, nc), mul(channels, BOUNCE_BYTES_PER_COEFFICIENT)),
        });
    }
    Estimate { parts }
}

/// Fails with an input error naming `path` when `estimate` exceeds `limit` (no limit: `None`).
pub fn check(estimate: &Estimate, limit: Option<u64>, path: &Path) -> Result<()> {
    match limit {
        Some(limit) if estimate.total() > limit => Err(Error::invalid(
            path,
            format!(
                "baking it needs an estimated {}, above the memory limit {}; raise \
                 --max-memory, or use fewer --bands or --samples",
                estimate.describe(),
                format_size(limit)
            ),
        )),
        _ => Ok(()),
    }
}

/// Parses a byte size: a number with an optional unit K, M, G, T (powers of 1024; "KiB", "MB",
/// "GiB" and lower case are accepted alike) or none (bytes), e.g. "8G", "512MiB", "1.5g".
#[must_use]
pub fn parse_size(text: &str) -> Option<u64> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let value: f64 = num.parse().ok()?;
    let shift = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 0,
        "k" | "kb" | "kib" => 10,
        "m" | "mb" | "mib" => 20,
        "g" | "gb" | "gib" => 30,
        "t" | "tb" | "tib" => 40,
        _ => return None,
    };
    let bytes = value * (1_u64 << shift) as f64;
    (bytes.is_finite() && bytes >= 0.0 && bytes < u64::MAX as f64).then(|| bytes.round() as u64)
}

/// "1.5 GiB", "12 MiB", "900 B".
#[must_use]
pub fn format_size(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 || value >= 100.0 {
        format!("{value:.0} {}", UNITS[unit])
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}
