//! Interreflected transfer (Sloan, Kautz & Snyder 2002, §5 "interreflected transfer", eq. 9;
//! Green 2003, "Diffuse Interreflected Transfer"), spec README eq. (11)–(14).
//!
//! Bounce 0 is the shadowed transfer (eq. 8), computed from exactly the same rays as
//! [`super::bake`] with `Shadowed` (same RNG streams, directions and origins), but each ray asks
//! for its closest hit. An occluded ray whose hit can reflect light (a front face, or any face of
//! a `doubleSided` material) is stored as (triangle, u, v); every later bounce is a gather over
//! these stored hits, so no ray is traced twice:
//!
//! g^{b+1}(x) = (1/N) · Σ_{k occluded} ρ(h_k) · g^b(h_k)                             (eq. 12)
//!
//! with ρ(h) and g^b(h) interpolated barycentrically from the hit triangle's vertices. The
//! receiving vertex's own albedo is not applied (the shader multiplies by it).
//!
//! Memory: [`HIT_BYTES`] (8) bytes per stored hit, at most `samples` per vertex, plus 4 bytes per
//! vertex of offsets; the transfer arrays add (8 + 4 + 4)·channels·n² bytes per vertex.

use super::{
    sample_visibility, BounceStats, Importance, Interreflection, RayVertices, Scratch, StopReason,
    Transfer, TransferOptions, CHUNK, HIT_BYTES,
};
use crate::accel::Accel;
use crate::math::sh::Basis;
use crate::scene::albedo::SceneAlbedo;
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;
use std::time::Instant;

/// The surfaces' reflectance: `albedo[p][v]` linear RGB of vertex v of placement p (clamped to
/// [0, 1] on use) and `double_sided[p]`. Missing entries count as white and single-sided.
#[derive(Debug, Clone, Copy)]
pub struct Surfaces<'a> {
    pub albedo: &'a [Vec<[f32; 3]>],
    pub double_sided: &'a [bool],
}

impl<'a> From<&'a SceneAlbedo> for Surfaces<'a> {
    fn from(s: &'a SceneAlbedo) -> Self {
        Surfaces {
            albedo: &s.albedo,
            double_sided: &s.double_sided,
        }
    }
}

/// One stored hit: global triangle index and barycentrics of vertices 1 and 2 quantised to
/// u16 (value/65535).
#[derive(Debug, Clone, Copy)]
#[repr(C)]
pub struct StoredHit {
    tri: u32,
    u: u16,
    v: u16,
}

/// The hits of one chunk of [`CHUNK`] vertices: vertex k's hits are `hits[starts[k]..starts[k+1]]`.
struct ChunkHits {
    starts: Vec<u32>,
    hits: Box<[StoredHit]>,
}

fn quantise(x: f32) -> u16 {
    (x.clamp(0.0, 1.0) * 65535.0).round() as u16
}

/// Per-thread scratch of the tracing pass.
struct TraceScratch {
    base: Scratch,
    hits: Vec<StoredHit>,
}

/// Shared read-only state of the tracing pass.
struct Geometry<'a> {
    accel: &'a Accel,
    positions: &'a [Vec3],
    triangles: &'a [[u32; 3]],
    tri_double_sided: &'a [bool],
}

impl Geometry<'_> {
    /// True when light can leave the hit triangle toward the ray (front face, or double-sided).
    /// Front = counter-clockwise seen from the ray origin (glTF winding, already fixed for
    /// mirroring transforms by the importer).
    fn reflects(&self, tri: u32, dir: Vec3) -> bool {
        let t = tri as usize;
        if self.tri_double_sided.get(t).copied().unwrap_or(false) {
            return true;
        }
        let Some(&[a, b, c]) = self.triangles.get(t) else {
            return false;
        };
        let p = |i: u32| {
            self.positions
                .get(i as usize)
                .copied()
                .unwrap_or(Vec3::ZERO)
        };
        let ng = (p(b) - p(a)).cross(p(c) - p(a));
        ng.dot(dir) < 0.0
    }
}

/// Traces vertex `g`'s rays: writes its shadowed transfer (bit-identical to the shadowed bake:
/// the same [`sample_visibility`], with closest hits instead of any-hit queries) into `out` and
/// appends the hits that can reflect to `s.hits`. Returns rays traced.
#[allow(clippy::too_many_arguments)]
fn trace_vertex(
    geo: &Geometry,
    basis: &Basis,
    opts: &TransferOptions,
    g: u64,
    p: Vec3,
    n: Vec3,
    s: &mut TraceScratch,
    out: &mut [f32],
) -> (u64, bool) {
    // A clear vertex's rays all miss: no hits, so no bounce light either (exact shortcut).
    if opts.skip_clear
        && opts.samples > 0
        && super::adaptive::clear_transfer(geo.accel, basis, p, n, &mut s.base, out)
    {
        return (0, true);
    }
    let hits = &mut s.hits;
    let rays = sample_visibility(
        geo.accel,
        basis,
        opts,
        g,
        p,
        n,
        &mut s.base,
        out,
        |origin, dir| {
            let Some(h) = geo.accel.closest_hit(origin, dir, f32::INFINITY) else {
                return false;
            };
            if geo.reflects(h.triangle, dir) {
                hits.push(StoredHit {
                    tri: h.triangle,
                    u: quantise(h.u),
                    v: quantise(h.v),
                });
            }
            true
        },
    );
    (rays, false)
}

/// Shadowed transfer plus up to `opts.bounces` interreflection bounces (eq. 11–14) for every
/// vertex of `scene`. `surfaces` gives the albedo and `doubleSided` of each placement (`None`:
/// white and single-sided everywhere). `opts.kind` is ignored (this is always interreflected).
///
/// The result has `channels` = 3 when some albedo is not grey (R, G, B differ) and at least one
/// bounce is requested, else 1 (grey albedo ρ uses its R value). Values are coefficient-major
/// RGB triples when `channels` = 3. `progress` is called with vertices done while tracing (the
/// bounces are a small fraction of the time). Same RNG streams as [`super::bake`], so results
/// are bit-identical at any thread count, and bounce 0 equals the shadowed bake exactly.
///
/// # Panics
/// If `opts.bands` is 0 or above [`crate::math::sh::MAX_BANDS`]: call
/// [`TransferOptions::validate`] first ([`crate::bake::bake`] does).
pub fn bake_interreflected(
    scene: &Scene,
    surfaces: Option<Surfaces>,
    opts: &TransferOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Transfer {
    // The bounce pass weights every stored hit by 1/N, which is right for cosine-weighted rays.
    let opts = &TransferOptions {
        importance: Importance::Cosine,
        ..opts.clone()
    };
    let basis = Basis::new(opts.bands);
    let nc = basis.len();
    // Bounce 0's time counts from here: the ray vertices (mesh, BVH, buried rule) and the trace.
    let t0 = Instant::now();
    let RayVertices {
        positions,
        triangles,
        normals,
        starts: origins,
        accel,
        ..
    } = RayVertices::of(scene, u64::MAX, &|_| true);

    let (albedo, tri_double_sided) = surface_arrays(scene, surfaces);
    let coloured = albedo.iter().any(|a| a[0] != a[1] || a[1] != a[2]);
    let ch = if coloured && opts.bounces > 0 { 3 } else { 1 };
    let stride = nc * ch;

    // Bounce 0: trace, keep hits.
    let geo = Geometry {
        accel: &accel,
        positions: &positions,
        triangles: &triangles,
        tri_double_sided: &tri_double_sided,
    };
    let Bounce0 {
        g0,
        rays,
        clear_vertices,
        chunks,
    } = trace_bounce0(&geo, &basis, opts, &origins, &normals, progress);
    drop(accel);
    let (stored_hits, hit_bytes) = hit_memory(&chunks);

    // prev = g⁰ replicated per channel; total accumulates in f64.
    let mut prev = replicate_channels(&g0, nc, ch);
    drop(g0);
    let mut total: Vec<f64> = prev.iter().map(|&x| f64::from(x)).collect();
    let mut stats = vec![energy(&prev, stride, ch, t0.elapsed())];
    let mut stop = StopReason::MaxBounces;

    let gather = Gather {
        chunks: &chunks,
        albedo: &albedo,
        triangles: &triangles,
        stride,
        ch,
        inv_n: if opts.samples == 0 {
            0.0
        } else {
            1.0 / opts.samples as f64
        },
    };
    let mut next = vec![0.0_f32; prev.len()];
    for b in 1..=opts.bounces {
        let tb = Instant::now();
        gather.bounce(&prev, &mut next);
        for (t, &x) in total.iter_mut().zip(&next) {
            *t += f64::from(x);
        }
        let st = energy(&next, stride, ch, tb.elapsed());
        let below = st.max_added < opts.tolerance;
        stats.push(st);
        std::mem::swap(&mut prev, &mut next);
        if below && b < opts.bounces {
            stop = StopReason::Tolerance;
            break;
        }
    }

    Transfer {
        bands: opts.bands,
        channels: ch,
        coeffs: split_by_placement(scene, &total, stride),
        rays,
        clear_vertices,
        interreflection: Some(Interreflection {
            bounces: stats,
            stop,
            stored_hits,
            hit_bytes,
        }),
    }
}

/// Per-vertex albedo ρ (clamped to [0, 1], NaN → 0; white where `surfaces` has none) in the
/// order of [`world_mesh`]'s vertices, and per-triangle `doubleSided` in the order of its
/// triangles.
fn surface_arrays(scene: &Scene, surfaces: Option<Surfaces>) -> (Vec<[f32; 3]>, Vec<bool>) {
    let nv = scene.placements.iter().map(|pl| pl.positions.len()).sum();
    let nt = scene.placements.iter().map(|pl| pl.triangles.len()).sum();
    let mut albedo = Vec::with_capacity(nv);
    let mut tri_double_sided = Vec::with_capacity(nt);
    for (p, pl) in scene.placements.iter().enumerate() {
        let a = surfaces.and_then(|s| s.albedo.get(p));
        albedo.extend((0..pl.positions.len()).map(|v| {
            a.and_then(|a| a.get(v))
                .copied()
                .unwrap_or([1.0; 3])
                .map(|c| if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) })
        }));
        let ds = surfaces
            .and_then(|s| s.double_sided.get(p))
            .copied()
            .unwrap_or(false);
        tri_double_sided.extend(std::iter::repeat_n(ds, pl.triangles.len()));
    }
    (albedo, tri_double_sided)
}

/// The result of bounce 0: g⁰ (`nc` coefficients per vertex), rays traced, vertices found
/// clear, and the stored hits of each chunk of [`CHUNK`] vertices.
struct Bounce0 {
    g0: Vec<f32>,
    rays: u64,
    clear_vertices: u64,
    chunks: Vec<ChunkHits>,
}

/// Bounce 0 (eq. 8, closest hits): traces every vertex of `geo` from `origins` about
/// `normals`, in parallel over chunks of [`CHUNK`] vertices, calling `progress` per chunk.
fn trace_bounce0(
    geo: &Geometry,
    basis: &Basis,
    opts: &TransferOptions,
    origins: &[Vec3],
    normals: &[Vec3],
    progress: &(dyn Fn(usize) + Sync),
) -> Bounce0 {
    let nc = basis.len();
    let mut g0 = vec![0.0_f32; geo.positions.len() * nc];
    let traced: Vec<(u64, u64, ChunkHits)> = g0
        .par_chunks_mut(CHUNK * nc)
        .enumerate()
        .map_init(
            || TraceScratch {
                base: Scratch::new(opts.samples, nc),
                hits: Vec::with_capacity(CHUNK * opts.samples),
            },
            |s, (ci, chunk)| {
                s.hits.clear();
                let verts = chunk.len() / nc;
                let mut starts = Vec::with_capacity(verts + 1);
                let (mut rays, mut clear) = (0, 0);
                for (k, o) in chunk.chunks_exact_mut(nc).enumerate() {
                    starts.push(s.hits.len() as u32);
                    let v = ci * CHUNK + k;
                    let (r, c) =
                        trace_vertex(geo, basis, opts, v as u64, origins[v], normals[v], s, o);
                    rays += r;
                    clear += u64::from(c);
                }
                starts.push(s.hits.len() as u32);
                progress(verts);
                let hits: Box<[StoredHit]> = s.hits.as_slice().into();
                (rays, clear, ChunkHits { starts, hits })
            },
        )
        .collect();
    let rays: u64 = traced.iter().map(|(r, _, _)| r).sum();
    let clear_vertices: u64 = traced.iter().map(|(_, c, _)| c).sum();
    let chunks: Vec<ChunkHits> = traced.into_iter().map(|(_, _, c)| c).collect();
    Bounce0 {
        g0,
        rays,
        clear_vertices,
        chunks,
    }
}

/// Stored hits and the bytes they and their per-vertex offsets take.
fn hit_memory(chunks: &[ChunkHits]) -> (u64, u64) {
    let stored_hits: u64 = chunks.iter().map(|c| c.hits.len() as u64).sum();
    let hit_bytes = stored_hits * HIT_BYTES as u64
        + chunks
            .iter()
            .map(|c| 4 * c.starts.len() as u64)
            .sum::<u64>();
    (stored_hits, hit_bytes)
}

/// `g` (`nc` coefficients per vertex) with each coefficient repeated `ch` times.
fn replicate_channels(g: &[f32], nc: usize, ch: usize) -> Vec<f32> {
    let stride = nc * ch;
    let mut out = vec![0.0_f32; g.len() * ch];
    for (p, g) in out.chunks_exact_mut(stride).zip(g.chunks_exact(nc)) {
        for (i, &x) in g.iter().enumerate() {
            p[i * ch..(i + 1) * ch].fill(x);
        }
    }
    out
}

/// What every bounce after the first reads: the stored hits, ρ per vertex, the triangles, and
/// the layout (`stride` = coefficients × `ch` values per vertex) and weight 1/N of eq. 12.
struct Gather<'a> {
    chunks: &'a [ChunkHits],
    albedo: &'a [[f32; 3]],
    triangles: &'a [[u32; 3]],
    stride: usize,
    ch: usize,
    inv_n: f64,
}

impl Gather<'_> {
    /// One bounce (eq. 12): `next` = g^{b+1} of every vertex from `prev` = g^b.
    fn bounce(&self, prev: &[f32], next: &mut [f32]) {
        let stride = self.stride;
        next.par_chunks_mut(CHUNK * stride)
            .zip(self.chunks.par_iter())
            .for_each_init(
                || (vec![0.0_f64; stride], vec![0.0_f32; stride]),
                |(acc, gi), (out, hc)| {
                    for (k, o) in out.chunks_exact_mut(stride).enumerate() {
                        let (s, e) = (hc.starts[k] as usize, hc.starts[k + 1] as usize);
                        self.vertex(&hc.hits[s..e], prev, acc, gi, o);
                    }
                },
            );
    }

    /// One vertex of [`Gather::bounce`]: `o` = (1/N) Σ ρ(h)·g^b(h) over its `hits`, summed
    /// in f64 in `acc`; `gi` is scratch for g^b(h). Hits on a missing triangle or vertex are
    /// skipped.
    fn vertex(
        &self,
        hits: &[StoredHit],
        prev: &[f32],
        acc: &mut [f64],
        gi: &mut [f32],
        o: &mut [f32],
    ) {
        let (stride, ch) = (self.stride, self.ch);
        acc.fill(0.0);
        for h in hits {
            let Some(&[i0, i1, i2]) = self.triangles.get(h.tri as usize) else {
                continue;
            };
            let (i0, i1, i2) = (i0 as usize, i1 as usize, i2 as usize);
            let u = f32::from(h.u) * (1.0 / 65535.0);
            let v = f32::from(h.v) * (1.0 / 65535.0);
            let w0 = 1.0 - u - v;
            let (Some(a0), Some(a1), Some(a2)) = (
                self.albedo.get(i0),
                self.albedo.get(i1),
                self.albedo.get(i2),
            ) else {
                continue;
            };
            let rho: [f32; 3] = std::array::from_fn(|c| w0 * a0[c] + u * a1[c] + v * a2[c]);
            let (Some(p0), Some(p1), Some(p2)) = (
                prev.get(i0 * stride..(i0 + 1) * stride),
                prev.get(i1 * stride..(i1 + 1) * stride),
                prev.get(i2 * stride..(i2 + 1) * stride),
            ) else {
                continue;
            };
            for (j, g) in gi.iter_mut().enumerate() {
                *g = w0 * p0[j] + u * p1[j] + v * p2[j];
            }
            for (j, (a, g)) in acc.iter_mut().zip(gi.iter()).enumerate() {
                *a += f64::from(rho[j % ch] * g);
            }
        }
        for (x, a) in o.iter_mut().zip(acc.iter()) {
            *x = (a * self.inv_n) as f32;
        }
    }
}

/// `total` (`stride` values per vertex, all placements' vertices in order) as one f32 array
/// per placement.
fn split_by_placement(scene: &Scene, total: &[f64], stride: usize) -> Vec<Vec<f32>> {
    let mut coeffs = Vec::with_capacity(scene.placements.len());
    let mut start = 0;
    for pl in &scene.placements {
        let end = start + pl.positions.len() * stride;
        coeffs.push(total[start..end].iter().map(|&x| x as f32).collect());
        start = end;
    }
    coeffs
}

/// Radiance a transfer array adds under a unit white environment (L₀ = √(4π)): √(4π)·g₀ per
/// vertex and channel (eq. 14), mean and max.
fn energy(g: &[f32], stride: usize, ch: usize, time: std::time::Duration) -> BounceStats {
    let k = (4.0 * std::f64::consts::PI).sqrt();
    let (mut sum, mut max, mut n) = (0.0_f64, 0.0_f64, 0_u64);
    for v in g.chunks_exact(stride) {
        for &x in &v[..ch] {
            let e = k * f64::from(x);
            sum += e;
            max = max.max(e.abs());
            n += 1;
        }
    }
    BounceStats {
        mean_added: if n == 0 { 0.0 } else { sum / n as f64 },
        max_added: max,
        time,
    }
}
