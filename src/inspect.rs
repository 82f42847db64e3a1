//! `shbake inspect`: a stable, human-readable (or JSON) summary of a baked asset, suitable as a
//! git textconv driver.
//!
//! [`summarize`] reads only the glTF JSON and, through a caller-supplied accessor decoder, the SH
//! attributes listed by each primitive's `EXT_sh_radiance_transfer` object. Numbers are rendered
//! with a fixed precision ([`DIGITS`] decimals) so that re-bakes give small, readable diffs.

use crate::error::Result;
use crate::extension::{self, Named};
use crate::math::sh;
use serde_json::{Map, Number, Value};

/// Decimals of every rendered coefficient statistic.
pub const DIGITS: usize = 6;

/// One environment of the root extension.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvironmentSummary {
    pub name: String,
    pub source: String,
    pub bands: usize,
    /// Rotation applied before projection, unit quaternion [x, y, z, w].
    pub rotation: [f64; 4],
    /// Deringing window (kind, parameter), if one was applied.
    pub window: Option<(String, f64)>,
    /// Every RGB coefficient, in index order.
    pub coefficients: Vec<[f64; 3]>,
    /// Lights taken out of the map (spec "Lights").
    pub lights: Vec<extension::Light>,
}

impl EnvironmentSummary {
    /// RGB of L_0 (the band-0, DC coefficient), if present.
    #[must_use]
    pub fn band0(&self) -> Option<[f64; 3]> {
        self.coefficients.first().copied()
    }
}

/// min/max/mean of one coefficient over a primitive's vertices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoefficientStats {
    pub min: f64,
    pub max: f64,
    pub mean: f64,
}

/// One baked primitive.
#[derive(Debug, Clone, PartialEq)]
pub struct PrimitiveSummary {
    pub mesh: usize,
    pub mesh_name: Option<String>,
    pub primitive: usize,
    pub transfer: String,
    pub bands: usize,
    /// Values per coefficient: 1, or 3 for an RGB (interreflected, coloured) transfer.
    pub channels: usize,
    pub packing: String,
    pub attributes: Vec<String>,
    pub environment: Option<usize>,
    pub samples: Option<usize>,
    /// The informative and storage fields: point set, warp, bounces, quantized component type.
    pub sampler: Option<String>,
    pub importance: Option<String>,
    /// Ray-traced transfers: the bake's seed.
    pub seed: Option<u64>,
    pub bounces: Option<usize>,
    pub quantization: Option<u64>,
    /// Vertex count of the SH attributes (0 when they could not be read).
    pub vertices: usize,
    /// Statistics per coefficient, in index order (empty when they could not be read).
    pub coefficients: Vec<CoefficientStats>,
    /// Why the coefficients could not be read, if so.
    pub error: Option<String>,
}

/// Everything `inspect` shows.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Summary {
    /// True when the asset declares the extension in `extensionsUsed`.
    pub declared: bool,
    pub environments: Vec<EnvironmentSummary>,
    pub primitives: Vec<PrimitiveSummary>,
    /// Why the root object could not be read, if so.
    pub error: Option<String>,
    /// A hash of the asset's bytes ([`content_hash`]), so that a change the summary does not
    /// show (a material, a node, a texture) still changes the text.
    pub content: Option<u64>,
    /// Coefficient sets that lost their extension object ([`crate::orphans`]).
    pub orphans: Vec<crate::orphans::Orphan>,
}

/// FNV-1a (64-bit) of `parts` in order, each preceded by its length: a change detector for the
/// textconv (not a cryptographic hash).
#[must_use]
pub fn content_hash<'a>(parts: impl IntoIterator<Item = &'a [u8]>) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut h = OFFSET;
    for part in parts {
        for b in (part.len() as u64).to_le_bytes().iter().chain(part) {
            h ^= u64::from(*b);
            h = h.wrapping_mul(PRIME);
        }
    }
    h
}

/// Summarises the `EXT_sh_radiance_transfer` content of a glTF document, read through
/// [`extension::read_root`] and [`extension::read_primitive`]. `read_accessor(i)` decodes
/// accessor i element-major as f32 (e.g. `scene::accessor::read_f32(..).data`). Never fails:
/// an object that does not match the schema is reported in [`Summary::error`] or
/// [`PrimitiveSummary::error`], with "?" for what could not be read.
pub fn summarize(json: &Value, read_accessor: impl Fn(usize) -> Result<Vec<f32>>) -> Summary {
    let (environments, error) = match extension::read_root(json) {
        Ok(root) => (
            root.map(|r| r.environments)
                .unwrap_or_default()
                .into_iter()
                .map(|e| EnvironmentSummary {
                    name: e.name,
                    source: e.source,
                    bands: e.bands,
                    rotation: e.rotation,
                    window: e.window.map(|w| (w.kind.name().to_string(), w.parameter)),
                    coefficients: e.coefficients,
                    lights: e.lights,
                })
                .collect(),
            None,
        ),
        Err(e) => (Vec::new(), Some(format!("root object: {e}"))),
    };
    let mut primitives = Vec::new();
    let meshes = json.get("meshes").and_then(Value::as_array);
    for (m, mesh) in meshes.into_iter().flatten().enumerate() {
        let prims = mesh.get("primitives").and_then(Value::as_array);
        for (p, prim) in prims.into_iter().flatten().enumerate() {
            let mut s = PrimitiveSummary {
                mesh: m,
                mesh_name: mesh.get("name").and_then(Value::as_str).map(str::to_string),
                primitive: p,
                transfer: "?".into(),
                bands: 0,
                channels: 1,
                packing: "?".into(),
                attributes: Vec::new(),
                environment: None,
                samples: None,
                sampler: None,
                importance: None,
                seed: None,
                bounces: None,
                quantization: None,
                vertices: 0,
                coefficients: Vec::new(),
                error: None,
            };
            match extension::read_primitive(prim) {
                Ok(None) => continue,
                Ok(Some(ext)) => {
                    s.transfer = ext.transfer.name().into();
                    s.bands = ext.bands;
                    s.channels = ext.channels.unwrap_or(1);
                    s.packing = ext.packing.name().into();
                    s.attributes.clone_from(&ext.attributes);
                    s.environment = Some(ext.environment);
                    s.samples = Some(ext.samples);
                    s.sampler = ext.sampler.map(|v| v.name().to_string());
                    s.importance = ext.importance.map(|v| v.name().to_string());
                    s.seed = ext.seed;
                    s.bounces = ext.bounces;
                    s.quantization = ext.quantization.as_ref().map(|q| q.component_type);
                    match statistics(prim, &ext, &read_accessor) {
                        Ok((vertices, stats)) => {
                            s.vertices = vertices;
                            s.coefficients = stats;
                        }
                        Err(e) => s.error = Some(e),
                    }
                }
                Err(e) => s.error = Some(e),
            }
            primitives.push(s);
        }
    }
    Summary {
        declared: extension::declared(json),
        environments,
        primitives,
        error,
        content: None,
        orphans: crate::orphans::find(json, &read_accessor),
    }
}

/// Reads the SH coefficients a primitive's extension object `ext` lists (`bands`, `channels`,
/// `packing`, `attributes`) back into vertex-major `channels`·n² f32 per vertex — the inverse of
/// [`crate::pack::pack`]. A primitive with a `quantization` record is dequantized (spec eq. 15):
/// `read_accessor` returns the normalized values q ∈ [0, 1] and g = offset + scale·q.
/// Returns (vertex count, coefficients).
///
/// # Errors
/// Why the attributes do not hold what `ext` describes.
pub fn read_coefficients(
    prim: &Value,
    ext: &extension::Primitive,
    read_accessor: &impl Fn(usize) -> Result<Vec<f32>>,
) -> std::result::Result<(usize, Vec<f32>), String> {
    let (bands, packing, attributes) = (ext.bands, ext.packing, &ext.attributes);
    let channels = ext.channels.unwrap_or(1);
    let c = packing.components();
    if !(channels == 1 || channels == 3) {
        return Err(format!("channels must be 1 or 3, not {channels}"));
    }
    let coeffs_per_vertex = sh::num_coeffs(bands) * channels;
    let n2 = coeffs_per_vertex + ext.lights.len();
    if coeffs_per_vertex == 0 || packing.attribute_count(n2) != attributes.len() {
        let rgb = if channels == 3 { " × 3 channels" } else { "" };
        let lights = match ext.lights.len() {
            0 => String::new(),
            k => format!(" and {k} baked light(s)"),
        };
        return Err(format!(
            "{bands} bands{rgb}{lights} need {} {} attributes, the extension lists {}",
            packing.attribute_count(n2),
            packing.name(),
            attributes.len()
        ));
    }
    // A baked light's value follows the coefficients in the packing rule (spec eq. 24).
    for (k, slot) in ext.lights.iter().enumerate() {
        let value = coeffs_per_vertex + k;
        let (name, component) = (&attributes[value / c], value % c);
        if slot.attribute != *name || slot.component != component {
            return Err(format!(
                "lights[{k}] names {} component {}, but value {value} of the packing rule is {name} component {component}",
                slot.attribute, slot.component
            ));
        }
    }
    let mut data = Vec::with_capacity(attributes.len());
    let mut vertices = None;
    for name in attributes {
        let index = prim
            .get("attributes")
            .and_then(|a| a.get(name))
            .and_then(Value::as_u64)
            .and_then(|n| usize::try_from(n).ok())
            .ok_or_else(|| format!("attribute {name} is missing"))?;
        let d = read_accessor(index).map_err(|e| format!("attribute {name}: {e}"))?;
        if d.len() % c != 0 {
            return Err(format!(
                "attribute {name}: {} values is not a multiple of {c}",
                d.len()
            ));
        }
        let n = d.len() / c;
        if *vertices.get_or_insert(n) != n {
            return Err(format!(
                "attribute {name} has {n} vertices, not {}",
                vertices.unwrap_or(0)
            ));
        }
        data.push(d);
    }
    let vertices = vertices.unwrap_or(0);
    let mut coeffs = vec![0.0f32; vertices * n2];
    for (v, out) in coeffs.chunks_exact_mut(n2).enumerate() {
        for (i, g) in out.iter_mut().enumerate() {
            *g = data[i / c][v * c + i % c];
        }
    }
    match ext
        .quantization
        .as_ref()
        .map(|q| quantization(q, n2))
        .transpose()?
    {
        Some(q) => Ok((vertices, q.apply(&coeffs))),
        None => Ok((vertices, coeffs)),
    }
}

/// The primitive's `quantization` record (spec eq. 15), checked: a 5121/5123 component type
/// and `n2` finite offsets and non-negative finite scales.
fn quantization(
    q: &extension::Quantization,
    n2: usize,
) -> std::result::Result<crate::pack::Quantization, String> {
    let storage = crate::pack::Storage::from_component_type(q.component_type)
        .filter(|s| *s != crate::pack::Storage::F32)
        .ok_or_else(|| {
            format!(
                "quantization: componentType {} is not 5121 or 5123",
                q.component_type
            )
        })?;
    if q.offset.len() != n2 || q.scale.len() != n2 {
        return Err(format!(
            "quantization: {} offsets and {} scales for {n2} values per vertex",
            q.offset.len(),
            q.scale.len()
        ));
    }
    if q.offset.iter().any(|o| !o.is_finite())
        || q.scale.iter().any(|s| !(s.is_finite() && *s >= 0.0))
    {
        return Err("quantization: offsets must be finite and scales finite and ≥ 0".into());
    }
    Ok(crate::pack::Quantization {
        storage,
        offset: q.offset.clone(),
        scale: q.scale.clone(),
    })
}

/// Vertex count and per-coefficient statistics of one primitive.
fn statistics(
    prim: &Value,
    ext: &extension::Primitive,
    read_accessor: &impl Fn(usize) -> Result<Vec<f32>>,
) -> std::result::Result<(usize, Vec<CoefficientStats>), String> {
    let (vertices, coeffs) = read_coefficients(prim, ext, read_accessor)?;
    let n2 = sh::num_coeffs(ext.bands) * ext.channels.unwrap_or(1);
    let stride = n2 + ext.lights.len();
    let stats = (0..n2)
        .map(|i| {
            let mut st = CoefficientStats {
                min: f64::INFINITY,
                max: f64::NEG_INFINITY,
                mean: 0.0,
            };
            for v in 0..vertices {
                let x = f64::from(coeffs[v * stride + i]);
                st.min = st.min.min(x);
                st.max = st.max.max(x);
                st.mean += x;
            }
            if vertices == 0 {
                st = CoefficientStats {
                    min: 0.0,
                    max: 0.0,
                    mean: 0.0,
                };
            } else {
                st.mean /= vertices as f64;
            }
            st
        })
        .collect();
    Ok((vertices, stats))
}

/// `x` with [`DIGITS`] decimals; negative zero is shown as zero.
#[must_use]
pub fn fixed(x: f64) -> String {
    let s = format!("{x:.DIGITS$}");
    if s.starts_with('-') && s[1..].bytes().all(|b| b == b'0' || b == b'.') {
        s[1..].to_string()
    } else {
        s
    }
}

fn fixed_number(x: f64) -> Value {
    if !x.is_finite() {
        return Value::Null;
    }
    fixed(x)
        .parse::<Number>()
        .map(Value::Number)
        .unwrap_or(Value::Null)
}

impl Summary {
    /// The text rendering: one line per environment, a header line per primitive, one line per
    /// coefficient (index, band l, order m, min, max, mean).
    #[must_use]
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        let ext = extension::NAME;
        out.push_str(&format!(
            "{ext}: {}\n",
            if self.declared {
                "used"
            } else {
                "not declared in extensionsUsed"
            }
        ));
        if let Some(e) = &self.error {
            out.push_str(&format!("error: {e}\n"));
        }
        out.push_str(&format!("environments: {}\n", self.environments.len()));
        for (i, e) in self.environments.iter().enumerate() {
            let l0 = e.band0().map_or_else(
                || "?".to_string(),
                |c| format!("{} {} {}", fixed(c[0]), fixed(c[1]), fixed(c[2])),
            );
            out.push_str(&format!(
                "  [{i}] {:?} source {:?}, {} bands, L0 rgb {l0}\n",
                e.name, e.source, e.bands
            ));
            let q = e.rotation;
            let window = e
                .window
                .as_ref()
                .map_or_else(|| "none".to_string(), |(k, p)| format!("{k} {}", fixed(*p)));
            out.push_str(&format!(
                "      rotation {} {} {} {}, window {window}\n",
                fixed(q[0]),
                fixed(q[1]),
                fixed(q[2]),
                fixed(q[3])
            ));
            for (j, l) in e.lights.iter().enumerate() {
                let d = l.direction;
                let node = l.node.map_or_else(String::new, |n| format!(", node {n}"));
                out.push_str(&format!(
                    "      light {j}: {}{node}, direction {} {} {}, radius {}, irradiance {} {} {}\n",
                    l.mode.name(),
                    fixed(d[0]),
                    fixed(d[1]),
                    fixed(d[2]),
                    fixed(l.angular_radius),
                    fixed(l.irradiance[0]),
                    fixed(l.irradiance[1]),
                    fixed(l.irradiance[2])
                ));
            }
            for (k, c) in e.coefficients.iter().enumerate() {
                let (l, m) = sh::band_order(k);
                out.push_str(&format!(
                    "      L {k:>3} {l:>2} {m:>3} {} {} {}\n",
                    fixed(c[0]),
                    fixed(c[1]),
                    fixed(c[2])
                ));
            }
        }
        out.push_str(&format!("primitives: {}\n", self.primitives.len()));
        for p in &self.primitives {
            let name = p
                .mesh_name
                .as_ref()
                .map(|n| format!(" {n:?}"))
                .unwrap_or_default();
            let opt = |v: Option<usize>| v.map_or_else(|| "?".to_string(), |x| x.to_string());
            let rgb = if p.channels == 3 { " × RGB" } else { "" };
            out.push_str(&format!(
                "  mesh {}{name} primitive {}: {}, {} bands{rgb}, {} [{}], {} vertices, environment {}, samples {}\n",
                p.mesh,
                p.primitive,
                p.transfer,
                p.bands,
                p.packing,
                p.attributes.join(" "),
                p.vertices,
                opt(p.environment),
                opt(p.samples),
            ));
            let text = |v: &Option<String>| v.clone().unwrap_or_else(|| "-".into());
            out.push_str(&format!(
                "    sampler {}, importance {}, seed {}, bounces {}, quantization {}\n",
                text(&p.sampler),
                text(&p.importance),
                p.seed.map_or_else(|| "-".to_string(), |s| s.to_string()),
                p.bounces.map_or_else(|| "-".to_string(), |b| b.to_string()),
                p.quantization
                    .map_or_else(|| "none".to_string(), |c| c.to_string()),
            ));
            if let Some(e) = &p.error {
                out.push_str(&format!("    error: {e}\n"));
                continue;
            }
            let w = DIGITS + 4;
            out.push_str(&format!(
                "    {:>4} {:>3} {:>4} {:>w$} {:>w$} {:>w$}\n",
                "i", "l", "m", "min", "max", "mean"
            ));
            for (k, st) in p.coefficients.iter().enumerate() {
                // RGB transfers are coefficient-major triples: value k is coefficient k/3, channel k%3.
                let (i, ch) = if p.channels == 3 {
                    (k / 3, [" r", " g", " b"][k % 3])
                } else {
                    (k, "")
                };
                let (l, m) = sh::band_order(i);
                out.push_str(&format!(
                    "    {i:>4} {l:>3} {m:>4}{ch} {:>w$} {:>w$} {:>w$}\n",
                    fixed(st.min),
                    fixed(st.max),
                    fixed(st.mean)
                ));
            }
        }
        if !self.orphans.is_empty() {
            out.push_str(&format!(
                "orphaned coefficient sets (no {ext} object): {}\n",
                self.orphans.len()
            ));
            for o in &self.orphans {
                out.push_str(&format!("  {}\n", o.describe()));
            }
        }
        if let Some(h) = self.content {
            out.push_str(&format!("content: fnv1a-64 {h:016x}\n"));
        }
        out
    }

    /// The JSON rendering (pretty-printed by the caller), statistics as fixed-precision numbers
    /// and per coefficient `[min, max, mean]`.
    #[must_use]
    pub fn to_json(&self) -> Value {
        let mut root = Map::new();
        root.insert("extension".into(), Value::from(extension::NAME));
        root.insert("declared".into(), Value::from(self.declared));
        if let Some(e) = &self.error {
            root.insert("error".into(), Value::from(e.clone()));
        }
        let envs = self
            .environments
            .iter()
            .map(|e| {
                let mut o = Map::new();
                o.insert("name".into(), Value::from(e.name.clone()));
                o.insert("source".into(), Value::from(e.source.clone()));
                o.insert("bands".into(), Value::from(e.bands));
                o.insert(
                    "rotation".into(),
                    Value::Array(e.rotation.iter().map(|&x| fixed_number(x)).collect()),
                );
                o.insert(
                    "window".into(),
                    e.window.as_ref().map_or(
                        Value::Null,
                        |(k, p)| serde_json::json!({"kind": k, "parameter": fixed_number(*p)}),
                    ),
                );
                o.insert(
                    "coefficients".into(),
                    Value::Array(
                        e.coefficients
                            .iter()
                            .map(|c| Value::Array(c.iter().map(|&x| fixed_number(x)).collect()))
                            .collect(),
                    ),
                );
                if !e.lights.is_empty() {
                    o.insert(
                        "lights".into(),
                        Value::Array(
                            e.lights
                                .iter()
                                .map(|l| {
                                    let v = |x: &[f64]| {
                                        Value::Array(x.iter().map(|&x| fixed_number(x)).collect())
                                    };
                                    let mut j = Map::new();
                                    j.insert("mode".into(), Value::from(l.mode.name()));
                                    j.insert("direction".into(), v(&l.direction));
                                    j.insert("irradiance".into(), v(&l.irradiance));
                                    j.insert(
                                        "angularRadius".into(),
                                        fixed_number(l.angular_radius),
                                    );
                                    if let Some(n) = l.node {
                                        j.insert("node".into(), Value::from(n));
                                    }
                                    Value::Object(j)
                                })
                                .collect(),
                        ),
                    );
                }
                o.insert(
                    "band0".into(),
                    e.band0().map_or(Value::Null, |c| {
                        Value::Array(c.iter().map(|&x| fixed_number(x)).collect())
                    }),
                );
                Value::Object(o)
            })
            .collect();
        root.insert("environments".into(), Value::Array(envs));
        let prims = self
            .primitives
            .iter()
            .map(|p| {
                let mut o = Map::new();
                o.insert("mesh".into(), Value::from(p.mesh));
                o.insert(
                    "meshName".into(),
                    p.mesh_name.clone().map_or(Value::Null, Value::from),
                );
                o.insert("primitive".into(), Value::from(p.primitive));
                o.insert("transfer".into(), Value::from(p.transfer.clone()));
                o.insert("bands".into(), Value::from(p.bands));
                o.insert("channels".into(), Value::from(p.channels));
                o.insert("packing".into(), Value::from(p.packing.clone()));
                o.insert("attributes".into(), Value::from(p.attributes.clone()));
                o.insert(
                    "environment".into(),
                    p.environment.map_or(Value::Null, Value::from),
                );
                o.insert("samples".into(), p.samples.map_or(Value::Null, Value::from));
                o.insert(
                    "sampler".into(),
                    p.sampler.clone().map_or(Value::Null, Value::from),
                );
                o.insert(
                    "importance".into(),
                    p.importance.clone().map_or(Value::Null, Value::from),
                );
                o.insert("seed".into(), p.seed.map_or(Value::Null, Value::from));
                o.insert("bounces".into(), p.bounces.map_or(Value::Null, Value::from));
                o.insert(
                    "quantization".into(),
                    p.quantization.map_or(Value::Null, Value::from),
                );
                o.insert("vertices".into(), Value::from(p.vertices));
                o.insert(
                    "coefficients".into(),
                    Value::Array(
                        p.coefficients
                            .iter()
                            .map(|s| {
                                Value::Array(vec![
                                    fixed_number(s.min),
                                    fixed_number(s.max),
                                    fixed_number(s.mean),
                                ])
                            })
                            .collect(),
                    ),
                );
                if let Some(e) = &p.error {
                    o.insert("error".into(), Value::from(e.clone()));
                }
                Value::Object(o)
            })
            .collect();
        root.insert("primitives".into(), Value::Array(prims));
        if !self.orphans.is_empty() {
            let orphans = self
                .orphans
                .iter()
                .map(|o| {
                    serde_json::json!({
                        "mesh": o.mesh,
                        "primitive": o.primitive,
                        "packing": o.packing.name(),
                        "attributes": o.attributes,
                        "bands": o.layout.map(|l| l.0),
                        "channels": o.layout.map(|l| l.1),
                    })
                })
                .collect();
            root.insert("orphans".into(), Value::Array(orphans));
        }
        if let Some(h) = self.content {
            root.insert("content".into(), Value::from(format!("fnv1a-64 {h:016x}")));
        }
        Value::Object(root)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;
    use serde_json::json;

    fn doc() -> Value {
        json!({
            "extensionsUsed": [extension::NAME],
            "extensions": {extension::NAME: {"environments": [{
                "name": "sky", "source": "sky.hdr", "basis": extension::BASIS, "bands": 2,
                "coefficients": [[1.5, 0.25, -0.125], [0, 0, 0], [0, 0, 0], [0, 0, 0]],
                "rotation": [0, 0, 0, 1]}]}},
            "meshes": [
                {"name": "plain", "primitives": [{"attributes": {"POSITION": 0}}]},
                {"name": "baked", "primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1, "TEXCOORD_1": 2},
                    "extensions": {extension::NAME: {"transfer": "shadowed", "bands": 2, "packing": "texcoord",
                        "attributes": ["TEXCOORD_0", "TEXCOORD_1"], "environment": 0, "samples": 64}}},
                    {"attributes": {"POSITION": 0, "_SH_TRANSFER_0": 9},
                    "extensions": {extension::NAME: {"transfer": "unshadowed", "bands": 2, "packing": "custom",
                        "attributes": ["_SH_TRANSFER_0"], "environment": 0, "samples": 0}}}]}
            ]
        })
    }

    fn reader(i: usize) -> Result<Vec<f32>> {
        match i {
            // Two vertices: coefficients (1, 2, 3, 4) and (3, -2, 5, 0).
            1 => Ok(vec![1.0, 2.0, 3.0, -2.0]),
            2 => Ok(vec![3.0, 4.0, 5.0, 0.0]),
            _ => Err(Error::invalid("a.glb", format!("cannot read accessor {i}"))),
        }
    }

    #[test]
    fn statistics_follow_the_packing() {
        let s = summarize(&doc(), reader);
        assert!(s.declared);
        assert_eq!(
            s.environments,
            [EnvironmentSummary {
                name: "sky".into(),
                source: "sky.hdr".into(),
                bands: 2,
                rotation: [0.0, 0.0, 0.0, 1.0],
                window: None,
                lights: Vec::new(),
                coefficients: vec![
                    [1.5, 0.25, -0.125],
                    [0.0, 0.0, 0.0],
                    [0.0, 0.0, 0.0],
                    [0.0, 0.0, 0.0]
                ],
            }]
        );
        assert_eq!(s.environments[0].band0(), Some([1.5, 0.25, -0.125]));
        assert_eq!(s.primitives.len(), 2);
        let p = &s.primitives[0];
        assert_eq!((p.mesh, p.primitive, p.vertices), (1, 0, 2));
        let want = [
            (1.0, 3.0, 2.0),
            (-2.0, 2.0, 0.0),
            (3.0, 5.0, 4.0),
            (0.0, 4.0, 2.0),
        ];
        for (st, (lo, hi, mean)) in p.coefficients.iter().zip(want) {
            assert_eq!((st.min, st.max, st.mean), (lo, hi, mean));
        }
        let q = &s.primitives[1];
        assert!(
            q.error
                .as_deref()
                .unwrap()
                .contains("cannot read accessor 9"),
            "{:?}",
            q.error
        );
    }

    #[test]
    fn renderings_are_stable_and_fixed_precision() {
        let s = summarize(&doc(), reader);
        let text = s.to_text();
        assert_eq!(text, summarize(&doc(), reader).to_text());
        assert!(
            text.contains(
                "[0] \"sky\" source \"sky.hdr\", 2 bands, L0 rgb 1.500000 0.250000 -0.125000"
            ),
            "{text}"
        );
        assert!(text.contains("mesh 1 \"baked\" primitive 0: shadowed, 2 bands, texcoord [TEXCOORD_0 TEXCOORD_1], 2 vertices, environment 0, samples 64"), "{text}");
        assert!(
            text.contains("       1   1   -1  -2.000000   2.000000   0.000000\n"),
            "{text}"
        );
        assert!(text.contains("error: attribute _SH_TRANSFER_0:"), "{text}");
        let j = s.to_json();
        assert_eq!(
            j["primitives"][0]["coefficients"][1].to_string(),
            "[-2.000000,2.000000,0.000000]"
        );
        assert_eq!(
            j["environments"][0]["band0"].to_string(),
            "[1.500000,0.250000,-0.125000]"
        );
        assert_eq!(fixed(-0.0000001), "0.000000");
    }

    #[test]
    fn content_hash_sees_every_byte_and_the_boundaries() {
        let h = content_hash([b"ab".as_slice(), b"c".as_slice()]);
        assert_eq!(h, content_hash([b"ab".as_slice(), b"c".as_slice()]));
        assert_ne!(h, content_hash([b"a".as_slice(), b"bc".as_slice()]));
        assert_ne!(h, content_hash([b"ab".as_slice(), b"d".as_slice()]));
        // FNV-1a's published offset basis: the hash of no bytes.
        assert_eq!(content_hash([]), 0xcbf2_9ce4_8422_2325);
        let mut s = summarize(&doc(), reader);
        s.content = Some(h);
        assert!(s
            .to_text()
            .ends_with(&format!("content: fnv1a-64 {h:016x}\n")));
        assert!(s
            .to_text()
            .contains("      L   3  1   1 0.000000 0.000000 0.000000\n"));
    }

    #[test]
    fn unbaked_asset_has_nothing() {
        let s = summarize(
            &json!({"meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}]}),
            reader,
        );
        assert_eq!(s, Summary::default());
        assert!(s.to_text().contains("not declared"));
    }

    #[test]
    fn inconsistent_extension_is_reported_not_panicked() {
        let mut d = doc();
        d["meshes"][1]["primitives"][0]["extensions"][extension::NAME]["bands"] = json!(3);
        let s = summarize(&d, reader);
        assert!(s.primitives[0]
            .error
            .as_deref()
            .unwrap()
            .contains("3 bands need 5"));
    }
}
