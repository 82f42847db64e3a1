//! `EXT_lights_image_based` compatibility output (spec README, "EXT_lights_image_based
//! compatibility"): [`Doc::add_ibl`] writes the light, [`Doc::strip_ibl`] removes the one an
//! earlier bake wrote (step 0 of [`super::write`]).

use super::buffers::{count_key, remap_key, renumber};
use super::doc::{array_len, array_mut, items, mark_used, object_mut, Doc};
use super::{WriteSummary, IBL_MARKER};
use crate::env::ibl::{self, Ibl};
use crate::error::{Error, Result};
use serde_json::{Map, Value};
use std::collections::{BTreeSet, HashMap};

/// True when `v` carries the [`IBL_MARKER`] in its `extras`.
fn marked(v: &Value) -> bool {
    v.get("extras")
        .and_then(|e| e.get(IBL_MARKER.0))
        .and_then(Value::as_str)
        == Some(IBL_MARKER.1)
}

/// The image indices of a light's `specularImages`.
fn image_refs(light: &Value) -> Vec<usize> {
    items(light, "specularImages")
        .flat_map(|mip| mip.as_array().into_iter().flatten())
        .filter_map(Value::as_u64)
        .map(|i| i as usize)
        .collect()
}

/// Encodes one RGBD face as an RGBA PNG; returns the bytes and the number of clamped texels.
fn face_png(face: &[[f32; 3]], side: usize) -> Result<(Vec<u8>, usize)> {
    let (rgba, clamped) = ibl::rgbd_face(face);
    let side = u32::try_from(side).map_err(|_| Error::Internal("cube size".into()))?;
    let mut png_bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut png_bytes, side, side);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()
        .and_then(|mut w| w.write_image_data(&rgba))
        .map_err(|e| Error::Internal(format!("encoding a cube face: {e}")))?;
    Ok((png_bytes, clamped))
}

impl Doc<'_> {
    /// Writes `light`: every face of every mip as an RGBD PNG image in a new bufferView, the
    /// light appended to the root extension's `lights`, referenced by glTF scene `scene` (the
    /// default scene when `None`), and the extension added to `extensionsUsed` only. The light
    /// and its images carry `extras.shbake = "ibl-compat"` ([`IBL_MARKER`]) so that a re-bake
    /// replaces them ([`Doc::strip_ibl`]); other lights and images are kept.
    pub(super) fn add_ibl(
        &mut self,
        light: &Ibl,
        scene: Option<usize>,
        summary: &mut WriteSummary,
    ) -> Result<()> {
        let mips = self.push_specular_images(light, summary)?;
        let size = light.levels.first().map_or(0, |l| l.cube.size);
        let value = serde_json::json!({
            "name": light.name,
            "rotation": light.rotation,
            "intensity": light.intensity,
            "irradianceCoefficients": light.irradiance,
            "specularImageSize": size,
            "specularImages": mips,
            "extras": { IBL_MARKER.0: IBL_MARKER.1 },
        });
        let light_index = self.push_light(value)?;
        let scene = super::doc::scene_or_default(&self.json, scene);
        let path = self.asset.path.clone();
        match self.json.get_mut("scenes").and_then(|s| s.get_mut(scene)) {
            Some(sc) => {
                object_mut(sc, "extensions")
                    .ok_or_else(|| {
                        Error::invalid_at(
                            &path,
                            format!("/scenes/{scene}/extensions"),
                            "not an object",
                        )
                    })?
                    .insert(
                        ibl::NAME.into(),
                        serde_json::json!({ "light": light_index }),
                    );
            }
            None => summary.warnings.push(format!(
                "{}: the asset has no scene {scene} to reference the light",
                ibl::NAME
            )),
        }
        mark_used(&mut self.json, ibl::NAME)
    }

    /// Appends every face of every mip of `light` as a marked PNG image; returns the
    /// `specularImages` array (per mip, the six image indices).
    fn push_specular_images(
        &mut self,
        light: &Ibl,
        summary: &mut WriteSummary,
    ) -> Result<Vec<Value>> {
        let mut clamped = 0;
        let mut mips = Vec::with_capacity(light.levels.len());
        for (k, level) in light.levels.iter().enumerate() {
            let mut faces = Vec::with_capacity(6);
            for (f, face) in level.cube.faces.iter().enumerate() {
                let (png_bytes, c) = face_png(face, level.cube.size)?;
                clamped += c;
                let view = self.push_view(&png_bytes, None, None)?;
                let images = array_mut(&mut self.json, "images")?;
                images.push(serde_json::json!({
                    "bufferView": view,
                    "mimeType": "image/png",
                    "name": format!("{} {} mip {k} face {f}", ibl::NAME, light.name),
                    "extras": { IBL_MARKER.0: IBL_MARKER.1 },
                }));
                faces.push(Value::from((images.len() - 1) as u64));
            }
            mips.push(Value::Array(faces));
        }
        if clamped > 0 {
            summary.warnings.push(format!(
                "{}: {clamped} specular cube texels exceed the RGBD range {} and were clamped (the irradiance coefficients are exact)",
                ibl::NAME,
                ibl::RGBD_MAX
            ));
        }
        Ok(mips)
    }

    /// Appends `light` to the root extension's `lights`; returns its index.
    fn push_light(&mut self, light: Value) -> Result<usize> {
        let path = self.asset.path.clone();
        let ext = object_mut(&mut self.json, "extensions")
            .ok_or_else(|| Error::invalid_at(&path, "/extensions", "not an object"))?
            .entry(ibl::NAME)
            .or_insert_with(|| Value::Object(Map::new()));
        let lights_ptr = format!("/extensions/{}/lights", ibl::NAME);
        let lights = ext
            .as_object_mut()
            .ok_or_else(|| Error::invalid_at(&path, &lights_ptr, "the extension is not an object"))?
            .entry("lights")
            .or_insert_with(|| Value::Array(Vec::new()))
            .as_array_mut()
            .ok_or_else(|| Error::invalid_at(&path, &lights_ptr, "not an array"))?;
        lights.push(light);
        Ok(lights.len() - 1)
    }

    /// Re-bake: removes the `EXT_lights_image_based` lights an earlier shbake bake wrote
    /// (marked [`IBL_MARKER`]), whether or not this bake writes a new one, so lights never
    /// stack and a light derived from an old environment never outlives it. Their marked images
    /// that nothing else uses are removed, then the bufferViews only those images used, and the
    /// views' bytes are cut from the buffer ([`Doc::cuts`]); references to lights (scenes),
    /// images (textures, texture extensions' `source`, remaining lights) and bufferViews
    /// (every `bufferView` key) are renumbered. Unmarked lights and images are kept as they are.
    pub(super) fn strip_ibl(&mut self, summary: &mut WriteSummary) -> Result<()> {
        let Some(keep_light) = lights_to_keep(&self.json) else {
            return Ok(());
        };
        let remove_image = images_to_remove(&self.json, &keep_light);
        let keep_image: Vec<bool> = remove_image.iter().map(|r| !r).collect();
        let image_map = renumber(&keep_image);
        remove_lights(&mut self.json, &keep_light, &image_map);
        remap_scene_lights(&mut self.json, &renumber(&keep_light));
        drop_unused_extension(&mut self.json);
        let freed_views = remove_images(&mut self.json, &keep_image, &image_map);

        // BufferViews only the removed images used; their bytes are cut from the buffer.
        let mut counts: HashMap<usize, usize> = HashMap::new();
        count_key(&self.json, "bufferView", &mut counts);
        let remove_view: Vec<bool> = (0..array_len(&self.json, "bufferViews"))
            .map(|v| freed_views.contains(&v) && counts.get(&v).copied().unwrap_or(0) == 0)
            .collect();
        // Extensions that refer to bufferViews by keys other than `bufferView`.
        let other_keys = [
            "EXT_structural_metadata",
            "EXT_meshopt_compression",
            "KHR_meshopt_compression",
        ]
        .iter()
        .any(|x| items(&self.json, "extensionsUsed").any(|e| e.as_str() == Some(x)));
        let removed_views = if other_keys {
            summary.warnings.push(format!(
                "{}: the bufferViews of the earlier bake's light images stay in the file, unused (an extension of the asset may refer to bufferViews)",
                ibl::NAME
            ));
            0
        } else {
            self.drop_views(&remove_view)?
        };
        summary.ibl_removed = (
            keep_light.iter().filter(|&&k| !k).count(),
            remove_image.iter().filter(|&&r| r).count(),
            removed_views,
        );
        Ok(())
    }
}

/// Per root light, whether it is kept (not marked); `None` when no light is marked.
fn lights_to_keep(json: &Value) -> Option<Vec<bool>> {
    let lights = json
        .get("extensions")
        .and_then(|e| e.get(ibl::NAME))
        .and_then(|e| e.get("lights"))
        .and_then(Value::as_array)?;
    let keep: Vec<bool> = lights.iter().map(|l| !marked(l)).collect();
    (!keep.iter().all(|&k| k)).then_some(keep)
}

/// Per image, whether it goes: marked, used by a removed light and by nothing else (kept
/// lights, textures, texture extensions' `source`).
fn images_to_remove(json: &Value, keep_light: &[bool]) -> Vec<bool> {
    let mut candidates: BTreeSet<usize> = BTreeSet::new();
    let mut still_used: BTreeSet<usize> = BTreeSet::new();
    let lights: Vec<&Value> = json
        .get("extensions")
        .and_then(|e| e.get(ibl::NAME))
        .map(|e| items(e, "lights").collect())
        .unwrap_or_default();
    for (l, &keep) in lights.iter().zip(keep_light) {
        if keep {
            still_used.extend(image_refs(l));
        } else {
            candidates.extend(image_refs(l));
        }
    }
    for t in items(json, "textures") {
        still_used.extend(t.get("source").and_then(Value::as_u64).map(|i| i as usize));
        for (_, e) in t
            .get("extensions")
            .and_then(Value::as_object)
            .into_iter()
            .flatten()
        {
            still_used.extend(e.get("source").and_then(Value::as_u64).map(|i| i as usize));
        }
    }
    (0..array_len(json, "images"))
        .map(|i| candidates.contains(&i) && !still_used.contains(&i) && marked(&json["images"][i]))
        .collect()
}

/// Removes the root lights not kept, renumbers the kept ones' images, and drops `lights` and
/// the root extension object when they end up empty.
fn remove_lights(json: &mut Value, keep_light: &[bool], image_map: &[Option<usize>]) {
    let Some(ext) = json
        .get_mut("extensions")
        .and_then(|e| e.get_mut(ibl::NAME))
        .and_then(Value::as_object_mut)
    else {
        return;
    };
    let mut lights_left = 0;
    if let Some(lights) = ext.get_mut("lights").and_then(Value::as_array_mut) {
        let mut k = 0;
        lights.retain(|_| {
            k += 1;
            keep_light[k - 1]
        });
        for l in lights.iter_mut() {
            remap_images(l, image_map);
        }
        lights_left = lights.len();
    }
    if lights_left == 0 {
        ext.shift_remove("lights");
    }
    if ext.is_empty() {
        if let Some(root) = json.get_mut("extensions").and_then(Value::as_object_mut) {
            root.shift_remove(ibl::NAME);
        }
    }
}

/// Renumbers (or removes) every scene's light reference by `light_map`, dropping objects that
/// end up empty. An index out of range (invalid input) is left as it was.
fn remap_scene_lights(json: &mut Value, light_map: &[Option<usize>]) {
    let scenes = json.get_mut("scenes").and_then(Value::as_array_mut);
    for sc in scenes.into_iter().flatten() {
        let Some(exts) = sc.get_mut("extensions").and_then(Value::as_object_mut) else {
            continue;
        };
        let Some(e) = exts.get_mut(ibl::NAME).and_then(Value::as_object_mut) else {
            continue;
        };
        if let Some(l) = e.get("light").and_then(Value::as_u64).map(|l| l as usize) {
            match light_map.get(l) {
                Some(Some(n)) if *n != l => {
                    e.insert("light".into(), Value::from(*n as u64));
                }
                Some(None) => {
                    e.shift_remove("light");
                }
                _ => {}
            }
        }
        if e.is_empty() {
            exts.shift_remove(ibl::NAME);
        }
        if exts.is_empty() {
            if let Some(o) = sc.as_object_mut() {
                o.shift_remove("extensions");
            }
        }
    }
}

/// Removes the extension from `extensionsUsed` when neither the root nor a scene uses it.
fn drop_unused_extension(json: &mut Value) {
    let referenced = json
        .get("extensions")
        .and_then(|e| e.get(ibl::NAME))
        .is_some()
        || items(json, "scenes").any(|sc| {
            sc.get("extensions")
                .and_then(|e| e.get(ibl::NAME))
                .is_some()
        });
    if !referenced {
        if let Some(used) = json.get_mut("extensionsUsed").and_then(Value::as_array_mut) {
            used.retain(|e| e.as_str() != Some(ibl::NAME));
        }
    }
}

/// Removes the images not kept and renumbers the textures' references (also in texture
/// extensions); drops an emptied `images`. Returns the bufferViews the removed images used.
fn remove_images(
    json: &mut Value,
    keep_image: &[bool],
    image_map: &[Option<usize>],
) -> BTreeSet<usize> {
    let had_images = array_len(json, "images") > 0;
    let mut freed_views: BTreeSet<usize> = BTreeSet::new();
    if let Some(imgs) = json.get_mut("images").and_then(Value::as_array_mut) {
        let mut k = 0;
        imgs.retain(|im| {
            k += 1;
            if !keep_image[k - 1] {
                freed_views.extend(
                    im.get("bufferView")
                        .and_then(Value::as_u64)
                        .map(|v| v as usize),
                );
            }
            keep_image[k - 1]
        });
    }
    let textures = json.get_mut("textures").and_then(Value::as_array_mut);
    for t in textures.into_iter().flatten() {
        remap_key(t, "source", image_map);
        if let Some(exts) = t.get_mut("extensions").and_then(Value::as_object_mut) {
            for (_, e) in exts.iter_mut() {
                remap_key(e, "source", image_map);
            }
        }
    }
    let emptied = json
        .get("images")
        .and_then(Value::as_array)
        .is_some_and(Vec::is_empty);
    if had_images && emptied {
        if let Some(root) = json.as_object_mut() {
            root.shift_remove("images");
        }
    }
    freed_views
}

/// Renumbers the image indices of a light's `specularImages`.
fn remap_images(light: &mut Value, map: &[Option<usize>]) {
    for mip in light
        .get_mut("specularImages")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        for f in mip.as_array_mut().into_iter().flatten() {
            if let Some(Some(n)) = f.as_u64().and_then(|i| map.get(i as usize)) {
                if f.as_u64() != Some(*n as u64) {
                    *f = Value::from(*n as u64);
                }
            }
        }
    }
}
