//! Rewriting one baked primitive (step 2 of [`super::write`]): the SH attribute sets of an
//! earlier bake are removed, the primitive is de-indexed when it was unwelded, the new sets are
//! written over the old accessors in place when possible and appended otherwise, and the
//! primitive's `EXT_sh_radiance_transfer` object is written.

use super::doc::{float_min_max, object_mut, set_min_max, Doc, References};
use super::{unweld, Baked, WriteSummary};
use crate::error::{Error, Result};
use crate::extension;
use crate::pack::{self, Packed, Storage};
use crate::scene::Placement;
use serde_json::{Map, Value};

/// What the primitives of one bake share: the gather cache of de-indexing and the warnings
/// said once per bake.
#[derive(Debug, Default)]
pub(super) struct Pass<'m> {
    pub(super) cache: unweld::Cache<'m>,
    pub(super) once: OncePerBake,
    /// (mesh, primitive) of the input → its coefficient sets that lost their extension object
    /// ([`crate::orphans`]): replaced like an earlier bake's.
    pub(super) orphans: std::collections::HashMap<(usize, usize), Vec<String>>,
}

/// The warnings a bake says once, each naming the primitives it concerns: the packing's
/// engine-limit warnings ([`pack::limit_warnings`]) and the replacement of orphaned sets,
/// grouped by message, and the primitives past the target engine's TEXCOORD limit, which share
/// one warning ([`pack::Overflow::warning`]).
#[derive(Debug, Default)]
pub(super) struct OncePerBake {
    messages: Vec<(String, Vec<String>)>,
    overflows: Vec<pack::Overflow>,
    overflow_places: Vec<String>,
}

impl OncePerBake {
    fn add(&mut self, message: &str, place: String) {
        match self.messages.iter_mut().find(|(m, _)| m == message) {
            Some((_, places)) => places.push(place),
            None => self.messages.push((message.to_string(), vec![place])),
        }
    }

    /// One warning per message, in first-seen order, then the overflow warning:
    /// "mesh 0 primitive 0 (node 0): …" for one primitive, "4 primitives (mesh 0 …, mesh 1 …,
    /// mesh 2 … and 1 more): …" for several.
    pub(super) fn finish(self, summary: &mut WriteSummary) {
        let overflow = pack::Overflow::warning(&self.overflows).map(|m| (m, self.overflow_places));
        for (message, places) in self.messages.into_iter().chain(overflow) {
            let which = match places.as_slice() {
                [one] => one.clone(),
                all => {
                    let shown = all.iter().take(3).cloned().collect::<Vec<_>>().join(", ");
                    let more = match all.len() {
                        0..=3 => String::new(),
                        n => format!(" and {} more", n - 3),
                    };
                    format!("{} primitives ({shown}{more})", all.len())
                }
            };
            summary.warnings.push(format!("{which}: {message}"));
        }
    }
}

impl Doc<'_> {
    /// Writes placement `p` of `baked` into primitive `pl.primitive` of output mesh `mesh`.
    pub(super) fn bake_primitive<'m>(
        &mut self,
        baked: &Baked<'m>,
        p: usize,
        mesh: usize,
        refs: &References,
        pass: &mut Pass<'m>,
        summary: &mut WriteSummary,
    ) -> Result<()> {
        let placements: &'m [Placement] = baked.placements;
        let pl = &placements[p];
        let coeffs = &baked.transfer.coeffs[p];
        let t = baked.transfer;
        let pptr = format!("/meshes/{mesh}/primitives/{}", pl.primitive);
        check_coefficients(p, coeffs, pl.positions.len(), baked)?;
        let prim = self.json["meshes"][mesh]
            .get("primitives")
            .and_then(|a| a.get(pl.primitive))
            .filter(|v| v.is_object())
            .ok_or_else(|| Error::invalid_at(self.path(), pptr.clone(), "no such primitive"))?
            .clone();
        let mut attrs = prim
            .get("attributes")
            .and_then(Value::as_object)
            .cloned()
            .ok_or_else(|| {
                Error::invalid_at(self.path(), format!("{pptr}/attributes"), "missing")
            })?;
        let orphaned = pass.orphans.get(&(pl.mesh, pl.primitive));
        let old = drop_previous(&prim, &mut attrs, orphaned, mesh, pl.primitive, summary);
        if let Some(sets) = orphaned {
            pass.once.add(
                &format!(
                    "replaced coefficient sets that had lost their {} object instead of adding new ones beside them",
                    extension::NAME
                ),
                format!("mesh {mesh} primitive {} ({})", pl.primitive, sets.join(" ")),
            );
        }
        let mut new_prim = prim.as_object().cloned().unwrap_or_default();
        match &pl.unweld {
            None => self.check_vertex_count(p, &pptr, &attrs, pl.positions.len())?,
            Some(map) => {
                if map.len() != pl.positions.len() || map.len() % 3 != 0 {
                    return Err(Error::Internal(format!(
                        "placement {p}: unweld map of {} for {} vertices",
                        map.len(),
                        pl.positions.len()
                    )));
                }
                self.deindex(
                    &pptr,
                    &mut new_prim,
                    &mut attrs,
                    map,
                    &mut pass.cache,
                    summary,
                )?;
            }
        }
        let existing: Vec<&str> = attrs.keys().map(String::as_str).collect();
        let layout = pack::Layout {
            bands: t.bands,
            channels: t.channels,
            lights: baked.light_slots.len(),
            packing: baked.packing,
            storage: baked.storage,
            engine: baked.engine,
        };
        let packed = pack::pack_primitive(coeffs, pl.positions.len(), &layout, &existing)?;
        let place = format!("mesh {mesh} primitive {} (node {})", pl.primitive, pl.node);
        for w in &packed.warnings {
            pass.once.add(w, place.clone());
        }
        if let Some(o) = packed.overflow {
            pass.once.overflows.push(o);
            pass.once.overflow_places.push(place);
        }
        let is_copy = mesh != pl.mesh;
        self.write_attributes(&packed, &old, is_copy, refs, &mut attrs, summary)?;
        new_prim.insert("attributes".into(), Value::Object(attrs));
        let ext = serde_json::to_value(extension_object(baked, &packed))
            .map_err(|e| Error::Internal(e.to_string()))?;
        let mut wrapper = Value::Object(new_prim);
        object_mut(&mut wrapper, "extensions")
            .ok_or_else(|| {
                Error::invalid_at(self.path(), format!("{pptr}/extensions"), "not an object")
            })?
            .insert(extension::NAME.into(), ext);
        self.json["meshes"][mesh]["primitives"][pl.primitive] = wrapper;
        Ok(())
    }

    /// Without an unweld map, the primitive's POSITION must have one element per vertex.
    fn check_vertex_count(
        &self,
        p: usize,
        pptr: &str,
        attrs: &Map<String, Value>,
        vertices: usize,
    ) -> Result<()> {
        let pos = attrs.get("POSITION").and_then(Value::as_u64).and_then(|a| {
            self.json
                .get("accessors")
                .and_then(|x| x.get(a as usize))
                .and_then(|x| x.get("count"))
                .and_then(Value::as_u64)
        });
        if pos != Some(vertices as u64) {
            return Err(Error::Internal(format!(
                "placement {p}: {vertices} vertices, but {pptr} POSITION has {pos:?}"
            )));
        }
        Ok(())
    }

    /// Puts the attributes of `packed` into `attrs`: over an old SH accessor of `old` (same
    /// position) in place when it fits and nothing else uses it, appended otherwise.
    fn write_attributes(
        &mut self,
        packed: &Packed,
        old: &[usize],
        is_copy: bool,
        refs: &References,
        attrs: &mut Map<String, Value>,
        summary: &mut WriteSummary,
    ) -> Result<()> {
        for (j, name) in packed.names.iter().enumerate() {
            let reused = old.get(j).copied().filter(|&a| {
                let view = self
                    .json
                    .get("accessors")
                    .and_then(|x| x.get(a))
                    .and_then(|x| x.get("bufferView"))
                    .and_then(Value::as_u64)
                    .map(|v| v as usize);
                let shared = is_copy || refs.shared(a, view);
                self.overwrite(a, packed, j, shared)
            });
            let index = match reused {
                Some(a) => {
                    summary.accessors_reused += 1;
                    a
                }
                None => self.push_attribute(packed, j, summary)?,
            };
            attrs.insert(name.clone(), Value::from(index as u64));
        }
        if !is_copy {
            // Old SH accessors this primitive no longer uses (a copy's stay with the original).
            summary.accessors_orphaned += old
                .iter()
                .filter(|&&a| !attrs.values().any(|v| v.as_u64() == Some(a as u64)))
                .count();
        }
        Ok(())
    }

    /// Writes attribute `j` of `packed` over old accessor `index` when it is a dense, unshared
    /// accessor of the same component type, normalization, type and count whose bufferView
    /// holds exactly its elements; returns success.
    fn overwrite(&mut self, index: usize, packed: &Packed, j: usize, shared: bool) -> bool {
        let (Some(data), Some(bytes)) = (packed.data.get(j), packed.bytes.get(j)) else {
            return false;
        };
        let (packing, storage) = (packed.packing, packed.storage);
        if shared {
            return false;
        }
        let c = packing.components();
        let Some(acc) = self.json.get("accessors").and_then(|a| a.get(index)) else {
            return false;
        };
        let normalized = storage != Storage::F32;
        let ok = acc.get("componentType").and_then(Value::as_u64) == Some(storage.component_type())
            && acc.get("type").and_then(Value::as_str) == Some(packing.accessor_type())
            && acc.get("count").and_then(Value::as_u64) == Some((data.len() / c) as u64)
            && acc.get("sparse").is_none()
            && acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) == 0
            && (acc.get("normalized").and_then(Value::as_bool) == Some(true)) == normalized;
        let Some(view) = acc.get("bufferView").and_then(Value::as_u64) else {
            return false;
        };
        let Some(bv) = self
            .json
            .get("bufferViews")
            .and_then(|a| a.get(view as usize))
        else {
            return false;
        };
        let len = bytes.len();
        let stride = storage.element_stride(packing);
        let stride_ok = match bv.get("byteStride") {
            None => stride == c * storage.component_bytes(),
            Some(s) => s.as_u64() == Some(stride as u64),
        };
        let (Some(buffer), Some(offset)) = (
            bv.get("buffer").and_then(Value::as_u64),
            Some(bv.get("byteOffset").map_or(Some(0), Value::as_u64)).flatten(),
        ) else {
            return false;
        };
        let ok =
            ok && stride_ok && bv.get("byteLength").and_then(Value::as_u64) == Some(len as u64);
        let (buffer, offset) = (buffer as usize, offset as usize);
        let Some(dst) = self
            .buffers
            .get_mut(buffer)
            .and_then(|b| b.get_mut(offset..offset.saturating_add(len)))
        else {
            return false;
        };
        if !ok {
            return false;
        }
        dst.copy_from_slice(bytes);
        if let Some(acc) = self
            .json
            .get_mut("accessors")
            .and_then(|a| a.get_mut(index))
            .and_then(Value::as_object_mut)
        {
            set_min_max(acc, float_min_max(data, c).filter(|_| !normalized));
        }
        true
    }
}

/// Placement `p`'s values: `vertices` × (channels·n² + lights) finite values.
fn check_coefficients(p: usize, coeffs: &[f32], vertices: usize, baked: &Baked) -> Result<()> {
    let t = baked.transfer;
    let n2 = t.bands * t.bands * t.channels + baked.light_slots.len();
    if coeffs.len() != vertices * n2 {
        return Err(Error::Internal(format!(
            "placement {p}: {} coefficients for {vertices} vertices × {n2}",
            coeffs.len()
        )));
    }
    if let Some(bad) = coeffs.iter().position(|g| !g.is_finite()) {
        return Err(Error::Internal(format!(
            "placement {p}: coefficient {bad} is not finite"
        )));
    }
    Ok(())
}

/// Re-bake: removes from `attrs` the attributes an earlier bake listed in the primitive's
/// extension object, or the `orphaned` sets of an earlier bake whose object a tool dropped;
/// returns their accessors, in list order.
fn drop_previous(
    prim: &Value,
    attrs: &mut Map<String, Value>,
    orphaned: Option<&Vec<String>>,
    mesh: usize,
    primitive: usize,
    summary: &mut WriteSummary,
) -> Vec<usize> {
    let mut old: Vec<usize> = Vec::new();
    let Some(ext) = prim.get("extensions").and_then(|e| e.get(extension::NAME)) else {
        for name in orphaned.into_iter().flatten() {
            if let Some(a) = attrs.shift_remove(name).and_then(|v| v.as_u64()) {
                old.push(a as usize);
            }
        }
        return old;
    };
    match ext.get("attributes").and_then(Value::as_array) {
        Some(list) => {
            for name in list.iter().filter_map(Value::as_str) {
                if let Some(a) = attrs.shift_remove(name).and_then(|v| v.as_u64()) {
                    old.push(a as usize);
                }
            }
        }
        None => summary.warnings.push(format!(
            "mesh {mesh} primitive {primitive}: earlier {} object has no attribute list; its attributes were kept",
            extension::NAME
        )),
    }
    old
}

/// The primitive's `EXT_sh_radiance_transfer` object (spec README, "Primitive").
fn extension_object(baked: &Baked, packed: &Packed) -> extension::Primitive {
    let channels = baked.transfer.channels;
    extension::Primitive {
        transfer: baked.kind,
        bands: baked.transfer.bands,
        packing: baked.packing,
        attributes: packed.names.clone(),
        environment: baked.default_environment,
        samples: baked.samples,
        channels: (channels == 3).then_some(3),
        bounces: baked
            .transfer
            .interreflection
            .as_ref()
            .map(|ir| ir.bounces.len().saturating_sub(1)),
        quantization: packed
            .quantization
            .as_ref()
            .map(|q| extension::Quantization {
                component_type: q.storage.component_type(),
                offset: q.offset.clone(),
                scale: q.scale.clone(),
            }),
        sampler: baked.sampler,
        importance: baked.importance,
        seed: baked.seed,
        lights: light_slots(baked, packed),
    }
}

/// Where each baked light's value sits: value channels·n² + k of the packing rule.
fn light_slots(baked: &Baked, packed: &Packed) -> Vec<extension::LightSlot> {
    let t = baked.transfer;
    let first = t.channels * t.bands * t.bands;
    let c = packed.packing.components();
    baked
        .light_slots
        .iter()
        .enumerate()
        .filter_map(|(k, &(environment, light))| {
            let value = first + k;
            Some(extension::LightSlot {
                attribute: packed.names.get(value / c)?.clone(),
                component: value % c,
                environment,
                light,
            })
        })
        .collect()
}
