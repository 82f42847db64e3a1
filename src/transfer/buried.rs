//! Vertices buried in other geometry, and the visible point their transfer is taken from.
//!
//! CAD and architectural models put vertices on or inside other parts: the bottom corners of a
//! box sunk into a floor slab, the base of a wall overlapping a floor, a bolt through a plate, a
//! character's eye set into its head. Every ray from such a vertex starts inside a solid and
//! hits its inner side, so the vertex's transfer is ≈ 0, and Gouraud interpolation spreads that
//! dark into the visible part of each triangle using it. The rule below runs inside
//! [`super::RayVertices::of`], so every ray-traced estimate (shadowed, adaptive, interreflected,
//! disc light, ground truth) starts such a vertex's rays at the same moved point.
//!
//! Let p be a vertex, s its ray start ([`super::ray_starts`]), n its unit normal, and for each
//! triangle T using it (not seen edge-on from n, as in [`super::ray_starts`]) c_T its centroid.
//! Every point x below is traced from [`Accel::offset_origin`]`(x, n)`, as the bake's rays are.
//!
//! 1. **Crossed.** The segment from s to c_T runs along the vertex's own surface, so it meets
//!    another surface only where other geometry pierces T. A vertex none of whose segments
//!    meets anything keeps its start: on an ordinary closed mesh that is every vertex. The
//!    segments are found in two passes. A surface that cuts a segment cuts T along a curve
//!    that leaves T through an edge (unless it closes inside T, the cut of a pin, whose
//!    outside s is on, or a sheet ends inside T), so every edge of the mesh is traced once,
//!    between its endpoints lifted as above, and only the corners of triangles with a crossed
//!    edge trace their segments.
//! 2. **Inside.** The first surface the segment s → c_T meets is met from behind: its shading
//!    normal (the barycentric mix of the hit triangle's vertex normals, its winding's normal
//!    where they cancel) points along the segment. A ray that leaves a closed solid meets its
//!    surface from behind, one that enters it from the front; shading normals rather than
//!    winding decide, as some assets' winding disagrees with their normals. The hit's distance
//!    t₁ (a fraction of the segment) is where T leaves that solid.
//! 3. **Buried.** The ray along n meets no front face, and more than half of [`PROBES`]
//!    cosine-distributed probe rays from s (the fixed Fibonacci lattice of [`FibonacciCosine`])
//!    are blocked, both within [`REACH`] × the scene's largest bounding-box side. Step 2 says
//!    that s lies inside a solid; this asks that the solid also hides most of what the vertex
//!    would receive (the probes are distributed like the transfer's own weight) and that its
//!    main direction does not look out onto the front of a surface, so a vertex whose face
//!    merely dips under the edge of another part keeps its start. The reach: a part sunk into
//!    another lies within the thickness of the solid it pierces (a plate, a floor slab), while a
//!    vertex enclosed by a large single-sided shell (a car's interior seen through the back of
//!    its body) is properly in shadow; 1/4 of the extent spans a floor slab under a room-sized
//!    model (`tests/buried.rs`, `corpus_buried_vertices`, counts the corpus at 1/64, 1/16, 1/4
//!    and 1 of the extent: docs/stability.md).
//!
//! **Where the transfer comes from.** For a vertex that is inside (2) along some T and buried
//! (3), the candidate on each such T is the first q_k = p + (k/[`STEPS`])·(c_T − p) with
//! k/[`STEPS`] > t₁ (k ≤ [`STEPS`]; at the latest c_T itself) from which c_T is reached without
//! meeting a surface: the nearest sampled point of T beyond the surface through which T leaves
//! the solid. The candidate nearest p (ties in triangle order) becomes the vertex's ray start,
//! with the vertex's normal, if fewer of its probes are blocked than of the start's: a move
//! never darkens a vertex (as far as the probes see), and one whose nearest visible point lies
//! in a closed pocket (inside another part, a sealed gap) keeps its start. Its transfer is
//! then that of the nearest sampled point of its own triangles outside the solid. A vertex
//! whose triangles all lie inside (a bottom face wholly in the slab) has no crossed segment
//! and keeps its start and its ≈ 0.
//!
//! Cost: about 1.5 short segments per triangle for step 1, then a closest hit per crossed
//! segment, and a closest hit and a bundle of [`PROBES`] any-hit rays per inside vertex, and
//! a few any-hit rays per candidate. docs/stability.md has what that costs against the bake.
//!
//! Vertices that are not moved keep their start, so their bytes do not change; every test
//! depends only on the geometry and the vertex, so results are the same at any thread count.

use super::{unit_normal, EDGE_ON_COS};
use crate::accel::Accel;
use crate::math::sampling::{frame, to_world, FibonacciCosine};
use crate::scene::Scene;
use glam::{DVec2, DVec3, Vec3};
use rayon::prelude::*;

/// Probe rays per buried test. 16 cosine-weighted directions resolve the "more than half"
/// decision to ±1/16 of the hemisphere's weight, which is enough: the decision is far from the
/// threshold on the cases it exists for (inside a solid every probe is blocked). With 32,
/// BrainStem's bake changed 2403 vertices instead of 2169, the extra ones by less than 0.05 in
/// band 0, for 0.5 % more instructions.
pub const PROBES: usize = 16;

/// Probe reach relative to the scene's largest bounding-box side (see the module docs).
pub const REACH: f32 = 1.0 / 4.0;

/// Candidate points per triangle, evenly spaced from the vertex to the centroid.
pub const STEPS: u32 = 8;

/// What the rule found among a scene's vertices ([`census`]); each count contains the next.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Census {
    /// Vertices with a usable normal and a finite ray start.
    pub vertices: u64,
    /// Vertices with a segment to one of their centroids that meets another surface (step 1).
    pub crossed: u64,
    /// Crossed vertices whose segment first meets a surface from behind (step 2).
    pub inside: u64,
    /// Inside vertices that are buried (step 3).
    pub buried: u64,
    /// Buried vertices given a new ray start.
    pub moved: u64,
}

/// The tests of one scene: its BVH, its mesh and the probe lattice.
struct Probe<'a> {
    accel: &'a Accel,
    positions: &'a [Vec3],
    normals: &'a [Vec3],
    triangles: &'a [[u32; 3]],
    /// Probe length in world units.
    reach: f32,
    /// The probe directions about the pole +Z: the unshifted [`FibonacciCosine`] lattice.
    lattice: Vec<DVec3>,
}

/// A triangle through which a vertex's segment leaves a solid (step 2).
#[derive(Debug, Clone, Copy)]
struct Exit {
    /// The triangle's centroid.
    centroid: Vec3,
    /// Where the segment from the ray start to the centroid first meets a surface, as a
    /// fraction of its length.
    t: f32,
}

impl<'a> Probe<'a> {
    fn new(
        accel: &'a Accel,
        positions: &'a [Vec3],
        normals: &'a [Vec3],
        triangles: &'a [[u32; 3]],
        reach_rel: f32,
    ) -> Self {
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for t in triangles {
            for &i in t {
                if let Some(&p) = positions.get(i as usize).filter(|p| p.is_finite()) {
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
        }
        let extent = (hi - lo).max_element();
        let reach = if extent.is_finite() {
            extent * reach_rel
        } else {
            0.0
        };
        Probe {
            accel,
            positions,
            normals,
            triangles,
            reach,
            lattice: {
                let mut local = Vec::with_capacity(PROBES);
                FibonacciCosine::new(PROBES).directions(DVec2::ZERO, |d| local.push(d));
                local
            },
        }
    }

    /// The shading normal of a hit: the barycentric mix of the triangle's vertex normals, or its
    /// winding normal where they cancel.
    fn hit_normal(&self, triangle: u32, u: f32, v: f32) -> Vec3 {
        let Some(t) = self.triangles.get(triangle as usize) else {
            return Vec3::ZERO;
        };
        let nrm = |k: usize| {
            self.normals
                .get(t[k] as usize)
                .copied()
                .unwrap_or(Vec3::ZERO)
        };
        let mixed = nrm(0) * (1.0 - u - v) + nrm(1) * u + nrm(2) * v;
        if mixed.length_squared() > 1e-12 && mixed.is_finite() {
            return mixed;
        }
        let pos = |k: usize| {
            self.positions
                .get(t[k] as usize)
                .copied()
                .unwrap_or(Vec3::ZERO)
        };
        (pos(1) - pos(0)).cross(pos(2) - pos(0))
    }

    /// True when the closest hit from `origin` along `d` within the reach is a front face.
    fn front_hit(&self, origin: Vec3, d: Vec3) -> bool {
        self.accel
            .closest_hit(origin, d, self.reach)
            .is_some_and(|hit| self.hit_normal(hit.triangle, hit.u, hit.v).dot(d) <= 0.0)
    }

    /// True when the segment between the traced points of `a` and `b` (normal `n`) meets a
    /// surface (step 1). A segment of length 0 meets nothing.
    fn crossed(&self, a: Vec3, b: Vec3, n: Vec3) -> bool {
        let (oa, ob) = (
            self.accel.offset_origin(a, n),
            self.accel.offset_origin(b, n),
        );
        self.accel.occluded(oa, ob - oa, 1.0)
    }

    /// Steps 1 and 2 for the segment from start `s` to centroid `c` (normal `n`): where it
    /// first meets a surface (a fraction of its length), and whether it meets it from behind;
    /// `None` when it meets nothing.
    fn first_hit(&self, s: Vec3, c: Vec3, n: Vec3) -> Option<(f32, bool)> {
        let (os, oc) = (
            self.accel.offset_origin(s, n),
            self.accel.offset_origin(c, n),
        );
        let d = oc - os;
        let hit = self.accel.closest_hit(os, d, 1.0)?;
        Some((
            hit.t,
            self.hit_normal(hit.triangle, hit.u, hit.v).dot(d) > 0.0,
        ))
    }

    /// Step 3 for the ray start `s` (unit normal `n`): `Some(blocked probes)` when `s` is
    /// buried (the ray along `n` meets no front face within the reach, and more than half of
    /// the probes are blocked), else `None`. `dirs` and `blocked` are scratch.
    fn buried(
        &self,
        s: Vec3,
        n: DVec3,
        dirs: &mut Vec<Vec3>,
        blocked: &mut Vec<bool>,
    ) -> Option<usize> {
        if !s.is_finite() || self.reach <= 0.0 || self.accel.is_empty() {
            return None;
        }
        // The normal first, one closest hit: a point whose most weighted direction meets the
        // front of a surface is not buried. (It may meet nothing: inside a slab a ray along it
        // can run far.)
        let origin = self.accel.offset_origin(s, n.as_vec3());
        if self.front_hit(origin, n.as_vec3()) {
            return None;
        }
        Some(self.blocked(s, n, dirs, blocked)).filter(|&k| k > PROBES / 2)
    }

    /// The probe directions of the hemisphere of unit `n`, into `dirs`.
    fn directions(&self, n: DVec3, dirs: &mut Vec<Vec3>) {
        let (t, b, n) = frame(n);
        dirs.clear();
        dirs.extend(
            self.lattice
                .iter()
                .map(|&local| to_world(local, t, b, n).as_vec3()),
        );
    }

    /// How many of the probes from `q` (hemisphere of unit `n`) meet a surface within the
    /// reach: one bundle of any-hit rays. `dirs` and `blocked` are scratch.
    fn blocked(&self, q: Vec3, n: DVec3, dirs: &mut Vec<Vec3>, blocked: &mut Vec<bool>) -> usize {
        let origin = self.accel.offset_origin(q, n.as_vec3());
        self.directions(n, dirs);
        blocked.clear();
        blocked.resize(dirs.len(), false);
        self.accel
            .occluded_bundle(origin, dirs, self.reach, blocked);
        blocked.iter().filter(|&&x| x).count()
    }

    /// True when fewer than `limit` of the probes from `q` (hemisphere of unit `n`) meet a
    /// surface within the reach: [`Probe::blocked`] < `limit`. The probes are traced one by
    /// one and stop as soon as the answer is known, so an open point (the lattice starts at the
    /// pole) is settled after a ray or two. `dirs` is scratch.
    fn fewer_blocked(&self, q: Vec3, n: DVec3, limit: usize, dirs: &mut Vec<Vec3>) -> bool {
        let origin = self.accel.offset_origin(q, n.as_vec3());
        self.directions(n, dirs);
        let (mut blocked, mut open) = (0, 0);
        for d in dirs.iter() {
            if self.accel.occluded(origin, *d, self.reach) {
                blocked += 1;
                if blocked >= limit {
                    return false;
                }
            } else {
                open += 1;
                if open > PROBES - limit {
                    return true;
                }
            }
        }
        blocked < limit
    }

    /// The new ray start of vertex `v` (normal `n`, `limit` probes blocked at its start) that
    /// leaves a solid through `exits` (module docs), or `None`. `dirs` is scratch.
    fn visible_start(
        &self,
        v: usize,
        n: DVec3,
        limit: usize,
        exits: &[Exit],
        dirs: &mut Vec<Vec3>,
    ) -> Option<Vec3> {
        let p = self.positions[v];
        // Each triangle's first candidate beyond its exit that reaches the centroid.
        let candidates = exits.iter().filter_map(|e| {
            let c = e.centroid;
            (1..=STEPS)
                .filter(|&k| k as f32 / STEPS as f32 > e.t)
                .map(|k| {
                    if k == STEPS {
                        c
                    } else {
                        p + (k as f32 / STEPS as f32) * (c - p)
                    }
                })
                .filter(|q| q.is_finite())
                .find(|&q| !self.crossed(q, c, n.as_vec3()))
                .map(|q| ((q - p).length_squared(), q))
        });
        // The nearest (equal distances: the first triangle), if it is more open than the start.
        let (_, q) = candidates.reduce(|best, c| if c.0 < best.0 { c } else { best })?;
        self.fewer_blocked(q, n, limit, dirs).then_some(q)
    }
}

/// The triangles using each vertex, in triangle order, for the triangles with every index
/// below `vertices` that satisfy `keep`: `(offsets, list)` with vertex v's in
/// `list[offsets[v]..offsets[v + 1]]`.
fn adjacency(
    vertices: usize,
    triangles: &[[u32; 3]],
    keep: &(dyn Fn(&[u32; 3]) -> bool + Sync),
) -> (Vec<usize>, Vec<u32>) {
    let kept: Vec<bool> = triangles
        .par_iter()
        .map(|t| t.iter().all(|&i| (i as usize) < vertices) && keep(t))
        .collect();
    let mut offsets = vec![0_usize; vertices + 1];
    for (t, _) in triangles.iter().zip(&kept).filter(|(_, &k)| k) {
        for &i in t {
            offsets[i as usize + 1] += 1;
        }
    }
    for v in 0..vertices {
        offsets[v + 1] += offsets[v];
    }
    let mut fill = offsets.clone();
    let mut list = vec![0_u32; offsets[vertices]];
    for (ti, t) in triangles.iter().enumerate().filter(|&(ti, _)| kept[ti]) {
        for &i in t {
            list[fill[i as usize]] = ti as u32;
            fill[i as usize] += 1;
        }
    }
    (offsets, list)
}

/// Moves the ray start of every vertex whose global index satisfies `select` and that the rule
/// finds buried to the nearest visible point of its own triangles (module docs); other starts
/// are left as they are. `starts` are [`super::ray_starts`] of `positions`, `normals`,
/// `triangles`, `accel` is built over them, and the probes reach `reach_rel` × the scene's
/// largest bounding-box side. Returns what it found.
pub(crate) fn relocate(
    accel: &Accel,
    positions: &[Vec3],
    normals: &[Vec3],
    triangles: &[[u32; 3]],
    starts: &mut [Vec3],
    select: &(dyn Fn(u64) -> bool + Sync),
    reach_rel: f32,
) -> Census {
    let nv = starts.len().min(positions.len());
    let probe = Probe::new(accel, positions, normals, triangles, reach_rel);
    let normal = |v: usize| {
        let usable = v < nv && select(v as u64) && starts[v].is_finite();
        usable
            .then(|| normals.get(v).and_then(|&n| unit_normal(n)))
            .flatten()
    };
    let vertices = (0..nv).filter(|&v| normal(v).is_some()).count() as u64;

    // Step 1, first pass: every edge of a triangle with a usable corner, traced once between
    // its lifted endpoints; the triangles with a crossed edge are `touched`. Tracing edges
    // rather than corners halves the segments of a closed mesh.
    let starts_ro: &[Vec3] = starts;
    let face = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|i| positions.get(i as usize).copied());
        let (a, b, c) = (a?, b?, c?);
        let centroid = (a + b + c) / 3.0;
        let face = (b - a).cross(c - a).normalize_or_zero();
        (centroid.is_finite() && face != Vec3::ZERO).then_some((centroid, face))
    };
    let wanted =
        |t: &[u32; 3]| face(t).is_some() && t.iter().any(|&v| normal(v as usize).is_some());
    let (offsets, list) = adjacency(nv, triangles, &wanted);
    let lifted = |v: u32| {
        let p = positions[v as usize];
        normals
            .get(v as usize)
            .and_then(|&n| unit_normal(n))
            .map(|n| accel.offset_origin(p, n.as_vec3()))
    };
    let mut touched: Vec<u32> = (0..nv)
        .into_par_iter()
        .map_init(Vec::new, |others: &mut Vec<u32>, a| {
            let around = &list[offsets[a]..offsets[a + 1]];
            others.clear();
            others.extend(
                around
                    .iter()
                    .flat_map(|&ti| triangles[ti as usize])
                    .filter(|&b| b as usize > a),
            );
            others.sort_unstable();
            others.dedup();
            let mut out = Vec::new();
            let oa = lifted(a as u32);
            for &b in others.iter() {
                // An endpoint without a usable normal cannot be lifted: its triangles are traced.
                let crossed = match (oa, lifted(b)) {
                    (Some(oa), Some(ob)) => accel.occluded(oa, ob - oa, 1.0),
                    _ => true,
                };
                if crossed {
                    out.extend(
                        around
                            .iter()
                            .copied()
                            .filter(|&ti| triangles[ti as usize].contains(&b)),
                    );
                }
            }
            out
        })
        .flatten_iter()
        .collect();
    touched.sort_unstable();
    touched.dedup();
    // Second pass, with step 2: the (vertex, triangle) pairs of touched triangles whose segment
    // is crossed, with where and whether from behind.
    let mut pairs: Vec<(u32, u32, f32, bool)> = touched
        .par_iter()
        .flat_map_iter(|&ti| {
            let t = triangles[ti as usize];
            let mut crossed = [None; 3];
            if let Some((centroid, face)) = face(&t) {
                for (out, &v) in crossed.iter_mut().zip(&t) {
                    let Some(n) = normal(v as usize).map(|n| n.as_vec3()) else {
                        continue;
                    };
                    if face.dot(n).abs() > EDGE_ON_COS {
                        *out = probe
                            .first_hit(starts_ro[v as usize], centroid, n)
                            .map(|(t, back)| (v, ti, t, back));
                    }
                }
            }
            crossed.into_iter().flatten()
        })
        .collect();
    pairs.sort_unstable_by_key(|&(v, ti, _, _)| (v, ti));
    let groups: Vec<&[(u32, u32, f32, bool)]> = pairs.chunk_by(|x, y| x.0 == y.0).collect();

    // Step 3, and the new start, for each crossed vertex.
    let scratch = || (Vec::with_capacity(PROBES), Vec::with_capacity(PROBES));
    // Per crossed vertex: (vertex, inside, buried, new start).
    let found: Vec<(u32, bool, bool, Option<Vec3>)> = groups
        .par_iter()
        .map_init(scratch, |(dirs, blocked), group| {
            let v = group[0].0 as usize;
            let (Some(n), s) = (normal(v), starts_ro[v]) else {
                return (v as u32, false, false, None);
            };
            let exits: Vec<Exit> = group
                .iter()
                .filter(|&&(_, _, _, back)| back)
                .map(|&(_, ti, t, _)| {
                    let [a, b, c] = triangles[ti as usize].map(|i| positions[i as usize]);
                    Exit {
                        centroid: (a + b + c) / 3.0,
                        t,
                    }
                })
                .collect();
            if exits.is_empty() {
                return (v as u32, false, false, None);
            }
            let Some(limit) = probe.buried(s, n, dirs, blocked) else {
                return (v as u32, true, false, None);
            };
            let q = probe.visible_start(v, n, limit, &exits, dirs);
            (v as u32, true, true, q)
        })
        .collect();
    let mut census = Census {
        vertices,
        crossed: groups.len() as u64,
        inside: found.iter().filter(|f| f.1).count() as u64,
        buried: found.iter().filter(|f| f.2).count() as u64,
        moved: 0,
    };
    for (v, _, _, q) in found {
        if let Some(q) = q {
            starts[v as usize] = q;
            census.moved += 1;
        }
    }
    census
}

/// What the rule finds among the vertices of `scene` with probes reaching `reach_rel` × the
/// scene's largest bounding-box side (the bake uses [`REACH`]): the measurement behind the
/// table in docs/stability.md. Builds the scene's ray vertices, as a bake does, and traces no
/// transfer rays.
#[must_use]
pub fn census(scene: &Scene, reach_rel: f32) -> Census {
    super::RayVertices::with_reach(scene, u64::MAX, &|_| true, reach_rel).buried
}
