//! Sharded bakes: split one bake's vertices over N machines and merge the partial results into
//! exactly the bytes a single-machine bake writes.
//!
//! Shard K of N (`--shard K/N`, 0 ≤ K < N) computes the vertices whose global index g (vertices
//! of earlier placements first, as in [`transfer::bake`]) satisfies g mod N = K. Interleaving
//! rather than contiguous ranges spreads expensive regions (heavily occluded, many vertices in
//! one placement) evenly over the shards. Each vertex's rays come from the stream
//! `Rng::for_element(seed, g)`, and its ray start depends only on the whole scene, so a shard's
//! values are bit-identical to the full bake's for its vertices ([`transfer::bake_vertices`]).
//!
//! Only unshadowed and shadowed transfer can be sharded: interreflection couples vertices (each
//! bounce gathers the previous bounce of every vertex its rays hit), so it is refused with a
//! [`Error::Usage`].
//!
//! A partial result (`.shpart`) is a little-endian binary file:
//!
//! | bytes | field |
//! |---|---|
//! | 8 | magic `SHBKPART` |
//! | 4 | version (2; version 1 had no sampler and importance bytes) |
//! | 8 | scene digest (FNV-1a 64 of every placement's positions, normals and triangles) |
//! | 1 | kind (0 unshadowed, 1 shadowed) |
//! | 4 | bands |
//! | 8 | samples |
//! | 8 | seed |
//! | 1 + 1 | sampler (0 uniform, 1 stratified, 2 fibonacci, 3 sobol), importance (0 cosine, 1 uniform) |
//! | 4 + 4 | shard k, shard count n |
//! | 4 | placements P, then P × 8: vertices of each placement |
//! | 8 | rays traced |
//! | 8 | value count V, then V × 4: f32 values, n² per selected vertex in ascending g |

use crate::bake::{self, BakeOptions, BakeReport, EnvInput};
use crate::error::{Error, Result};
use crate::fsutil::write_bytes_atomically;
use crate::math::sequence::PointSet;
use crate::scene::{self, Scene};
use crate::transfer::{self, Importance, Transfer, TransferKind, TransferOptions};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// File magic of a partial result.
pub const MAGIC: &[u8; 8] = b"SHBKPART";
/// Format version of a partial result.
pub const VERSION: u32 = 2;

/// One shard of a bake: the vertices g with g mod `n` = `k`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

impl Shard {
    /// Parses `K/N` with 0 ≤ K < N (`--shard`); a [`Error::Usage`] otherwise.
    pub fn parse(text: &str) -> Result<Shard> {
        let bad = || Error::Usage(format!("--shard expects K/N with 0 <= K < N, got {text:?}"));
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || k >= n || u32::try_from(n).is_err() {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }

    /// Whether global vertex `g` belongs to this shard.
    #[must_use]
    pub fn contains(self, g: u64) -> bool {
        g % self.n as u64 == self.k as u64
    }

    /// How many of `total` vertices belong to this shard.
    #[must_use]
    pub fn count(self, total: u64) -> u64 {
        let (k, n) = (self.k as u64, self.n as u64);
        if total > k {
            (total - k).div_ceil(n)
        } else {
            0
        }
    }
}

/// The partial result of one shard.
#[derive(Debug, Clone, PartialEq)]
pub struct Partial {
    /// [`scene_digest`] of the imported scene.
    pub digest: u64,
    pub kind: TransferKind,
    pub bands: usize,
    pub samples: usize,
    pub seed: u64,
    /// The rays' point set and hemisphere warp: they change every value, so merge refuses
    /// shards that disagree on them.
    pub sampler: PointSet,
    pub importance: Importance,
    pub shard: Shard,
    /// Vertices of each placement of the scene.
    pub placement_vertices: Vec<u64>,
    /// Occlusion rays this shard traced.
    pub rays: u64,
    /// n² f32 per vertex of the shard, in ascending global index.
    pub values: Vec<f32>,
}

/// FNV-1a 64 over every placement's positions, normals and triangles (bit patterns), so partial
/// results of a different asset, scene index or import are recognised. Not cryptographic.
#[must_use]
pub fn scene_digest(scene: &Scene) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325_u64;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    eat(&(scene.placements.len() as u64).to_le_bytes());
    for pl in &scene.placements {
        eat(&(pl.positions.len() as u64).to_le_bytes());
        for p in &pl.positions {
            for c in p.to_array() {
                eat(&c.to_bits().to_le_bytes());
            }
        }
        eat(&(pl.normals.len() as u64).to_le_bytes());
        for n in &pl.normals {
            for c in n.to_array() {
                eat(&c.to_bits().to_le_bytes());
            }
        }
        eat(&(pl.triangles.len() as u64).to_le_bytes());
        for t in &pl.triangles {
            for i in t {
                eat(&i.to_le_bytes());
            }
        }
    }
    h
}

/// [`BakeOptions::validate`], and no automatic choice: `--samples auto` and `--bands auto`
/// decide from every vertex at once, which a shard does not see.
fn refuse_automatic(opts: &BakeOptions) -> Result<()> {
    opts.validate()?;
    if opts.auto.samples.is_some() || opts.auto.max_bands.is_some() {
        return Err(Error::Usage(
            "--samples auto and --bands auto cannot be sharded or merged".into(),
        ));
    }
    Ok(())
}

fn refuse_interreflected(kind: TransferKind) -> Result<()> {
    if kind == TransferKind::Interreflected {
        return Err(Error::Usage(
            "--shard supports unshadowed and shadowed transfer only: interreflection couples \
             every vertex to every other (each bounce gathers the previous bounce of all \
             vertices), so it cannot be split by vertex"
                .into(),
        ));
    }
    Ok(())
}

/// Computes shard `shard` of the transfer of `scene`. `progress` as in [`transfer::bake`].
pub fn bake_partial_scene(
    scene: &Scene,
    opts: &TransferOptions,
    shard: Shard,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Partial> {
    refuse_interreflected(opts.kind)?;
    let t = transfer::bake_vertices(scene, opts, &|g| shard.contains(g), progress);
    let nc = t.bands * t.bands;
    let mut values = Vec::new();
    let mut g = 0_u64;
    for pl in &t.coeffs {
        for v in pl.chunks_exact(nc) {
            if shard.contains(g) {
                values.extend_from_slice(v);
            }
            g += 1;
        }
    }
    Ok(Partial {
        digest: scene_digest(scene),
        kind: opts.kind,
        bands: opts.bands,
        samples: opts.samples,
        seed: opts.seed,
        sampler: opts.sampler,
        importance: opts.importance,
        shard,
        placement_vertices: scene
            .placements
            .iter()
            .map(|p| p.positions.len() as u64)
            .collect(),
        rays: t.rays,
        values,
    })
}

/// Reads and imports `input` and computes shard `shard` of its transfer
/// (`shbake bake IN --shard K/N -o part.shpart`). `progress(done, total)` as in [`bake::bake`].
pub fn bake_partial(
    input: &Path,
    opts: &BakeOptions,
    shard: Shard,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Partial> {
    refuse_automatic(opts)?;
    refuse_interreflected(opts.transfer.kind)?;
    let asset = scene::asset::read_within(input, opts.root.as_deref())?;
    let scene = scene::import::import(&asset, opts.scene)?;
    bake::check_something_to_bake(&asset, &scene, opts.scene)?;
    // A shard still builds the whole scene's BVH and result array.
    bake::check_memory(&asset, &scene, &[], opts)?;
    let total: usize = scene.placements.iter().map(|p| p.positions.len()).sum();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let report = |n: usize| {
        let d = done.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n;
        progress(d, total);
    };
    bake_partial_scene(&scene, &opts.transfer, shard, &report)
}

/// Combines the partial results of every shard 0..N (in any order) into the transfer a full
/// bake computes, bit for bit. Errors ([`Error::Usage`]) when they disagree on scene, options
/// or shard count, when a shard is missing or repeated, or when value counts are wrong.
pub fn merge(partials: &[Partial]) -> Result<Transfer> {
    let Some(first) = partials.first() else {
        return Err(Error::Usage(
            "merge needs at least one partial result".into(),
        ));
    };
    let n = first.shard.n;
    let mut seen = vec![false; n];
    for p in partials {
        let what = if p.digest != first.digest || p.placement_vertices != first.placement_vertices {
            Some("a different scene")
        } else if p.kind != first.kind
            || p.bands != first.bands
            || p.samples != first.samples
            || p.seed != first.seed
        {
            Some("different transfer options")
        } else if p.sampler != first.sampler || p.importance != first.importance {
            Some("a different sampler")
        } else if p.shard.n != n {
            Some("a different shard count")
        } else {
            None
        };
        if let Some(what) = what {
            return Err(Error::Usage(format!(
                "shard {}/{} was baked for {what} than shard {}/{}",
                p.shard.k, p.shard.n, first.shard.k, first.shard.n
            )));
        }
        let slot = seen.get_mut(p.shard.k).ok_or_else(|| {
            Error::Usage(format!("shard {}/{} is out of range", p.shard.k, p.shard.n))
        })?;
        if *slot {
            return Err(Error::Usage(format!(
                "shard {}/{n} is given more than once",
                p.shard.k
            )));
        }
        *slot = true;
    }
    let missing: Vec<String> = (0..n)
        .filter(|&k| !seen[k])
        .map(|k| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(Error::Usage(format!(
            "missing shard(s) {}",
            missing.join(", ")
        )));
    }
    refuse_interreflected(first.kind)?;
    let nc = first.bands * first.bands;
    let total: u64 = first.placement_vertices.iter().sum();
    let mut sorted: Vec<&Partial> = partials.iter().collect();
    sorted.sort_by_key(|p| p.shard.k);
    for p in &sorted {
        let want = p.shard.count(total).checked_mul(nc as u64);
        if want != Some(p.values.len() as u64) {
            return Err(Error::Usage(format!(
                "shard {}/{n} holds {} values, expected {} vertices × {nc}",
                p.shard.k,
                p.values.len(),
                p.shard.count(total)
            )));
        }
    }
    // Vertex g is the (g / n)-th vertex of shard g mod n.
    let mut coeffs = Vec::with_capacity(first.placement_vertices.len());
    let mut g = 0_u64;
    for &count in &first.placement_vertices {
        let mut out = Vec::with_capacity(usize::try_from(count).unwrap_or(0) * nc);
        for _ in 0..count {
            let p = sorted[(g % n as u64) as usize];
            let at = (g / n as u64) as usize * nc;
            out.extend_from_slice(&p.values[at..at + nc]);
            g += 1;
        }
        coeffs.push(out);
    }
    Ok(Transfer {
        bands: first.bands,
        channels: 1,
        coeffs,
        rays: partials.iter().map(|p| p.rays).sum(),
        // Not carried by the partial format; a merged bake reports no clear-vertex count.
        clear_vertices: 0,
        interreflection: None,
    })
}

/// [`merge`], after checking that the partial results were baked from `scene` with `opts`.
pub fn merge_for(scene: &Scene, opts: &TransferOptions, partials: &[Partial]) -> Result<Transfer> {
    refuse_interreflected(opts.kind)?;
    let digest = scene_digest(scene);
    for p in partials {
        if p.digest != digest {
            return Err(Error::Usage(format!(
                "shard {}/{} was baked from a different asset or scene",
                p.shard.k, p.shard.n
            )));
        }
        if p.sampler != opts.sampler || p.importance != opts.importance {
            return Err(Error::Usage(format!(
                "shard {}/{} was baked with --sampler {} --importance {}; merge asks for \
                 --sampler {} --importance {} (pass the shards' options to merge)",
                p.shard.k,
                p.shard.n,
                p.sampler.name(),
                p.importance.name(),
                opts.sampler.name(),
                opts.importance.name()
            )));
        }
        if p.kind != opts.kind
            || p.bands != opts.bands
            || p.samples != opts.samples
            || p.seed != opts.seed
        {
            return Err(Error::Usage(format!(
                "shard {}/{} was baked with {} transfer, {} bands, {} samples, seed {}; merge \
                 asks for {}, {}, {}, {}",
                p.shard.k,
                p.shard.n,
                p.kind.name(),
                p.bands,
                p.samples,
                p.seed,
                opts.kind.name(),
                opts.bands,
                opts.samples,
                opts.seed
            )));
        }
    }
    merge(partials)
}

/// Reads `input` and the partial results `parts`, merges them and writes `output` exactly like
/// [`bake::bake`] with the same options (`shbake merge IN part… -o OUT`).
pub fn merge_bake(
    input: &Path,
    parts: &[PathBuf],
    output: &Path,
    environments: &[EnvInput],
    opts: &BakeOptions,
) -> Result<BakeReport> {
    refuse_automatic(opts)?;
    let t0 = Instant::now();
    let environments = &bake::take_lights(environments, &opts.lights)?;
    let asset = scene::asset::read_within(input, opts.root.as_deref())?;
    let scene = scene::import::import(&asset, opts.scene)?;
    bake::check_something_to_bake(&asset, &scene, opts.scene)?;
    // Merging traces no rays: no BVH.
    let merge_opts = BakeOptions {
        transfer: TransferOptions {
            kind: TransferKind::Unshadowed,
            ..opts.transfer.clone()
        },
        ..opts.clone()
    };
    let memory = bake::check_memory(&asset, &scene, environments, &merge_opts)?;
    let partials: Vec<Partial> = parts.iter().map(|p| read(p)).collect::<Result<_>>()?;
    let import_time = t0.elapsed();
    let t1 = Instant::now();
    let transfer = merge_for(&scene, &opts.transfer, &partials)?;
    let transfer_time = t1.elapsed();
    let lights = bake::bake_lights(&scene, environments, opts);
    let finished = bake::finish(
        &asset,
        &scene,
        &transfer,
        &lights,
        environments,
        opts,
        output,
    )?;
    let vertices: usize = scene.placements.iter().map(|p| p.positions.len()).sum();
    let choices = bake::Choices::fixed(opts, vertices as u64, &transfer);
    Ok(BakeReport {
        placements: scene.placements.len(),
        vertices: scene.placements.iter().map(|p| p.positions.len()).sum(),
        triangles: scene.placements.iter().map(|p| p.triangles.len()).sum(),
        skipped: scene.skipped,
        rays: transfer.rays,
        light_rays: finished.light_rays,
        interreflection: None,
        channels: transfer.channels,
        import_time,
        transfer_time,
        project_time: finished.project_time,
        lights_time: finished.lights_time,
        write_time: finished.write_time,
        write: finished.write,
        memory,
        quantization: finished.quantization,
        choices,
        lights: finished.lights,
    })
}

impl Partial {
    /// The file bytes (format in the module docs).
    #[must_use]
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b =
            Vec::with_capacity(80 + 8 * self.placement_vertices.len() + 4 * self.values.len());
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&self.digest.to_le_bytes());
        b.push(match self.kind {
            TransferKind::Unshadowed => 0,
            TransferKind::Shadowed => 1,
            TransferKind::Interreflected => 2,
        });
        b.extend_from_slice(&(self.bands as u32).to_le_bytes());
        b.extend_from_slice(&(self.samples as u64).to_le_bytes());
        b.extend_from_slice(&self.seed.to_le_bytes());
        b.push(match self.sampler {
            PointSet::Uniform => 0,
            PointSet::Stratified => 1,
            PointSet::Fibonacci => 2,
            PointSet::Sobol => 3,
        });
        b.push(match self.importance {
            Importance::Cosine => 0,
            Importance::Uniform => 1,
        });
        b.extend_from_slice(&(self.shard.k as u32).to_le_bytes());
        b.extend_from_slice(&(self.shard.n as u32).to_le_bytes());
        b.extend_from_slice(&(self.placement_vertices.len() as u32).to_le_bytes());
        for v in &self.placement_vertices {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&self.rays.to_le_bytes());
        b.extend_from_slice(&(self.values.len() as u64).to_le_bytes());
        for v in &self.values {
            b.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        b
    }

    /// Parses file bytes; errors name `path`.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Partial> {
        let mut r = Reader { bytes, at: 0, path };
        if r.take(8)? != MAGIC {
            return Err(Error::invalid(
                path,
                "not a shbake partial result (bad magic)",
            ));
        }
        let version = r.u32()?;
        if version != VERSION {
            return Err(Error::unsupported(
                path,
                format!("partial result version {version}, this shbake reads {VERSION}"),
            ));
        }
        let digest = r.u64()?;
        let kind = match r.take(1)?[0] {
            0 => TransferKind::Unshadowed,
            1 => TransferKind::Shadowed,
            k => return Err(Error::invalid(path, format!("unknown transfer kind {k}"))),
        };
        let bands = r.u32()? as usize;
        if bands == 0 || bands > crate::math::sh::MAX_BANDS {
            return Err(Error::invalid(path, format!("bands {bands} out of range")));
        }
        let samples = usize::try_from(r.u64()?)
            .map_err(|_| Error::invalid(path, "sample count too large"))?;
        let seed = r.u64()?;
        let sampler = match r.take(1)?[0] {
            0 => PointSet::Uniform,
            1 => PointSet::Stratified,
            2 => PointSet::Fibonacci,
            3 => PointSet::Sobol,
            k => return Err(Error::invalid(path, format!("unknown sampler {k}"))),
        };
        let importance = match r.take(1)?[0] {
            0 => Importance::Cosine,
            1 => Importance::Uniform,
            k => return Err(Error::invalid(path, format!("unknown importance {k}"))),
        };
        let k = r.u32()? as usize;
        let n = r.u32()? as usize;
        if n == 0 || k >= n {
            return Err(Error::invalid(path, format!("bad shard {k}/{n}")));
        }
        let placements = r.u32()? as usize;
        if placements > r.remaining() / 8 {
            return Err(Error::invalid(path, "truncated placement table"));
        }
        let placement_vertices = (0..placements)
            .map(|_| r.u64())
            .collect::<Result<Vec<_>>>()?;
        let rays = r.u64()?;
        let count = r.u64()?;
        if count.checked_mul(4) != Some(r.remaining() as u64) {
            return Err(Error::invalid(
                path,
                format!("{count} values declared, {} bytes follow", r.remaining()),
            ));
        }
        let values = r
            .take(r.remaining())?
            .chunks_exact(4)
            .map(|c| f32::from_bits(u32::from_le_bytes([c[0], c[1], c[2], c[3]])))
            .collect();
        Ok(Partial {
            digest,
            kind,
            bands,
            samples,
            seed,
            sampler,
            importance,
            shard: Shard { k, n },
            placement_vertices,
            rays,
            values,
        })
    }
}

/// Writes `partial` to `path` atomically.
pub fn write(path: &Path, partial: &Partial) -> Result<()> {
    write_bytes_atomically(path, &partial.to_bytes())
}

/// Reads a partial result written by [`write`].
pub fn read(path: &Path) -> Result<Partial> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    Partial::from_bytes(path, &bytes)
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    path: &'a Path,
}

impl<'a> Reader<'a> {
    fn remaining(&self) -> usize {
        self.bytes.len() - self.at
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let s = self
            .bytes
            .get(self.at..self.at.saturating_add(n))
            .ok_or_else(|| Error::invalid(self.path, "truncated partial result"))?;
        self.at += n;
        Ok(s)
    }

    fn u32(&mut self) -> Result<u32> {
        let s = self.take(4)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }

    fn u64(&mut self) -> Result<u64> {
        let mut a = [0_u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
}
