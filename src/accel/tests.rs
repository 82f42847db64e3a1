//! Unit tests of the tree build, the ray binning and the pack tests.

use super::binning::*;
use super::build::*;
use super::*;
#[cfg(target_arch = "x86_64")]
use super::{lanes::PackTerms, stream512::pair16};
use obvhs::{aabb::Aabb, bvh2::node::Bvh2Node};

#[test]
fn bin_by_direction_is_a_stable_permutation_grouped_by_octant() {
    // Directions over the whole sphere plus ones without a direction (zero, NaN, ∞).
    let mut dirs: Vec<Vec3> = (0..250)
        .map(|i| {
            let (a, b) = (i as f32 * 2.399_963, (i as f32 + 0.5) / 125.0 - 1.0);
            let r = (1.0 - b * b).sqrt();
            Vec3::new(r * a.cos(), b, r * a.sin())
        })
        .collect();
    dirs.extend([
        Vec3::ZERO,
        Vec3::NAN,
        Vec3::INFINITY,
        -Vec3::Y,
        Vec3::X,
        Vec3::X,
    ]);
    let mut order = vec![0_u16; dirs.len()];
    bin_by_direction(&dirs, &mut order);
    let mut seen = vec![false; dirs.len()];
    for &k in &order {
        assert!(!seen[k as usize], "{k} listed twice");
        seen[k as usize] = true;
    }
    let octant = |d: Vec3| (d.x < 0.0, d.y < 0.0, d.z < 0.0);
    // Each octant of the real directions forms one contiguous run.
    let runs: Vec<_> = order
        .iter()
        .map(|&k| dirs[k as usize])
        .filter(|d| d.is_finite() && *d != Vec3::ZERO)
        .map(octant)
        .collect::<Vec<_>>()
        .chunk_by(|a, b| a == b)
        .map(|r| r[0])
        .collect();
    let mut distinct = runs.clone();
    distinct.sort();
    distinct.dedup();
    assert_eq!(runs.len(), distinct.len(), "an octant is split: {runs:?}");
    assert_eq!(runs.len(), 8);
    // Equal directions keep their input order (the sort is stable).
    let xs: Vec<u16> = order
        .iter()
        .copied()
        .filter(|&k| dirs[k as usize] == Vec3::X)
        .collect();
    assert_eq!(xs, [254, 255]);
    // A run of 16 consecutive rays spans far less of the sphere: on average its rays are
    // 29° from their mean direction (in the spiral's own order: 56°).
    let spread = |ids: &[u16]| {
        let ds: Vec<Vec3> = ids.iter().map(|&k| dirs[k as usize]).collect();
        let mean = ds.iter().copied().sum::<Vec3>().normalize();
        ds.iter()
            .map(|d| d.dot(mean).clamp(-1.0, 1.0).acos())
            .sum::<f32>()
            / ds.len() as f32
    };
    let real: Vec<u16> = order.iter().copied().filter(|&k| k < 250).collect();
    let mean_spread =
        |ids: &[u16]| ids.chunks(16).map(spread).sum::<f32>() / ids.chunks(16).len() as f32;
    let binned = mean_spread(&real);
    let unsorted = mean_spread(&(0..250).collect::<Vec<u16>>());
    assert!(
        binned < 0.55 && binned < 0.6 * unsorted,
        "{binned} vs {unsorted}"
    );
}

/// Triangles of mixed sizes (small ones in clusters, long slivers across them) from a fixed
/// integer hash, so that pre-splitting, leaf merging and wide nodes all take part.
fn mixed_triangles(n: u32) -> Vec<Tri> {
    let hash = |i: u32| {
        let x = i.wrapping_mul(0x9E37_79B9) ^ 0x85EB_CA6B;
        let x = (x ^ (x >> 15)).wrapping_mul(0x2C1B_3C6D);
        (x ^ (x >> 12)) as f32 / u32::MAX as f32
    };
    (0..n)
        .map(|i| {
            let r = |k: u32| hash(i * 16 + k);
            let centre = Vec3A::new(r(0), r(1), r(2)) * 10.0;
            let size = if i % 17 == 0 { 8.0 } else { 0.05 + 0.3 * r(3) };
            let e = |k: u32| Vec3A::new(r(k) - 0.5, r(k + 1) - 0.5, r(k + 2) - 0.5) * size;
            Tri {
                v0: centre,
                e1: e(4),
                e2: e(7),
            }
        })
        .collect()
}

/// Surface area (half) of a wide node's slot.
fn slot_area(n: &Node8, s: usize) -> f32 {
    let corner = |k: usize| Vec3A::new(n.b[k][s], n.b[k + 1][s], n.b[k + 2][s]);
    Aabb::new(corner(0), corner(3)).half_area()
}

/// Triangles (boxes) under BVH2 node `n`.
fn subtree_count(bnodes: &[Bvh2Node], n: usize) -> u32 {
    match bnodes[n].prim_count {
        0 => {
            let f = bnodes[n].first_index as usize;
            subtree_count(bnodes, f) + subtree_count(bnodes, f + 1)
        }
        p => p,
    }
}

/// SAH cost of the greedy collapse (the inner child of largest area opened until 8 slots;
/// a slot becomes a leaf when it has at most [`MAX_LEAF`] triangles and that is cheaper):
/// one of the trees the dynamic programme chooses among.
fn greedy_cost(bnodes: &[Bvh2Node], n: usize) -> f32 {
    let area = |k: usize| bnodes[k].aabb.half_area();
    let first = bnodes[n].first_index as usize;
    let mut kids = vec![first, first + 1];
    while kids.len() < WIDE {
        let pick = (0..kids.len())
            .filter(|&i| bnodes[kids[i]].prim_count == 0)
            .max_by(|&a, &b| area(kids[a]).total_cmp(&area(kids[b])));
        let Some(pick) = pick else { break };
        let f = bnodes[kids[pick]].first_index as usize;
        kids[pick] = f;
        kids.push(f + 1);
    }
    let slot = |k: usize| {
        let count = subtree_count(bnodes, k);
        let leaf = area(k) * PACK_COST * count.div_ceil(8) as f32;
        match bnodes[k].prim_count {
            0 if count <= MAX_LEAF => leaf.min(greedy_cost(bnodes, k)),
            0 => greedy_cost(bnodes, k),
            _ => leaf,
        }
    };
    area(n) + kids.iter().map(|&k| slot(k)).sum::<f32>()
}

#[test]
fn collapse_builds_the_planned_sah_optimum() {
    let tris = mixed_triangles(3000);
    let mut bvh = build_binary(&tris, 1e-5, true);
    let mut boxes = bvh.primitive_indices.clone();
    assert!(boxes.len() > tris.len(), "no triangle was split");
    let plan = CollapsePlan::new(&bvh.nodes);
    let planned = plan.root_cost;
    let greedy = greedy_cost(&bvh.nodes, 0);
    let root = bvh.nodes[0].aabb;
    let (nodes, packs, order) = collapse(&mut bvh, &tris);

    // The emitted tree costs what the plan says (independent walk of the wide nodes).
    let mut built = f64::from(root.half_area());
    let mut leaf_tris = 0;
    for n in &nodes {
        for s in (0..WIDE).filter(|&s| n.b[0][s] <= n.b[3][s]) {
            let a = f64::from(slot_area(n, s));
            if n.child[s] & LEAF == 0 {
                built += a;
            } else {
                let (_, count) = leaf_packs(n.count[s]);
                assert!((1..=MAX_LEAF as usize).contains(&count));
                leaf_tris += count;
                built += a * f64::from(PACK_COST * count.div_ceil(8) as f32);
            }
        }
    }
    let rel = (built - f64::from(planned)).abs() / built;
    assert!(rel < 1e-4, "built {built} planned {planned}");
    // Optimal over a set that contains the greedy collapse, and strictly better here.
    assert!(planned < greedy * 0.99, "planned {planned} greedy {greedy}");

    // Every box's triangle sits in exactly one wide leaf, and its pack lanes hold it.
    assert_eq!(leaf_tris, boxes.len());
    let mut laid_out = order.clone();
    laid_out.sort_unstable();
    boxes.sort_unstable();
    assert_eq!(laid_out, boxes);
    // Leaves share packs: fewer packs than one run per leaf, and every leaf's triangles
    // are lanes of its own run of ⌈count/8⌉ packs.
    let unshared: usize = nodes
        .iter()
        .flat_map(|n| {
            (0..WIDE)
                .filter(move |&s| n.child[s] & LEAF != 0)
                .map(move |s| n.count[s])
        })
        .map(|c| leaf_packs(c).1.div_ceil(8))
        .sum();
    assert!(
        packs.len() < unshared,
        "{} packs, {unshared} unshared",
        packs.len()
    );
    let lane = |p: &TriPack, l: usize| {
        let c = |k: usize| p.c[k][l];
        (c(0), c(1), c(2), c(3), c(4), c(5), c(6), c(7), c(8))
    };
    for n in &nodes {
        for s in (0..WIDE).filter(|&s| n.child[s] & LEAF != 0) {
            let first = (n.child[s] & !LEAF) as usize;
            let (pack, count) = leaf_packs(n.count[s]);
            for i in 0..count {
                let t = &tris[order[first + i] as usize];
                let want = (
                    t.v0.x, t.v0.y, t.v0.z, t.e1.x, t.e1.y, t.e1.z, t.e2.x, t.e2.y, t.e2.z,
                );
                let run = &packs[pack..pack + count.div_ceil(8)];
                assert!(run.iter().any(|p| (0..8).any(|l| lane(p, l) == want)));
            }
        }
    }
    // The BVH2 leaves now point at their own triangles in the new order.
    for b in bvh.nodes.iter().filter(|b| b.prim_count > 0) {
        for i in 0..b.prim_count {
            let t = &tris[order[(b.first_index + i) as usize] as usize];
            let (p1, p2) = (t.v0 + t.e1, t.v0 + t.e2);
            let (lo, hi) = (t.v0.min(p1).min(p2), t.v0.max(p1).max(p2));
            // A split box covers part of its triangle: they overlap.
            assert!(lo.cmple(b.aabb.max).all() && hi.cmpge(b.aabb.min).all());
        }
    }
}

proptest::proptest! {
    /// `share_packs` puts every triangle of every leaf in exactly one lane, within the
    /// leaf's own run of ⌈n/8⌉ packs, and never needs more packs than one run per leaf.
    #[test]
    fn shared_packs_hold_each_leaf_in_its_own_run(
        sizes in proptest::collection::vec(1_usize..=24, 1..=WIDE)
    ) {
        let (first, packs) = share_packs(&sizes);
        let unshared: usize = sizes.iter().map(|n| n.div_ceil(8)).sum();
        proptest::prop_assert!(packs.len() <= unshared);
        let mut seen = std::collections::HashSet::new();
        for (p, lanes) in packs.iter().enumerate() {
            proptest::prop_assert!(!lanes.is_empty() && lanes.len() <= 8);
            for &(leaf, k) in lanes {
                proptest::prop_assert!(k < sizes[leaf]);
                let run = first[leaf]..first[leaf] + sizes[leaf].div_ceil(8);
                proptest::prop_assert!(run.contains(&p));
                proptest::prop_assert!(seen.insert((leaf, k)));
            }
        }
        proptest::prop_assert_eq!(seen.len(), sizes.iter().sum::<usize>());
    }
}

#[test]
fn shared_packs_fill_lanes() {
    // Leaves of 5, 3, 4, 4, 7 and 1 triangles: 3 packs (5+3, 4+4, 7+1) instead of 6; a leaf
    // of 13 keeps its first 8 in its own pack, next to the one with its other 5.
    assert_eq!(share_packs(&[5, 3, 4, 4, 7, 1]).1.len(), 3);
    let (first, packs) = share_packs(&[13, 3]);
    assert_eq!(packs.len(), 2);
    assert_eq!(first, vec![0, 1]);
    assert_eq!(
        packs[1],
        vec![
            (0, 8),
            (0, 9),
            (0, 10),
            (0, 11),
            (0, 12),
            (1, 0),
            (1, 1),
            (1, 2)
        ]
    );
}

#[test]
fn collapse_is_valid_when_areas_overflow() {
    // Boxes of side ~1e20 have areas past f32::MAX; the plan must still give a valid tree
    // that answers like the reference traversal.
    let size = 1e20_f32;
    let tris = mixed_triangles(500);
    let scale = size / 20.0;
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for t in &tris {
        let k = positions.len() as u32;
        for p in [t.v0, t.v0 + t.e1, t.v0 + t.e2] {
            positions.push(Vec3::from((p - Vec3A::splat(5.0)) * scale));
        }
        triangles.push([k, k + 1, k + 2]);
    }
    let accel = Accel::build(&positions, &triangles);
    assert!(accel.is_wide(), "size {size}");
    // Every box's triangle is in exactly one wide leaf.
    let in_leaves: usize = accel
        .nodes
        .iter()
        .flat_map(|n| {
            (0..WIDE)
                .filter(|&s| n.child[s] & LEAF != 0)
                .map(|s| n.count[s])
        })
        .map(|c| leaf_packs(c).1)
        .sum();
    assert_eq!(in_leaves, accel.tris.len(), "size {size}");
    // (The triangle test itself overflows at these sizes, so rays rarely hit.)
    for (i, t) in tris.iter().enumerate().step_by(7) {
        // From the centre towards this triangle's centroid (a hit) or beside it.
        let o = Vec3::ZERO;
        let c = t.v0 + (t.e1 + t.e2) / 3.0 - Vec3A::splat(5.0);
        let d = Vec3::from(c + Vec3A::splat(if i % 2 == 0 { 0.0 } else { 0.2 })).normalize();
        let wide = accel.occluded(o, d, f32::INFINITY);
        assert_eq!(
            wide,
            accel.occluded_reference(o, d, f32::INFINITY),
            "ray {i}"
        );
    }
}

/// The 16-lane pack test of two rays equals the 8-lane test of each, lane for lane.
#[cfg(target_arch = "x86_64")]
#[test]
fn pair_pack_test_matches_the_single_ray_pack_test() {
    use std::arch::x86_64::{__m256, __m512};
    if !Simd::Avx512.is_available() {
        eprintln!("skipping: this CPU has no AVX-512F/VL");
        return;
    }
    // Packs of small and sliver triangles (one lane left empty), rays from origins among
    // them in directions all over the sphere, so hits, misses, edges and grazing all occur.
    let tris = mixed_triangles(7 * 64);
    let packs: Vec<TriPack> = tris.chunks(7).map(TriPack::new).collect();
    let (mut hits, mut tests) = (0, 0);
    for (i, p) in packs.iter().enumerate() {
        let o = tris[i * 7].v0 + Vec3A::new(0.3, -0.2, 0.25);
        // Rays aimed at points in and just outside the pack's triangles (edges included),
        // and some in directions all over the sphere.
        let dirs: Vec<Vec3> = (0..64_u32)
            .map(|r| {
                let t = &tris[i * 7 + r as usize % 7];
                let (a, b) = ((r / 7) as f32 / 4.0 - 0.5, (r % 5) as f32 / 3.0 - 0.3);
                let aimed = t.v0 + t.e1 * a.abs() + t.e2 * b - o;
                let (x, y) = (r as f32 * 2.399_963, (r as f32 + 0.5) / 32.0 - 1.0);
                let any = Vec3A::new((1.0 - y * y).sqrt() * x.cos(), y, x.sin());
                Vec3::from(if r % 4 == 3 { any } else { aimed })
            })
            .collect();
        for tmax in [f32::INFINITY, 0.3] {
            // SAFETY: AVX-512F/VL (hence AVX) checked above.
            unsafe {
                let (one, two) = (
                    PackTerms::<__m256>::new(p, o),
                    PackTerms::<__m512>::new(p, o),
                );
                for (r, r2) in (0..64).zip((0..64).rev()) {
                    let (d, d2) = (dirs[r], dirs[r2]);
                    let both = two.hits2(
                        [pair16(d.x, d2.x), pair16(d.y, d2.y), pair16(d.z, d2.z)],
                        tmax,
                    );
                    let lo = one.hits(d.to_array(), tmax);
                    assert_eq!(u32::from(both & 0xFF), lo, "pack {i} ray {r}");
                    assert_eq!(u32::from(both >> 8), one.hits(d2.to_array(), tmax));
                    hits += lo.count_ones();
                    tests += 7;
                }
            }
        }
    }
    assert!(hits > 20 && hits < tests / 2, "{hits} hits of {tests}");
}

/// The AVX-512 preparation of a bundle chunk equals the scalar reference: the same
/// permutation as [`bin_by_direction`] and, in that order, the same directions,
/// reciprocals (bit for bit) and octants as [`GroupRays::fill`], and nothing written past
/// the chunk; for every chunk length from 0 to [`BIN_CHUNK`] (the masked tails) and rays
/// with zero, tiny, signed-zero, NaN and infinite components.
#[cfg(target_arch = "x86_64")]
#[test]
fn prepare_matches_bin_by_direction_and_fill() {
    if !Simd::Avx512.is_available() {
        eprintln!("skipping: this CPU has no AVX-512F/VL");
        return;
    }
    let mut dirs: Vec<Vec3> = (0..BIN_CHUNK - 12)
        .map(|i| {
            let (a, b) = (i as f32 * 2.399_963, (i as f32 + 0.5) / 122.0 - 1.0);
            let r = (1.0 - b * b).sqrt();
            Vec3::new(r * a.cos(), b, r * a.sin()) * (0.5 + (i % 7) as f32)
        })
        .collect();
    let odd = [
        Vec3::ZERO,
        Vec3::NAN,
        Vec3::INFINITY,
        Vec3::new(-0.0, 1.0, 0.0),
        Vec3::new(1e-30, -1e-25, 1.0),
        Vec3::new(-1e-20, 0.0, -0.0),
        Vec3::new(f32::NEG_INFINITY, 0.0, 1.0),
        Vec3::new(0.3, f32::NAN, -0.2),
        Vec3::X,
        -Vec3::Y,
        Vec3::new(f32::MAX, f32::MAX, 1.0),
        Vec3::new(f32::MIN_POSITIVE, -f32::MIN_POSITIVE, 0.0),
    ];
    // Spread the odd rays through the chunk so every 16-lane block sees some.
    for (k, d) in odd.into_iter().enumerate() {
        dirs.insert(k * 21, d);
    }
    assert_eq!(dirs.len(), BIN_CHUNK);
    let mut want = GroupRays::new();
    for n in 0..=BIN_CHUNK {
        let dirs = &dirs[BIN_CHUNK - n..];
        // Sentinels past the chunk show that the masked tails write nothing there.
        let mut rays = GroupRays {
            d: [[f32::from_bits(0x7fc0_dead); BIN_CHUNK + GROUP]; 3],
            inv: [[f32::from_bits(0x7fc0_beef); BIN_CHUNK + GROUP]; 3],
            octant: [0xa5; BIN_CHUNK],
        };
        let mut order = [0xffff_u16; BIN_CHUNK];
        // SAFETY: AVX-512F was checked above.
        unsafe { rays.prepare_avx512(dirs, &mut order) };
        let untouched = |i: usize| {
            (0..3).all(|c| {
                rays.d[c][i].to_bits() == 0x7fc0_dead && rays.inv[c][i].to_bits() == 0x7fc0_beef
            }) && rays.octant[i] == 0xa5
                && order[i] == 0xffff
        };
        let written = (n..BIN_CHUNK).find(|&i| !untouched(i));
        assert_eq!(written, None, "wrote past the chunk of {n} rays");
        let padding = (BIN_CHUNK..BIN_CHUNK + GROUP).find(|&i| {
            (0..3).any(|c| {
                rays.d[c][i].to_bits() != 0x7fc0_dead || rays.inv[c][i].to_bits() != 0x7fc0_beef
            })
        });
        assert_eq!(padding, None, "wrote into the windows' padding");
        let mut expect = vec![0_u16; n];
        bin_by_direction(dirs, &mut expect);
        assert_eq!(&order[..n], &expect[..], "order, n = {n}");
        want.fill(dirs, &expect);
        for i in 0..n {
            for c in 0..3 {
                assert_eq!(
                    rays.d[c][i].to_bits(),
                    want.d[c][i].to_bits(),
                    "d n = {n} i = {i}"
                );
                assert_eq!(
                    rays.inv[c][i].to_bits(),
                    want.inv[c][i].to_bits(),
                    "inv n = {n} i = {i} {:?}",
                    dirs[expect[i] as usize]
                );
            }
            assert_eq!(rays.octant[i], want.octant[i], "octant n = {n} i = {i}");
        }
    }
}
