//! "light" mode (spec README, "Lights"): each light taken out of the default environment is
//! written as a `KHR_lights_punctual` directional light on a new root node of the baked scene,
//! so that the engine shades and shadows it in real time. [`Doc::strip_punctual`] removes the
//! lights an earlier bake wrote (marked [`LIGHT_MARKER`]) and hands their nodes back for reuse,
//! so that a re-bake changes no node index.

use super::doc::{items, mark_used, object_mut, Doc};
use super::{Baked, WriteSummary};
use crate::error::{Error, Result};
use crate::extension::LightsMode;
use glam::{DQuat, DVec3};
use serde_json::{Map, Value};

/// The glTF extension of the lights.
pub const NAME: &str = "KHR_lights_punctual";

/// `extras` key and value marking the lights and nodes shbake wrote.
pub const LIGHT_MARKER: (&str, &str) = ("shbake", "environment-light");

/// True when `v` carries the [`LIGHT_MARKER`] in its `extras`.
fn marked(v: &Value) -> bool {
    v.get("extras")
        .and_then(|e| e.get(LIGHT_MARKER.0))
        .and_then(Value::as_str)
        == Some(LIGHT_MARKER.1)
}

/// The rotation of a node whose −Z axis (a directional light's direction of travel,
/// `KHR_lights_punctual`) points from the light at `towards` into the scene: +Z → `towards`.
#[must_use]
pub fn node_rotation(towards: DVec3) -> DQuat {
    DQuat::from_rotation_arc(DVec3::Z, towards.normalize())
}

impl Doc<'_> {
    /// Re-bake: removes the marked lights of `KHR_lights_punctual` (renumbering the nodes'
    /// references to the others) and the light reference of the marked nodes. Returns those
    /// nodes, in index order, for [`Doc::add_punctual`] to reuse; the ones it does not reuse
    /// stay in the file as empty nodes, still in their scenes.
    pub(super) fn strip_punctual(&mut self, summary: &mut WriteSummary) -> Result<Vec<usize>> {
        let keep: Vec<bool> = self
            .json
            .get("extensions")
            .and_then(|e| e.get(NAME))
            .map(|e| items(e, "lights").map(|l| !marked(l)).collect())
            .unwrap_or_default();
        let map = super::buffers::renumber(&keep);
        let nodes = self
            .json
            .get_mut("nodes")
            .and_then(Value::as_array_mut)
            .map(std::mem::take)
            .unwrap_or_default();
        let mut reusable = Vec::new();
        let mut kept_nodes = Vec::with_capacity(nodes.len());
        for (i, mut node) in nodes.into_iter().enumerate() {
            if marked(&node) {
                reusable.push(i);
                if let Some(obj) = node.as_object_mut() {
                    if let Some(ext) = obj.get_mut("extensions").and_then(Value::as_object_mut) {
                        ext.shift_remove(NAME);
                        if ext.is_empty() {
                            obj.shift_remove("extensions");
                        }
                    }
                }
            } else if let Some(r) = node
                .get_mut("extensions")
                .and_then(|e| e.get_mut(NAME))
                .and_then(|e| e.get_mut("light"))
            {
                if let Some(new) = r
                    .as_u64()
                    .and_then(|l| map.get(l as usize).copied().flatten())
                {
                    *r = Value::from(new as u64);
                }
            }
            kept_nodes.push(node);
        }
        if let Some(n) = self.json.get_mut("nodes") {
            *n = Value::Array(kept_nodes);
        }
        if keep.iter().any(|k| !k) {
            let removed = keep.iter().filter(|k| !**k).count();
            if let Some(lights) = self
                .json
                .get_mut("extensions")
                .and_then(|e| e.get_mut(NAME))
                .and_then(|e| e.get_mut("lights"))
                .and_then(Value::as_array_mut)
            {
                let mut k = keep.iter();
                lights.retain(|_| *k.next().unwrap_or(&true));
            }
            summary.lights_removed = removed;
        }
        Ok(reusable)
    }

    /// "light" mode: writes every light of `baked`'s default environment as a marked
    /// `KHR_lights_punctual` directional light (colour E/max E, intensity max E: linear
    /// irradiance in the units of the coefficients) on a marked node (rotation
    /// [`node_rotation`]), reusing `reusable` nodes first and appending the rest to the root
    /// nodes of glTF scene `scene` (the default scene when `None`), and records each node in
    /// its light's `node`.
    pub(super) fn add_punctual(
        &mut self,
        baked: &mut Baked,
        reusable: Vec<usize>,
        scene: Option<usize>,
    ) -> Result<()> {
        let Some(env) = baked.environments.get_mut(baked.default_environment) else {
            return Ok(());
        };
        let lights: Vec<usize> = (0..env.lights.len())
            .filter(|&j| env.lights[j].mode == LightsMode::Light)
            .collect();
        if lights.is_empty() {
            self.drop_empty_punctual();
            return Ok(());
        }
        let path = self.asset.path.clone();
        let scene = super::doc::scene_or_default(&self.json, scene);
        let mut reusable = reusable.into_iter();
        for (k, &j) in lights.iter().enumerate() {
            let l = &env.lights[j];
            let e = l.irradiance;
            let m = e.iter().copied().fold(0.0f64, f64::max);
            let colour = if m > 0.0 {
                e.map(|c| (c / m).max(0.0))
            } else {
                [0.0; 3]
            };
            let light = serde_json::json!({
                "name": format!("{} light {k}", env.name),
                "type": "directional",
                "color": colour,
                "intensity": m,
                "extras": { LIGHT_MARKER.0: LIGHT_MARKER.1 },
            });
            let root = object_mut(&mut self.json, "extensions")
                .and_then(|ext| {
                    ext.entry(NAME)
                        .or_insert_with(|| Value::Object(Map::new()))
                        .as_object_mut()
                })
                .ok_or_else(|| {
                    Error::invalid_at(&path, format!("/extensions/{NAME}"), "not an object")
                })?;
            let arr = root
                .entry("lights")
                .or_insert_with(|| Value::Array(Vec::new()))
                .as_array_mut()
                .ok_or_else(|| {
                    Error::invalid_at(&path, format!("/extensions/{NAME}/lights"), "not an array")
                })?;
            arr.push(light);
            let light_index = arr.len() - 1;
            let q = node_rotation(DVec3::from_array(l.direction));
            let fields = serde_json::json!({
                "name": format!("{} light {k}", env.name),
                "rotation": [q.x, q.y, q.z, q.w],
                "extensions": { NAME: { "light": light_index } },
                "extras": { LIGHT_MARKER.0: LIGHT_MARKER.1 },
            });
            let node = match reusable.next() {
                Some(n) => {
                    let node = self
                        .json
                        .get_mut("nodes")
                        .and_then(|a| a.get_mut(n))
                        .ok_or_else(|| Error::Internal(format!("reused light node {n}")))?;
                    if let (Some(obj), Some(new)) = (node.as_object_mut(), fields.as_object()) {
                        for key in ["translation", "scale", "matrix"] {
                            obj.shift_remove(key);
                        }
                        for (key, v) in new {
                            if key == "extensions" {
                                let ext = obj
                                    .entry("extensions")
                                    .or_insert_with(|| Value::Object(Map::new()));
                                if let Some(ext) = ext.as_object_mut() {
                                    ext.insert(NAME.into(), v[NAME].clone());
                                }
                            } else {
                                obj.insert(key.clone(), v.clone());
                            }
                        }
                    }
                    n
                }
                None => {
                    let nodes = super::doc::array_mut(&mut self.json, "nodes")?;
                    nodes.push(fields);
                    let n = nodes.len() - 1;
                    match self.json.get_mut("scenes").and_then(|s| s.get_mut(scene)) {
                        Some(sc) => super::doc::array_mut(sc, "nodes")?.push(Value::from(n as u64)),
                        None => {
                            return Err(Error::invalid_at(
                                &path,
                                format!("/scenes/{scene}"),
                                "no such scene to hold the environment's lights",
                            ))
                        }
                    }
                    n
                }
            };
            env.lights[j].node = Some(node);
        }
        mark_used(&mut self.json, NAME)
    }

    /// Removes a `KHR_lights_punctual` root object whose light list a re-bake emptied, with
    /// its `extensionsUsed` entry when no node refers to it any more.
    fn drop_empty_punctual(&mut self) {
        let empty = self
            .json
            .get("extensions")
            .and_then(|e| e.get(NAME))
            .is_some_and(|e| items(e, "lights").next().is_none());
        if !empty {
            return;
        }
        let used = items(&self.json, "nodes")
            .any(|n| n.get("extensions").and_then(|e| e.get(NAME)).is_some());
        if used {
            return;
        }
        if let Some(ext) = self
            .json
            .get_mut("extensions")
            .and_then(Value::as_object_mut)
        {
            ext.shift_remove(NAME);
        }
        if let Some(u) = self
            .json
            .get_mut("extensionsUsed")
            .and_then(Value::as_array_mut)
        {
            u.retain(|e| e.as_str() != Some(NAME));
        }
    }
}
