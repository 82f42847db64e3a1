//! Instancing (step 1 of [`super::write`]): which output mesh every node's placements write
//! to. A mesh's placer is a node, or one instance of a node's `EXT_mesh_gpu_instancing`. The
//! first placer of a mesh keeps it; every further placer shares an already baked version of
//! the mesh when its transfer is the same ([`share_error`]), and gets its own copy otherwise
//! (a mesh is shared or duplicated as a whole: all of its baked primitives must qualify).
//!
//! An instanced node whose instances landed on several output meshes is split into instance
//! groups, one per output mesh: the node keeps the group of its first instance, each further
//! group becomes a new child node (identity transform, so it follows the node and its
//! animation) with the same extension, and every instancing attribute is split by group.

use super::doc::{array_len, array_mut, Doc};
use super::{Baked, InstanceGroups, SharedMesh, WriteSummary};
use crate::error::{Error, Result};
use crate::scene::import::GPU_INSTANCING;
use crate::transfer::TransferKind;
use serde_json::{Map, Value};
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// Who places a mesh: a node, with the `EXT_mesh_gpu_instancing` instance when it has one.
pub(super) type Placer = (usize, Option<usize>);

/// The instancing decisions.
pub(super) struct Sharing {
    /// (placer, mesh it places) → output mesh.
    pub(super) target: HashMap<(Placer, usize), usize>,
    /// Per placement: whether its data are written (false: the placer shares another placer's
    /// mesh).
    pub(super) writes: Vec<bool>,
    /// Mesh copies, in order: (placer, original mesh); copy k is mesh `meshes + k`.
    pub(super) copies: Vec<(Placer, usize)>,
    /// Sharing placers: (placer, mesh, output mesh, placer whose transfer is stored, error).
    pub(super) shares: Vec<(Placer, usize, usize, Placer, f64)>,
}

/// mesh → the placers placing it (first-seen order), each with its placements.
type PlacersOf = BTreeMap<usize, Vec<(Placer, Vec<usize>)>>;

/// The placers of each mesh ([`PlacersOf`]); checks that every placement's node places its
/// mesh and that no (node, instance, mesh, primitive) is placed twice.
fn placers_of_meshes(json: &Value, baked: &Baked) -> Result<PlacersOf> {
    let mut seen = BTreeSet::new();
    let meshes = array_len(json, "meshes");
    let mut placers_of = PlacersOf::new();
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
        let placer = (pl.node, pl.instance);
        if !seen.insert((placer, pl.mesh, pl.primitive)) {
            return Err(Error::Internal(format!(
                "placement {p}: node {} mesh {} primitive {} placed twice",
                pl.node, pl.mesh, pl.primitive
            )));
        }
        let placers = placers_of.entry(pl.mesh).or_default();
        match placers.iter_mut().find(|(q, _)| *q == placer) {
            Some((_, ps)) => ps.push(p),
            None => placers.push((placer, vec![p])),
        }
    }
    Ok(placers_of)
}

/// Decides, for the document `json`, which output mesh every placer writes to (`n2` values
/// per vertex).
pub(super) fn decide(json: &Value, baked: &Baked, n2: usize) -> Result<Sharing> {
    let channels = baked.transfer.channels;
    let meshes = array_len(json, "meshes");
    let placers_of = placers_of_meshes(json, baked)?;
    let mut s = Sharing {
        target: HashMap::new(),
        writes: vec![true; baked.placements.len()],
        copies: Vec::new(),
        shares: Vec::new(),
    };
    for (&mesh, placers) in &placers_of {
        // The baked versions of this mesh: (output mesh, placer whose transfer it stores, that
        // placer's placements).
        let mut versions: Vec<(usize, Placer, &[usize])> = Vec::new();
        // Per version, its shaded radiance's Σ r² per environment, once it is needed.
        let mut references: Vec<Option<Vec<f64>>> = Vec::new();
        for (placer, ps) in placers {
            let mut best: Option<(usize, Placer, f64)> = None;
            for (&(m, owner, owner_ps), reference) in versions.iter().zip(&mut references) {
                if let Some(e) = share_error(baked, owner_ps, ps, n2, channels, reference)? {
                    if best.is_none_or(|b| e < b.2) {
                        best = Some((m, owner, e));
                    }
                }
            }
            match best {
                Some((m, owner, e)) => {
                    s.target.insert((*placer, mesh), m);
                    for &p in ps {
                        s.writes[p] = false;
                    }
                    s.shares.push((*placer, mesh, m, owner, e));
                }
                None => {
                    let m = if versions.is_empty() {
                        mesh
                    } else {
                        s.copies.push((*placer, mesh));
                        meshes + s.copies.len() - 1
                    };
                    s.target.insert((*placer, mesh), m);
                    versions.push((m, *placer, ps));
                    references.push(None);
                }
            }
        }
    }
    Ok(s)
}

/// Per instanced node, its instances grouped by output mesh: (output mesh, instances), groups
/// in order of their first instance.
fn instance_groups(sharing: &Sharing) -> BTreeMap<usize, Vec<(usize, Vec<usize>)>> {
    let mut by_node: BTreeMap<usize, BTreeMap<usize, usize>> = BTreeMap::new();
    for (&((node, instance), _), &m) in &sharing.target {
        if let Some(i) = instance {
            by_node.entry(node).or_default().insert(i, m);
        }
    }
    by_node
        .into_iter()
        .map(|(node, instances)| {
            let mut groups: Vec<(usize, Vec<usize>)> = Vec::new();
            for (i, m) in instances {
                match groups.iter_mut().find(|g| g.0 == m) {
                    Some(g) => g.1.push(i),
                    None => groups.push((m, vec![i])),
                }
            }
            (node, groups)
        })
        .collect()
}

impl Doc<'_> {
    /// Appends the mesh copies, points every node at its output mesh, splits instanced nodes
    /// into instance groups and records the decisions in `summary`.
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
        for (&((node, instance), _), &m) in &sharing.target {
            if instance.is_none() {
                self.set_mesh(node, m);
            }
        }
        for (node, groups) in instance_groups(sharing) {
            let instances = groups.iter().map(|g| g.1.len()).sum();
            let nodes_added = self.split_instances(node, &groups)?;
            summary.instance_groups.push(InstanceGroups {
                node,
                instances,
                groups: groups.len(),
                nodes_added,
            });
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
            .map(
                |((node, instance), mesh, output_mesh, with, error)| SharedMesh {
                    node,
                    instance,
                    mesh,
                    output_mesh,
                    with_node: with.0,
                    with_instance: with.1,
                    error,
                },
            )
            .collect();
        Ok(())
    }

    /// Points node `node` at mesh `m`, leaving the key untouched when it already does.
    fn set_mesh(&mut self, node: usize, m: usize) {
        if let Some(nd) = self.json["nodes"]
            .get_mut(node)
            .and_then(Value::as_object_mut)
        {
            if nd.get("mesh").and_then(Value::as_u64) != Some(m as u64) {
                nd.insert("mesh".into(), Value::from(m as u64));
            }
        }
    }

    /// Instanced node `node` with its instances in `groups` ((output mesh, instances)): one
    /// group keeps the node and its instancing accessors as they are; with several, the node
    /// keeps the first group and each further one becomes a child node, every instancing
    /// attribute split by group. Returns the nodes added.
    fn split_instances(
        &mut self,
        node: usize,
        groups: &[(usize, Vec<usize>)],
    ) -> Result<Vec<usize>> {
        let Some(&(first_mesh, _)) = groups.first() else {
            return Ok(Vec::new());
        };
        self.set_mesh(node, first_mesh);
        if groups.len() == 1 {
            return Ok(Vec::new());
        }
        let ptr = format!("/nodes/{node}/extensions/{GPU_INSTANCING}");
        let ext = self
            .asset
            .json
            .pointer(&ptr)
            .cloned()
            .ok_or_else(|| Error::Internal(format!("{ptr} is gone")))?;
        let attributes: Vec<(String, usize)> = ext
            .get("attributes")
            .and_then(Value::as_object)
            .map(|a| {
                a.iter()
                    .filter_map(|(k, v)| Some((k.clone(), v.as_u64()? as usize)))
                    .collect()
            })
            .unwrap_or_default();
        let elements = attributes
            .iter()
            .map(|(_, a)| self.source().read_bytes(*a))
            .collect::<Result<Vec<_>>>()?;
        let original = &self.asset.json["nodes"][node];
        let name = original
            .get("name")
            .and_then(Value::as_str)
            .map_or_else(|| format!("node {node}"), str::to_string);
        let weights = original.get("weights").cloned();
        let mut added = Vec::new();
        for (k, (m, instances)) in groups.iter().enumerate() {
            let mut attrs = Map::new();
            for ((key, _), el) in attributes.iter().zip(&elements) {
                let a = self.push_instance_attribute(el, instances)?;
                attrs.insert(key.clone(), Value::from(a as u64));
            }
            let mut group_ext = ext.clone();
            group_ext["attributes"] = Value::Object(attrs);
            if k == 0 {
                self.json["nodes"][node]["extensions"][GPU_INSTANCING] = group_ext;
                continue;
            }
            let mut nd = Map::new();
            nd.insert(
                "name".into(),
                Value::from(format!("{name} instance group {k}")),
            );
            nd.insert("mesh".into(), Value::from(*m as u64));
            if let Some(w) = &weights {
                nd.insert("weights".into(), w.clone());
            }
            let mut exts = Map::new();
            exts.insert(GPU_INSTANCING.into(), group_ext);
            nd.insert("extensions".into(), Value::Object(exts));
            let nodes = array_mut(&mut self.json, "nodes")?;
            nodes.push(Value::Object(nd));
            added.push(nodes.len() - 1);
        }
        let path = self.asset.path.clone();
        let parent = self.json["nodes"]
            .get_mut(node)
            .and_then(Value::as_object_mut)
            .ok_or_else(|| Error::invalid_at(&path, format!("/nodes/{node}"), "not an object"))?;
        let children = parent
            .entry("children")
            .or_insert_with(|| Value::Array(Vec::new()));
        let children = children.as_array_mut().ok_or_else(|| {
            Error::invalid_at(&path, format!("/nodes/{node}/children"), "not an array")
        })?;
        children.extend(added.iter().map(|&c| Value::from(c as u64)));
        Ok(added)
    }

    /// Appends the elements `instances` of an instancing attribute as a new accessor of the
    /// same type (elements padded to 4 bytes with a byteStride when they are shorter).
    fn push_instance_attribute(
        &mut self,
        el: &crate::scene::accessor::Elements,
        instances: &[usize],
    ) -> Result<usize> {
        let size = el.info.element_size();
        let stride = size.div_ceil(4) * 4;
        let mut bytes = Vec::with_capacity(instances.len() * stride);
        for &i in instances {
            let e = el
                .bytes
                .get(i * size..(i + 1) * size)
                .ok_or_else(|| Error::Internal(format!("instance {i} past its accessor")))?;
            bytes.extend_from_slice(e);
            bytes.resize(bytes.len() + stride - size, 0);
        }
        let view = self.push_view(&bytes, (stride != size).then_some(stride), None)?;
        let mut acc = Map::new();
        acc.insert("bufferView".into(), Value::from(view as u64));
        acc.insert(
            "componentType".into(),
            Value::from(el.info.component_type.code()),
        );
        if el.info.normalized {
            acc.insert("normalized".into(), Value::from(true));
        }
        acc.insert("count".into(), Value::from(instances.len() as u64));
        acc.insert("type".into(), Value::from(el.info.type_name));
        self.push_accessor(acc)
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
///
/// Many instances (a forest) compare each against every version so far, so the sum stops as
/// soon as its partial Σ (r_a − r_b)² alone exceeds the tolerance against `reference`, a's
/// Σ r_a² per environment (computed here the first time): partial sums only grow, so the
/// answer is the same.
pub(super) fn share_error(
    baked: &Baked,
    a: &[usize],
    b: &[usize],
    n2: usize,
    channels: usize,
    reference: &mut Option<Vec<f64>>,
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
        {
            return Ok(None);
        }
        pairs.push((ca, cb));
    }
    // Checked only for an answer that shares (a non-finite value is never shared): a forest
    // compares every instance with every version.
    let finite = || {
        pairs
            .iter()
            .all(|(x, y)| x.iter().chain(*y).all(|g| g.is_finite()))
    };
    let identical = pairs.iter().all(|(x, y)| {
        x.iter()
            .zip(y.iter())
            .all(|(u, v)| u.to_bits() == v.to_bits())
    });
    if identical {
        return Ok(finite().then_some(0.0));
    }
    if baked.kind == TransferKind::Unshadowed || baked.tolerance.is_nan() || baked.tolerance <= 0.0
    {
        return Ok(None);
    }
    if baked.environments.is_empty() {
        return Ok(None);
    }
    let irradiances = super::slot_irradiances(&baked.environments, &baked.light_slots);
    let lighting = |e: usize| crate::shading::Lighting {
        sh: &baked.environments[e].coefficients,
        lights: &irradiances[e],
    };
    let error = |x: &[f32], y: &[f32], e: usize| {
        crate::shading::radiance_error(x, y, n2, channels, lighting(e))
    };
    if reference.is_none() {
        let mut r2 = Vec::with_capacity(baked.environments.len());
        for e in 0..baked.environments.len() {
            let mut sum = crate::shading::ErrorSum::default();
            for (x, _) in &pairs {
                sum.add(error(x, x, e)?);
            }
            r2.push(sum.reference2);
        }
        *reference = Some(r2);
    }
    let r2 = reference.as_deref().unwrap_or_default();
    // Vertices per partial sum between the early-exit checks.
    const CHUNK: usize = 8;
    // The exit compares against a's total summed in another order: a margin far above rounding.
    let bound = baked.tolerance * baked.tolerance * (1.0 + 1e-6);
    let mut worst = 0.0f64;
    for (e, &total) in r2.iter().enumerate() {
        let mut sum = crate::shading::ErrorSum::default();
        for (x, y) in &pairs {
            for (xc, yc) in x.chunks(CHUNK * n2).zip(y.chunks(CHUNK * n2)) {
                sum.add(error(xc, yc, e)?);
                if sum.error2 > bound * total {
                    return Ok(None);
                }
            }
        }
        worst = worst.max(sum.relative_rms());
    }
    Ok((worst <= baked.tolerance && finite()).then_some(worst))
}
