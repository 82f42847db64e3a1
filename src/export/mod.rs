//! Writes the baked asset: edits the original JSON value (never re-serialises a typed document),
//! appends the coefficient accessors and the extension, consolidates buffers, writes atomically.
//!
//! What [`write`] does, in order:
//! 0. Re-bake: an `EXT_lights_image_based` light an earlier `--ibl-compat` bake wrote (marked
//!    [`IBL_MARKER`]) is removed with its images, their bufferViews and bytes; later image and
//!    bufferView indices are renumbered (the only case where existing indices change).
//! 1. Instancing: every node (or `EXT_mesh_gpu_instancing` instance) after the first that
//!    places a given mesh shares an already baked version of it when their transfers are the
//!    same (bit-identical, or for ray-traced transfers within [`Baked::tolerance`]; see
//!    `share_error`), and otherwise gets its own copy of the mesh (the world-space transfer
//!    differs per placement); a copy shares the original attribute accessors and gets its own
//!    SH attributes. An instanced node whose instances need several copies is split into
//!    instance groups, one child node per further copy.
//! 2. Per placement: attributes listed by an earlier `EXT_sh_radiance_transfer` on the primitive
//!    are removed (re-bake), the primitive is de-indexed when it was unwelded
//!    ([`Placement::unweld`]), and the new SH attributes are added after the primitive's own sets
//!    ([`crate::pack`]). When an old SH accessor has exactly the new size and nothing else uses it,
//!    the new data overwrite it in place; otherwise new accessors are appended and the old ones
//!    stay in the file, unreferenced (indices of other objects never change).
//! 3. All buffers are consolidated into one (each original buffer at a 16-byte aligned offset,
//!    bufferViews re-pointed), followed by the new data (4-byte aligned views).
//!    `.glb`: one BIN chunk, external images embedded. `.gltf`: one `<stem>.bin` beside the
//!    output; relative image files are copied next to the output when it is in another folder.
//! 4. Every file is written to a temporary file in its target folder and renamed; on error
//!    nothing is left behind. The input is never overwritten.
//!
//! One file per step: `ibl` (0), `instancing` (1), `primitive` and `unweld` (2), `buffers` (3),
//! `output` (output paths and 4); `doc` holds the document being edited. Accessors are read by
//! [`crate::scene::accessor`] and URIs resolved by [`crate::scene::uri`], as on import.
//!
//! The JSON keeps its key order and the text of every number that was not changed
//! (`serde_json` `preserve_order` + `arbitrary_precision`); new keys are appended in a fixed
//! order, so the same input and transfer give byte-identical output.

mod buffers;
mod doc;
mod ibl;
mod instancing;
mod output;
mod primitive;
mod punctual;
mod unweld;

use crate::error::{Error, Result};
use crate::extension::{self, Environment};
use crate::math::sequence::PointSet;
use crate::pack::{Engine, Packing, Storage};
use crate::scene::asset::SourceAsset;
use crate::scene::Placement;
use crate::transfer::{Importance, Transfer, TransferKind};
use doc::{items, mark_used, object_mut, Doc};
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// glTF `ARRAY_BUFFER` bufferView target.
const ARRAY_BUFFER: u64 = 34962;
/// Alignment of each original buffer inside the consolidated buffer.
const BUFFER_ALIGN: usize = 16;
/// Alignment of each new bufferView (glTF: 4 for vertex attributes).
const VIEW_ALIGN: usize = 4;
/// `extras` key and value marking the `EXT_lights_image_based` light and images shbake wrote
/// (`--ibl-compat`): every bake removes the marked ones of an earlier bake first.
pub const IBL_MARKER: (&str, &str) = ("shbake", "ibl-compat");

/// Everything the bake produced, to be written into the asset.
#[derive(Debug, Clone)]
pub struct Baked<'a> {
    /// The placements the transfer was computed for (`transfer.coeffs[p]` ↔ `placements[p]`).
    pub placements: &'a [Placement],
    pub transfer: &'a Transfer,
    pub kind: TransferKind,
    /// Visibility rays per vertex (0 for unshadowed).
    pub samples: usize,
    /// Point set and hemisphere warp of the rays (`None` for unshadowed), recorded as the
    /// extension's `sampler` and `importance`.
    pub sampler: Option<PointSet>,
    pub importance: Option<Importance>,
    /// Ray-traced transfers: the seed of the rays (`--seed`), recorded as the extension's
    /// `seed`.
    pub seed: Option<u64>,
    /// Projected environments (replace any environments of an earlier bake).
    pub environments: Vec<Environment>,
    /// Index into `environments` every baked primitive refers to.
    pub default_environment: usize,
    /// "baked" lights: (environment, light) of each value stored after the coefficients, in
    /// value order; `transfer.coeffs` holds channels·n² + `light_slots.len()` values per vertex.
    /// Empty otherwise.
    pub light_slots: Vec<(usize, usize)>,
    pub packing: Packing,
    /// The engine whose limits the warnings check (`--engine`); not written to the asset.
    pub engine: Engine,
    /// Component type of the SH accessors (f32, or quantized per coefficient: spec eq. 15).
    pub storage: Storage,
    /// Allow the output (and, for .gltf, its .bin) to replace the input's own files
    /// (`--in-place`). The input is already in memory and the write is still atomic.
    pub in_place: bool,
    /// Instancing: a node may share the baked mesh of another node placing the same mesh when
    /// their transfers are bit-identical, or, for ray-traced transfers (`kind` not
    /// "unshadowed"), when the relative RMS difference of their shaded radiance under the
    /// baked environments is at most this ([`crate::bake::BakeOptions::tolerance`]; 0: only
    /// bit-identical transfers share).
    pub tolerance: f64,
}

/// A node (or one `EXT_mesh_gpu_instancing` instance of it) that shares the baked mesh of
/// another placer of the same mesh (instancing).
#[derive(Debug, Clone, PartialEq)]
pub struct SharedMesh {
    /// The sharing node.
    pub node: usize,
    /// The node's GPU instance, when its mesh is instanced.
    pub instance: Option<usize>,
    /// The mesh the node placed in the input.
    pub mesh: usize,
    /// The output mesh it now places (holding `with_node`'s transfer).
    pub output_mesh: usize,
    /// The node (and GPU instance) whose transfer is stored.
    pub with_node: usize,
    pub with_instance: Option<usize>,
    /// Relative RMS difference of the shaded radiance between the two nodes' transfers, worst
    /// over the baked environments (0: bit-identical). At most [`Baked::tolerance`].
    pub error: f64,
}

/// An `EXT_mesh_gpu_instancing` node after instancing: its instances in groups that share one
/// baked mesh each.
#[derive(Debug, Clone, PartialEq)]
pub struct InstanceGroups {
    /// The instanced node of the input.
    pub node: usize,
    /// Its instances.
    pub instances: usize,
    /// Groups made (1: every instance shares the node's baked mesh).
    pub groups: usize,
    /// The child nodes that hold the groups after the first (the node keeps that one).
    pub nodes_added: Vec<usize>,
}

/// What [`write`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WriteSummary {
    /// Files written (output, `.bin`, copied images), in write order.
    pub files: Vec<PathBuf>,
    /// Engine-limit and re-bake warnings, each naming its mesh/primitive.
    pub warnings: Vec<String>,
    /// Meshes copied because several nodes placed them with different transfers.
    pub duplicated_meshes: usize,
    /// Nodes that share an already baked mesh instead of getting a copy (instancing: their
    /// transfer is the same, see [`SharedMesh`]).
    pub shared_meshes: usize,
    /// Every sharing node, in node order, with the measured difference it costs.
    pub shared: Vec<SharedMesh>,
    /// Every `EXT_mesh_gpu_instancing` node, in node order, with its instance groups.
    pub instance_groups: Vec<InstanceGroups>,
    /// Bytes of SH coefficient data the shared meshes did not add (alignment padding aside).
    pub bytes_saved: u64,
    /// Re-bake: (lights, images, bufferViews) of an earlier bake's `EXT_lights_image_based`
    /// output that were removed ([`IBL_MARKER`]); a new light, if any, replaces them.
    pub ibl_removed: (usize, usize, usize),
    /// Re-bake: `KHR_lights_punctual` lights of an earlier "light" mode bake that were
    /// removed (a new light, if any, replaces each on the same node).
    pub lights_removed: usize,
    /// "light" mode: the nodes holding the default environment's `KHR_lights_punctual`
    /// lights, in light order.
    pub light_nodes: Vec<usize>,
    /// Primitives de-indexed because they were unwelded.
    pub deindexed_primitives: usize,
    /// Accessors appended (SH coefficients and de-indexed attributes).
    pub accessors_added: usize,
    /// Old SH accessors whose data were overwritten in place (re-bake, same size).
    pub accessors_reused: usize,
    /// Old SH accessors no longer referenced by their primitive (left in the file).
    pub accessors_orphaned: usize,
    /// Bytes of new data appended to the consolidated buffer (with alignment padding).
    pub bytes_added: u64,
    /// Total length of the consolidated buffer.
    pub buffer_bytes: u64,
}

/// Writes `asset` with the baked transfer to `out` (`.gltf` or `.glb`).
pub fn write(asset: &SourceAsset, baked: &Baked, out: &Path) -> Result<WriteSummary> {
    write_with_ibl(asset, baked, None, None, out)
}

/// [`write`], also writing `ibl` as an `EXT_lights_image_based` light referenced by glTF scene
/// `ibl.1` (the asset's default scene when `None`); see [`Doc::add_ibl`]. "light" mode lights
/// of the default environment become `KHR_lights_punctual` lights on new root nodes of glTF
/// scene `scene` (the default scene when `None`; [`Doc::add_punctual`]).
pub fn write_with_ibl(
    asset: &SourceAsset,
    baked: &Baked,
    ibl: Option<(&crate::env::ibl::Ibl, Option<usize>)>,
    scene: Option<usize>,
    out: &Path,
) -> Result<WriteSummary> {
    let plan = output::Plan::new(asset, baked.in_place, out)?;
    let mut doc = Doc::new(asset)?;
    let mut summary = WriteSummary::default();
    doc.strip_ibl(&mut summary)?;
    let reusable = doc.strip_punctual(&mut summary)?;
    let mut baked = baked.clone();
    doc.add_punctual(&mut baked, reusable, scene)?;
    summary.light_nodes = baked
        .environments
        .get(baked.default_environment)
        .map(|e| e.lights.iter().filter_map(|l| l.node).collect())
        .unwrap_or_default();
    let baked = &baked;
    doc.bake(baked, &mut summary)?;
    if let Some((light, scene)) = ibl {
        doc.add_ibl(light, scene, &mut summary)?;
    }
    let copies = doc.images(plan.format, &plan.out_dir, plan.same_folder())?;
    let buffer = doc.consolidate(plan.bin_uri().as_deref())?;
    summary.bytes_added = doc.appended.len() as u64;
    summary.buffer_bytes = buffer.len() as u64;
    drop_empty_arrays(&mut doc.json);
    let json = serde_json::to_vec_pretty(&doc.json)
        .map_err(|e| Error::Internal(format!("serialising the output JSON: {e}")))?;
    let files = plan.files(&copies, json, buffer)?;
    crate::fsutil::commit(&files)?;
    summary.files = files.into_iter().map(|(p, _)| p).collect();
    Ok(summary)
}

/// The GLB container (glTF 2.0 §4.4): 12-byte header, JSON chunk padded with spaces, BIN chunk
/// (when `bin` is not empty) padded with zeros; every chunk 4-byte aligned. The one GLB writer
/// of shbake (also used for the generated sample and benchmark meshes).
pub fn glb(mut json: Vec<u8>, bin: &[u8]) -> Result<Vec<u8>> {
    while json.len() % 4 != 0 {
        json.push(b' ');
    }
    let bin_padded = bin.len().div_ceil(4) * 4;
    let total = 12 + 8 + json.len() + if bin.is_empty() { 0 } else { 8 + bin_padded };
    let total32 = u32::try_from(total)
        .map_err(|_| Error::Internal(format!("GLB of {total} bytes exceeds 4 GiB")))?;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total32.to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin_padded as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(bin);
        out.resize(total, 0);
    }
    Ok(out)
}

/// Per environment, the irradiance that lights each stored light value (spec eq. 25): its own
/// lights' E, zero for the lights of other environments.
#[must_use]
pub fn slot_irradiances(
    environments: &[Environment],
    slots: &[(usize, usize)],
) -> Vec<Vec<[f64; 3]>> {
    (0..environments.len())
        .map(|e| {
            slots
                .iter()
                .map(|&(se, j)| {
                    if se == e {
                        environments[se]
                            .lights
                            .get(j)
                            .map_or([0.0; 3], |l| l.irradiance)
                    } else {
                        [0.0; 3]
                    }
                })
                .collect()
        })
        .collect()
}

/// Values per vertex of the transfer (n² coefficients, times 3 for an RGB transfer: spec
/// eq. 13; then one per baked light), after checking that the transfer fits the placements and
/// environments.
fn coefficients_per_vertex(baked: &Baked) -> Result<usize> {
    let n = baked.transfer.bands;
    let channels = baked.transfer.channels;
    if n == 0 || !(channels == 1 || channels == 3) {
        return Err(Error::Internal(format!(
            "transfer with {n} bands and {channels} channels"
        )));
    }
    if baked.transfer.coeffs.len() != baked.placements.len() {
        return Err(Error::Internal(format!(
            "{} transfer vectors for {} placements",
            baked.transfer.coeffs.len(),
            baked.placements.len()
        )));
    }
    if baked.default_environment >= baked.environments.len() {
        return Err(Error::Internal(format!(
            "default environment {} of {}",
            baked.default_environment,
            baked.environments.len()
        )));
    }
    Ok(n * n * channels + baked.light_slots.len())
}

impl Doc<'_> {
    /// Steps 1 and 2 of [`write`], then the root extension.
    fn bake(&mut self, baked: &Baked, summary: &mut WriteSummary) -> Result<()> {
        let n2 = coefficients_per_vertex(baked)?;
        let sharing = instancing::decide(&self.json, baked, n2)?;
        self.apply_sharing(&sharing, baked, n2, summary)?;
        // Accessors/bufferViews referenced more than once may not be overwritten in place.
        let refs = self.reference_counts();
        let mut pass = primitive::Pass::default();
        let asset = self.asset;
        pass.orphans = crate::orphans::find(&asset.json, |i| {
            crate::scene::accessor::read_f32(asset, i).map(|d| d.data)
        })
        .into_iter()
        .map(|o| ((o.mesh, o.primitive), o.attributes))
        .collect();
        let mut baked_prims = BTreeSet::new();
        for (p, pl) in baked.placements.iter().enumerate() {
            if !sharing.writes[p] {
                continue; // Shares another node's baked mesh (step 1).
            }
            let mesh = sharing.target[&((pl.node, pl.instance), pl.mesh)];
            baked_prims.insert((mesh, pl.primitive));
            self.bake_primitive(baked, p, mesh, &refs, &mut pass, summary)?;
        }
        pass.once.finish(summary);
        warn_untouched(&self.json, &baked_prims, summary);
        self.add_root_extension(baked)
    }

    /// The root `EXT_sh_radiance_transfer` object and `extensionsUsed` (not
    /// `extensionsRequired`: the asset renders without it).
    fn add_root_extension(&mut self, baked: &Baked) -> Result<()> {
        let root = extension::Root {
            environments: baked.environments.clone(),
        };
        let root = serde_json::to_value(&root).map_err(|e| Error::Internal(e.to_string()))?;
        mark_used(&mut self.json, extension::NAME)?;
        let path = self.asset.path.clone();
        object_mut(&mut self.json, "extensions")
            .ok_or_else(|| Error::invalid_at(&path, "/extensions", "not an object"))?
            .insert(extension::NAME.into(), root);
        Ok(())
    }
}

/// Warns about primitives carrying an earlier bake that this one did not touch.
fn warn_untouched(json: &Value, baked: &BTreeSet<(usize, usize)>, summary: &mut WriteSummary) {
    for (m, mesh) in items(json, "meshes").enumerate() {
        for (i, prim) in items(mesh, "primitives").enumerate() {
            if !baked.contains(&(m, i))
                && prim
                    .get("extensions")
                    .and_then(|e| e.get(extension::NAME))
                    .is_some()
            {
                summary.warnings.push(format!(
                    "mesh {m} primitive {i}: keeps the coefficients of an earlier bake (its environment index now refers to this bake's environments)"
                ));
            }
        }
    }
}

/// Top-level arrays glTF requires to be absent rather than empty (glTF 2.0 JSON schema:
/// `minItems: 1`; the validator's EMPTY_ENTITY).
const NON_EMPTY_ARRAYS: [&str; 15] = [
    "extensionsUsed",
    "extensionsRequired",
    "accessors",
    "animations",
    "buffers",
    "bufferViews",
    "cameras",
    "images",
    "materials",
    "meshes",
    "nodes",
    "samplers",
    "scenes",
    "skins",
    "textures",
];

/// Removes every top-level array of [`NON_EMPTY_ARRAYS`] that is empty, whether the input had
/// it or an export step emptied it: an output never holds an empty entity glTF forbids.
fn drop_empty_arrays(json: &mut Value) {
    if let Some(root) = json.as_object_mut() {
        root.retain(|k, v| {
            !(NON_EMPTY_ARRAYS.contains(&k.as_str()) && v.as_array().is_some_and(Vec::is_empty))
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_numbers_round_trip() {
        for x in [0.1f32, 1.0, -0.0, 1e-10, 3.4028235e38, -0.28209479] {
            let v = doc::f32_number(x);
            let back: f32 = v.to_string().parse().unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{x} → {v}");
        }
    }

    #[test]
    fn glb_chunks_are_aligned_and_padded() {
        let g = glb(b"{\"a\":1}".to_vec(), &[1, 2, 3, 4, 5]).unwrap();
        assert_eq!(&g[0..4], b"glTF");
        assert_eq!(
            u32::from_le_bytes(g[8..12].try_into().unwrap()) as usize,
            g.len()
        );
        let jlen = u32::from_le_bytes(g[12..16].try_into().unwrap()) as usize;
        assert_eq!(jlen, 8);
        assert_eq!(&g[20..28], b"{\"a\":1} ");
        let blen = u32::from_le_bytes(g[28..32].try_into().unwrap()) as usize;
        assert_eq!(blen, 8);
        assert_eq!(&g[32..36], b"BIN\0");
        assert_eq!(&g[36..], &[1, 2, 3, 4, 5, 0, 0, 0]);
    }
}
