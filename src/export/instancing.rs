//! Instancing (step 1 of [`super::write`]): which output mesh every node's placements write
//! to. The first node placing a mesh keeps it; every further node shares an already baked
//! version of the mesh when its transfer is the same ([`share_error`]), and gets its own copy
//! otherwise (a mesh is shared or duplicated as a whole: all of its baked primitives must
//! qualify).

use super::doc::{array_len, array_mut, Doc};
use super::{Baked, SharedMesh, WriteSummary};
use crate::error::{Error, Result};
use crate::transfer::TransferKind;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// The instancing decisions.
pub(super) struct Sharing {
    /// (node, mesh it places) → output mesh.
    pub(super) target: HashMap<(usize, usize), usize>,
    /// Per placement: whether its data are written (false: the node shares another node's mesh).
    pub(super) writes: Vec<bool>,
    /// Mesh copies, in order: (node, original mesh); copy k is mesh `meshes + k`.
    pub(super) copies: Vec<(usize, usize)>,
    /// Sharing nodes: (node, mesh, output mesh, node whose transfer is stored, error).
    pub(super) shares: Vec<(usize, usize, usize, usize, f64)>,
}

/// mesh → the nodes placing it (first-seen order), each with its placements.
type NodesOf = BTreeMap<usize, Vec<(usize, Vec<usize>)>>;

/// The nodes placing each mesh ([`NodesOf`]); checks that every
/// placement's node places its mesh and that no (node, mesh, primitive) is placed twice.
fn nodes_of_meshes(json: &Value, baked: &Baked) -> Result<NodesOf> {
    let mut seen = BTreeSet::new();
    let meshes = array_len(json, "meshes");
    let mut nodes_of = NodesOf::new();
    for (p, pl) in baked.placements.iter().enumerate() {
        let node_mesh = json
            .get("nodes")
            .and_then(|a| a.get(pl.node))
            .and_then(|nd| nd.get("mesh"))
            .and_then(Value::as_u64);
        if node_mesh != Some(pl.mesh as u64) || pl.mesh >= meshes {
            return Err(Error::Internal(format!(
                "placement {p}: node {} does not place mesh {}",
                pl.node, pl.mesh
            )));
        }
        if !seen.insert((pl.node, pl.mesh, pl.primitive)) {
            return Err(Error::Internal(format!(
                "placement {p}: node {} mesh {} primitive {} placed twice",
                pl.node, pl.mesh, pl.primitive
            )));
        }
        let nodes = nodes_of.entry(pl.mesh).or_default();
        match nodes.iter_mut().find(|(node, _)| *node == pl.node) {
            Some((_, ps)) => ps.push(p),
            None => nodes.push((pl.node, vec![p])),
        }
    }
    Ok(nodes_of)
}

/// Decides, for the document `json`, which output mesh every node writes to (`n2` values per
/// vertex).
pub(super) fn decide(json: &Value, baked: &Baked, n2: usize) -> Result<Sharing> {
    let channels = baked.transfer.channels;
    let meshes = array_len(json, "meshes");
    let nodes_of = nodes_of_meshes(json, baked)?;
    let mut s = Sharing {
        target: HashMap::new(),
        writes: vec![true; baked.placements.len()],
        copies: Vec::new(),
        shares: Vec::new(),
    };
    for (&mesh, nodes) in &nodes_of {
        // The baked versions of this mesh: (output mesh, node whose transfer it stores, that
        // node's placements).
        let mut versions: Vec<(usize, usize, &[usize])> = Vec::new();
        for (node, ps) in nodes {
            let mut best: Option<(usize, usize, f64)> = None;
            for &(m, owner, owner_ps) in &versions {
                if let Some(e) = share_error(baked, owner_ps, ps, n2, channels)? {
                    if best.is_none_or(|b| e < b.2) {
                        best = Some((m, owner, e));
                    }
                }
            }
            match best {
                Some((m, owner, e)) => {
                    s.target.insert((*node, mesh), m);
                    for &p in ps {
                        s.writes[p] = false;
                    }
                    s.shares.push((*node, mesh, m, owner, e));
                }
                None => {
                    let m = if versions.is_empty() {
                        mesh
                    } else {
                        s.copies.push((*node, mesh));
                        meshes + s.copies.len() - 1
                    };
                    s.target.insert((*node, mesh), m);
                    versions.push((m, *node, ps));
                }
            }
        }
    }
    Ok(s)
}

impl Doc<'_> {
    /// Appends the mesh copies, points every node at its output mesh and records the
    /// decisions in `summary`.
    pub(super) fn apply_sharing(
        &mut self,
        sharing: &Sharing,
        baked: &Baked,
        n2: usize,
        summary: &mut WriteSummary,
    ) -> Result<()> {
        let originals: Vec<Value> = sharing
            .copies
            .iter()
            .map(|&(_, m)| self.asset.json["meshes"][m].clone())
            .collect();
        array_mut(&mut self.json, "meshes")?.extend(originals);
        for (&(node, _), &m) in &sharing.target {
            if let Some(nd) = self.json["nodes"]
                .get_mut(node)
                .and_then(Value::as_object_mut)
            {
                if nd.get("mesh").and_then(Value::as_u64) != Some(m as u64) {
                    nd.insert("mesh".into(), Value::from(m as u64));
                }
            }
        }
        summary.duplicated_meshes = sharing.copies.len();
        summary.shared_meshes = sharing.shares.len();
        let bytes_per_vertex = baked.storage.bytes_per_vertex(baked.packing, n2) as u64;
        summary.bytes_saved = (0..baked.placements.len())
            .filter(|&p| !sharing.writes[p])
            .map(|p| baked.placements[p].positions.len() as u64 * bytes_per_vertex)
            .sum();
        let mut shares = sharing.shares.clone();
        shares.sort_by_key(|s| s.0);
        summary.shared = shares
            .into_iter()
            .map(|(node, mesh, output_mesh, with_node, error)| SharedMesh {
                node,
                mesh,
                output_mesh,
                with_node,
                error,
            })
            .collect();
        Ok(())
    }
}

/// Instancing: whether node `b`'s placements of a mesh may share the data baked for
/// node `a`'s placements of it, and at what cost. `Some(0.0)` when every primitive's transfer
/// is bit-identical (e.g. unshadowed transfer under pure translations: it depends only on the
/// world normal). Otherwise, only for a ray-traced transfer, `Some(e)` when
/// e = √(Σ (r_a − r_b)² / Σ r_a²) ≤ [`Baked::tolerance`], with r_c(v) = Σ_i L_i,c g_i(v) the
/// shaded radiance (spec eq. 9/13) summed over all vertices and channels of all primitives of
/// the mesh, worst over the baked environments ([`crate::shading::radiance_error`]). An unshadowed
/// transfer is exact, so any difference is real and never shared; a ray-traced transfer
/// already carries Monte Carlo error of the order of the tolerance, which two isolated copies
/// differ by. `None`: duplicate.
pub(super) fn share_error(
    baked: &Baked,
    a: &[usize],
    b: &[usize],
    n2: usize,
    channels: usize,
) -> Result<Option<f64>> {
    if a.len() != b.len() {
        return Ok(None);
    }
    let mut pairs: Vec<(&[f32], &[f32])> = Vec::with_capacity(b.len());
    for &pb in b {
        let (Some(plb), Some(cb)) = (baked.placements.get(pb), baked.transfer.coeffs.get(pb))
        else {
            return Ok(None);
        };
        let Some((pla, ca)) = a.iter().find_map(|&pa| {
            let pla = baked.placements.get(pa)?;
            (pla.primitive == plb.primitive).then_some((pla, baked.transfer.coeffs.get(pa)?))
        }) else {
            return Ok(None);
        };
        if ca.len() != cb.len()
            || ca.len() != pla.positions.len() * n2
            || pla.positions.len() != plb.positions.len()
            || pla.unweld != plb.unweld
            || !ca.iter().chain(cb).all(|g| g.is_finite())
        {
            return Ok(None);
        }
        pairs.push((ca, cb));
    }
    let identical = pairs.iter().all(|(x, y)| {
        x.iter()
            .zip(y.iter())
            .all(|(u, v)| u.to_bits() == v.to_bits())
    });
    if identical {
        return Ok(Some(0.0));
    }
    if baked.kind == TransferKind::Unshadowed || baked.tolerance.is_nan() || baked.tolerance <= 0.0
    {
        return Ok(None);
    }
    if baked.environments.is_empty() {
        return Ok(None);
    }
    let mut worst = 0.0f64;
    for env in &baked.environments {
        let mut sum = crate::shading::ErrorSum::default();
        for (x, y) in &pairs {
            sum.add(crate::shading::radiance_error(
                x,
                y,
                n2,
                channels,
                &env.coefficients,
            )?);
        }
        worst = worst.max(sum.relative_rms());
    }
    Ok((worst <= baked.tolerance).then_some(worst))
}
