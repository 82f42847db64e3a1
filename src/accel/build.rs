//! Building the trees: obvhs' BVH2 over pre-split, padded triangle boxes ([`build_binary`]) and
//! its SAH-optimal collapse into the 8-wide BVH the traversals use ([`collapse`]), with the
//! leaves' triangles packed 8 to a block ([`share_packs`]).

use super::{
    leaf_count, Node8, Tri, TriPack, COUNT_BITS, LEAF, LIGHT_REINSERTION, MAX_LEAF, PACK_COST,
    STACK,
};
use glam::Vec3A;
use obvhs::bvh2::{node::Bvh2Node, reinsertion::ReinsertionOptimizer, Bvh2};
use obvhs::{aabb::Aabb, ploc::PlocBuilder, splits, triangle::Triangle};
use obvhs::{Boundable, BvhBuildParams};

/// The binary BVH over `tris`: obvhs' pre-splitting of large triangles into several tight boxes
/// (clipped to the triangle, after Embree's spatial-split clipping; Dammertz & Keller 2008, "The
/// Edge Volume Heuristic"), each box padded by `pad_abs` plus a few ULPs of its coordinates so the
/// slab test stays conservative, then obvhs' PLOC build (Meister & Bittner 2018) and one pass of
/// its reinsertion optimiser (Meister & Bittner 2022) with the `very_slow_build` settings. Leaves
/// hold one box each: [`collapse`] decides which subtrees become leaves.
pub(super) fn build_binary(tris: &[Tri], pad_abs: f32, full_reinsertion: bool) -> Bvh2 {
    let params = BvhBuildParams::very_slow_build();
    let triangles: Vec<Triangle> = tris
        .iter()
        .map(|t| Triangle {
            v0: t.v0,
            v1: t.v0 + t.e1,
            v2: t.v0 + t.e2,
        })
        .collect();
    let mut boxes: Vec<Aabb> = triangles.iter().map(Boundable::aabb).collect();
    let sum: f64 = boxes.iter().map(|b| f64::from(b.half_area())).sum();
    let largest = boxes.iter().map(Aabb::half_area).fold(0.0, f32::max);
    let mut indices: Vec<u32> = (0..boxes.len() as u32).collect();
    let average = (sum / boxes.len() as f64) as f32;
    splits::split_aabbs_preset(&mut boxes, &mut indices, &triangles, average, largest);
    drop(triangles);
    for b in &mut boxes {
        let pad = Vec3A::splat(pad_abs) + b.min.abs().max(b.max.abs()) * f32::EPSILON * 4.0;
        *b = Aabb::new(b.min - pad, b.max + pad);
    }
    let mut bvh = PlocBuilder::with_capacity(boxes.len()).build(
        params.ploc_search_distance,
        &boxes,
        indices,
        params.sort_precision,
        params.search_depth_threshold,
    );
    drop(boxes);
    bvh.uses_spatial_splits = true;
    let ratio = if full_reinsertion {
        params.reinsertion_batch_ratio
    } else {
        LIGHT_REINSERTION
    };
    ReinsertionOptimizer::default().run(&mut bvh, ratio, None);
    bvh
}

/// Width of the wide BVH.
pub(super) const WIDE: usize = 8;

/// The SAH-optimal 8-wide BVH over the nodes of `bvh`, by the dynamic programme of Ylitie,
/// Karras & Laine 2017 ("Efficient Incoherent Ray Traversal on GPUs Through Compressed Wide
/// BVHs", §3.1). With A the surface area, a subtree n placed in at most j child slots of a
/// wide node costs
///   C(n, 1) = min(A(n)·PACK_COST·⌈P(n)/8⌉ if P(n) ≤ MAX_LEAF triangles,  A(n) + D(n, 8)),
///   C(n, j) = min(C(n, 1), D(n, j)),  D(n, j) = min over 0 < k < j of C(l, k) + C(r, j − k),
/// the first term of C(n, 1) a leaf, the second a wide node (its 8-lane test costs 1) whose
/// slots are spread over n's children l and r. The root is a wide node.
///
/// Every wide leaf takes its subtree's triangles as one contiguous run (the BVH2 leaves in
/// depth-first order); the returned `order` gives the index in `tris` of each position of that
/// layout (a split triangle once per leaf it is in), and the BVH2 leaves are re-pointed to it
/// (`primitive_indices` becomes the identity). Returns no nodes (use the reference traversal;
/// `order` still applies) if the tree is too deep for the fixed traversal stack.
pub(super) fn collapse(bvh: &mut Bvh2, tris: &[Tri]) -> (Vec<Node8>, Vec<TriPack>, Vec<u32>) {
    let plan = CollapsePlan::new(&bvh.nodes);
    let bnodes = &bvh.nodes;
    if bnodes.is_empty() {
        return (Vec::new(), Vec::new(), Vec::new());
    }
    let mut order: Vec<u32> = Vec::with_capacity(tris.len());
    let mut repoint: Vec<(usize, u32)> = Vec::new();
    let mut packs: Vec<TriPack> = Vec::new();
    let mut nodes = vec![Node8::EMPTY];
    // (BVH2 node, wide node, depth)
    let mut work = vec![(0_usize, 0_u32, 1_usize)];
    let mut max_depth = 1;
    let mut slots = Vec::with_capacity(WIDE);
    let mut below = Vec::new();
    // (slot, first triangle in `order`, triangles) of the current node's leaves
    let mut leaves = Vec::with_capacity(WIDE);
    while let Some((n2, n8, depth)) = work.pop() {
        max_depth = max_depth.max(depth);
        slots.clear();
        if plan.leaf[n2] {
            // Only a root that is one leaf gets here.
            slots.push(n2);
        } else {
            plan.spread(bnodes, n2, WIDE, &mut slots);
        }
        let mut node = Node8::EMPTY;
        for (slot, &k) in slots.iter().enumerate() {
            let (mn, mx) = (bnodes[k].aabb.min, bnodes[k].aabb.max);
            for c in 0..3 {
                node.b[c][slot] = mn[c];
                node.b[c + 3][slot] = mx[c];
            }
            if !plan.leaf[k] {
                node.child[slot] = nodes.len() as u32;
                work.push((k, nodes.len() as u32, depth + 1));
                nodes.push(Node8::EMPTY);
                continue;
            }
            let first = order.len();
            below.push(k);
            while let Some(q) = below.pop() {
                let b = &bnodes[q];
                if b.prim_count > 0 {
                    repoint.push((q, order.len() as u32));
                    let run = b.first_index as usize..(b.first_index + b.prim_count) as usize;
                    order.extend_from_slice(&bvh.primitive_indices[run]);
                } else {
                    below.push(b.first_index as usize + 1);
                    below.push(b.first_index as usize);
                }
            }
            node.child[slot] = LEAF | first as u32;
            leaves.push((slot, first, order.len() - first));
        }
        let (firsts, lanes) = share_packs(&leaves.iter().map(|l| l.2).collect::<Vec<_>>());
        for (&(slot, _, len), f) in leaves.iter().zip(firsts) {
            node.count[slot] = leaf_count(packs.len() + f, len);
        }
        for pack in lanes {
            let run = |(leaf, k): (usize, usize)| &tris[order[leaves[leaf].1 + k] as usize];
            packs.push(TriPack::new(pack.into_iter().map(run)));
        }
        leaves.clear();
        nodes[n8 as usize] = node;
    }
    for (q, first) in repoint {
        bvh.nodes[q].first_index = first;
    }
    bvh.primitive_indices = (0..order.len() as u32).collect();
    // A wide leaf's count must fit COUNT_BITS: merged ones hold at most MAX_LEAF, and a BVH2
    // leaf (one box from PLOC) is kept whole.
    let too_many = order.len() >= LEAF as usize
        || packs.len() >= 1 << (32 - COUNT_BITS)
        || bvh.nodes.iter().any(|b| b.prim_count >= 1 << COUNT_BITS);
    if 7 * max_depth + 8 > STACK || too_many {
        return (Vec::new(), Vec::new(), order);
    }
    (nodes, packs, order)
}

/// Shares [`TriPack`]s between the leaves of one wide node, whose triangle counts are
/// `sizes`. A leaf of n triangles fills ⌊(n − 1)/8⌋ packs of its own and leaves a rest of
/// 1–8 triangles; the rests are bin-packed first-fit decreasing (never split) into shared packs
/// of 8 lanes, and a leaf's own packs sit right before or right after the shared pack of its
/// rest (so at most two leaves with own packs end in one shared pack). Every leaf still owns
/// the contiguous run of ⌈n/8⌉ packs from its first, and so is tested with as many pack tests
/// as without sharing, but the node needs fewer packs: 26% fewer on the saw, 29% on the helmet
/// (without sharing, a leaf of 5.4 triangles on average filled a pack of 8). The extra lanes
/// hold other leaves' triangles, which a ray may not have entered the boxes of; for an any-hit
/// test that changes no answer (a hit is a hit). Returns each leaf's first pack (relative to
/// the node's first) and each pack's lanes as (leaf, triangle of the leaf).
pub(super) fn share_packs(sizes: &[usize]) -> (Vec<usize>, Vec<Vec<(usize, usize)>>) {
    let own = |n: usize| n.saturating_sub(1) / 8;
    // Rests as (lanes, leaf): largest first, ties in slot order.
    let mut rests: Vec<(usize, usize)> = sizes
        .iter()
        .enumerate()
        .map(|(leaf, &n)| (n - 8 * own(n), leaf))
        .collect();
    rests.sort_by_key(|&(n, leaf)| (std::cmp::Reverse(n), leaf));
    // Shared packs: (lanes used, leaves whose rest is here).
    let mut bins: Vec<(usize, Vec<usize>)> = Vec::new();
    for (n, leaf) in rests {
        let owner = own(sizes[leaf]) > 0;
        let fits = |b: &&mut (usize, Vec<usize>)| {
            b.0 + n <= 8 && (!owner || b.1.iter().filter(|&&l| own(sizes[l]) > 0).count() < 2)
        };
        match bins.iter_mut().find(fits) {
            Some(b) => {
                b.0 += n;
                b.1.push(leaf);
            }
            None => bins.push((n, vec![leaf])),
        }
    }
    let mut first = vec![0; sizes.len()];
    let mut packs: Vec<Vec<(usize, usize)>> = Vec::new();
    let own_packs = |l: usize, packs: &mut Vec<Vec<(usize, usize)>>| {
        for p in 0..own(sizes[l]) {
            packs.push((8 * p..8 * p + 8).map(|k| (l, k)).collect());
        }
    };
    for (_, members) in bins {
        let mut owners = members.iter().copied().filter(|&l| own(sizes[l]) > 0);
        let (before, after) = (owners.next(), owners.next());
        if let Some(l) = before {
            first[l] = packs.len();
            own_packs(l, &mut packs);
        }
        let shared = packs.len();
        let mut lanes = Vec::with_capacity(8);
        for &l in &members {
            if Some(l) != before {
                first[l] = shared;
            }
            lanes.extend((8 * own(sizes[l])..sizes[l]).map(|k| (l, k)));
        }
        packs.push(lanes);
        if let Some(l) = after {
            own_packs(l, &mut packs);
        }
    }
    (first, packs)
}

/// The choices of [`collapse`]'s dynamic programme, per BVH2 node.
pub(super) struct CollapsePlan {
    /// C(root, 1), the planned tree's cost.
    pub(super) root_cost: f32,
    /// C(n, 1) is a leaf.
    leaf: Vec<bool>,
    /// `split[n][j − 1]` = the k of D(n, j) (0 for a BVH2 leaf).
    split: Vec<[u8; WIDE]>,
    /// Bit j − 1 of `one[n]`: C(n, j) = C(n, 1), n takes one slot.
    one: Vec<u8>,
}

impl CollapsePlan {
    pub(super) fn new(bnodes: &[Bvh2Node]) -> Self {
        let m = bnodes.len();
        let mut plan = CollapsePlan {
            root_cost: 0.0,
            leaf: vec![false; m],
            // k = 1 until a cheaper split is found, so that non-finite costs (areas that
            // overflow) still give a valid tree.
            split: vec![[1; WIDE]; m],
            one: vec![u8::MAX; m],
        };
        if m == 0 {
            return plan;
        }
        // Children before parents: a pre-order walked backwards.
        let mut pre = Vec::with_capacity(m);
        let mut stack = vec![0_u32];
        while let Some(k) = stack.pop() {
            pre.push(k as usize);
            let b = &bnodes[k as usize];
            if b.prim_count == 0 {
                stack.extend([b.first_index, b.first_index + 1]);
            }
        }
        // Areas relative to the root's largest side, so that they cannot overflow f32.
        let root = bnodes[0].aabb.max - bnodes[0].aabb.min;
        let side = root.max_element();
        let scale = if side.is_finite() && side > 0.0 {
            1.0 / side
        } else {
            1.0
        };
        // cost[n][j − 1] = C(n, j); only needed while planning.
        let mut cost = vec![[0.0_f32; WIDE]; m];
        let mut count = vec![0_u32; m];
        for &n in pre.iter().rev() {
            let b = &bnodes[n];
            let area = Aabb::new(b.aabb.min * scale, b.aabb.max * scale).half_area();
            let leaf_cost = |p: u32| area * PACK_COST * p.div_ceil(8) as f32;
            if b.prim_count > 0 {
                count[n] = b.prim_count;
                cost[n] = [leaf_cost(b.prim_count); WIDE];
                plan.leaf[n] = true;
                continue;
            }
            let (l, r) = (b.first_index as usize, b.first_index as usize + 1);
            count[n] = count[l].saturating_add(count[r]);
            let mut spread = [f32::INFINITY; WIDE];
            for j in 2..=WIDE {
                for k in 1..j {
                    let c = cost[l][k - 1] + cost[r][j - k - 1];
                    if c < spread[j - 1] {
                        spread[j - 1] = c;
                        plan.split[n][j - 1] = k as u8;
                    }
                }
            }
            let inner = area + spread[WIDE - 1];
            let as_leaf = if count[n] <= MAX_LEAF {
                leaf_cost(count[n])
            } else {
                f32::INFINITY
            };
            plan.leaf[n] = count[n] <= MAX_LEAF && as_leaf <= inner;
            let one = as_leaf.min(inner);
            cost[n][0] = one;
            for j in 2..=WIDE {
                if one <= spread[j - 1] {
                    cost[n][j - 1] = one;
                } else {
                    cost[n][j - 1] = spread[j - 1];
                    plan.one[n] &= !(1 << (j - 1));
                }
            }
        }
        plan.root_cost = cost[0][0] / (scale * scale);
        plan
    }

    /// Appends the slots of inner node `n`'s wide node (D(n, j) unrolled) to `out`.
    fn spread(&self, bnodes: &[Bvh2Node], n: usize, j: usize, out: &mut Vec<usize>) {
        let k = self.split[n][j - 1] as usize;
        let first = bnodes[n].first_index as usize;
        for (child, j) in [(first, k), (first + 1, j - k)] {
            if self.one[child] & (1 << (j - 1)) != 0 {
                out.push(child);
            } else {
                self.spread(bnodes, child, j, out);
            }
        }
    }
}
