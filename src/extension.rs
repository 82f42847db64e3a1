//! `EXT_sh_radiance_transfer`: its name, serde types mirroring
//! spec/EXT_sh_radiance_transfer/schema exactly, and their reading from and writing into a glTF
//! document. The one owner of the extension's JSON shape: export writes it, and inspect,
//! preview and render read it, through these types only.

use crate::math::sequence::PointSet;
use crate::math::window::WindowKind;
use crate::pack::Packing;
use crate::transfer::{Importance, TransferKind};
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The extension's name.
pub const NAME: &str = "EXT_sh_radiance_transfer";

/// Name of the SH basis and axis convention (spec: "Basis"): real SH with Condon–Shortley phase,
/// polar axis glTF +Y, basis (x, y, z) = glTF (Z, X, Y), index l(l+1)+m.
pub const BASIS: &str = "real-condon-shortley-y-up";

/// Root object: `extensions.EXT_sh_radiance_transfer` of the asset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Root {
    /// Projected environments; primitives refer to them by index.
    pub environments: Vec<Environment>,
}

/// One projected environment, L_i = ∫ L(ω)·y_i(ω) dω.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Environment {
    /// Human-readable name (file stem, or "default").
    pub name: String,
    /// File name of the source map (no directories), or "default" for the embedded one.
    pub source: String,
    /// Always [`BASIS`].
    pub basis: String,
    /// Band count n.
    pub bands: usize,
    /// n² RGB triples of linear radiance coefficients, in index order.
    pub coefficients: Vec<[f64; 3]>,
    /// Rotation applied to the map before projection, as a unit quaternion [x, y, z, w] in glTF
    /// axes (already contained in `coefficients`).
    pub rotation: [f64; 4],
    /// Deringing window already applied to `coefficients` (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<Window>,
    /// Small bright sources taken out of the map as directional lights (spec: "Lights");
    /// `coefficients` then hold the residual sky. Absent: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lights: Vec<Light>,
}

/// A directional light taken out of an environment: the disc of `angular_radius` around
/// `direction` carrying irradiance E = ∫_disc L dω (spec eq. 23).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Light {
    /// Unit vector towards the light, glTF axes (the environment's rotation applied).
    pub direction: [f64; 3],
    /// Linear RGB irradiance, in the units of the coefficients times steradians.
    pub irradiance: [f64; 3],
    /// Radius of the light's disc, radians.
    pub angular_radius: f64,
    /// "light" (a `KHR_lights_punctual` light the engine shades and shadows) or "baked" (a
    /// per-vertex transfer value on every primitive).
    #[serde(with = "by_name")]
    pub mode: LightsMode,
    /// "light" mode, default environment: the node holding the `KHR_lights_punctual` light.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub node: Option<usize>,
}

/// How the lights taken out of an environment reach the screen (`--lights-mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LightsMode {
    /// A `KHR_lights_punctual` directional light per light, shaded and shadowed by the engine
    /// in real time (correct under run-time rotation of the environment).
    Light,
    /// Per vertex, the shadowed disc transfer t (spec eq. 24), one value per light.
    #[default]
    Baked,
}

impl Named for LightsMode {
    const ALL: &'static [Self] = &[LightsMode::Light, LightsMode::Baked];
    fn name(self) -> &'static str {
        match self {
            LightsMode::Light => "light",
            LightsMode::Baked => "baked",
        }
    }
}

impl Environment {
    /// The coefficients as the shading code's [`crate::env::ShRgb`].
    #[must_use]
    pub fn sh(&self) -> crate::env::ShRgb {
        crate::env::ShRgb {
            bands: self.bands,
            coeffs: self.coefficients.clone(),
        }
    }
}

/// A deringing window: σ_l multiplies band l of the coefficients (spec/environment.md,
/// "Windowing").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Window {
    /// "hann", "lanczos", "gauss" or "sloan" (never "none": no window is no object).
    #[serde(with = "by_name")]
    pub kind: WindowKind,
    /// The family's strength parameter (spec/environment.md).
    pub parameter: f64,
}

/// Primitive object: `primitives[i].extensions.EXT_sh_radiance_transfer`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Primitive {
    /// "unshadowed", "shadowed" or "interreflected".
    #[serde(with = "by_name")]
    pub transfer: TransferKind,
    /// Band count n; the primitive stores n² coefficients per vertex.
    pub bands: usize,
    /// "texcoord" (VEC2 float TEXCOORD_k) or "custom" (VEC4 float _SH_TRANSFER_k).
    #[serde(with = "by_name")]
    pub packing: Packing,
    /// Attribute names in coefficient order: coefficient i is component i mod c of
    /// `attributes[i / c]`, c = 2 for "texcoord", 4 for "custom"; unused trailing components are 0.
    pub attributes: Vec<String>,
    /// Index into the root `environments` this primitive is meant to be shown with by default.
    pub environment: usize,
    /// Visibility rays per vertex (0 for the exact unshadowed transfer).
    pub samples: usize,
    /// Values per coefficient: `None` (= 1) or `Some(3)` for an RGB transfer stored as
    /// coefficient-major triples (spec eq. 13); the packing rule then runs over 3n² values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channels: Option<usize>,
    /// "interreflected": bounces added (spec eq. 11). Informative.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounces: Option<usize>,
    /// Quantized storage (spec eq. 15); absent: FLOAT accessors holding g_i themselves.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quantization: Option<Quantization>,
    /// Ray-traced transfers: the point set of the rays ("uniform", "stratified", "fibonacci",
    /// "sobol"); with `samples` and the seed it determines the noise. Informative.
    #[serde(default, skip_serializing_if = "Option::is_none", with = "by_name_opt")]
    pub sampler: Option<PointSet>,
    /// Ray-traced transfers: the hemisphere warp of the rays ("cosine" or "uniform").
    /// Informative.
    #[serde(default, skip_serializing_if = "Option::is_none", with = "by_name_opt")]
    pub importance: Option<Importance>,
    /// Ray-traced transfers: the seed of the rays' random sequences (each vertex draws from the
    /// seed and its own index). Informative: with the same input, options and seed a bake is
    /// byte-identical.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// "baked" lights: where each light's transfer t is stored. Its values follow the
    /// coefficients in the packing rule (value channels·n² + k for entry k), so `attributes`
    /// lists their attributes too and `quantization` has their offsets and scales after the
    /// coefficients'.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lights: Vec<LightSlot>,
}

/// Where a baked light's per-vertex transfer t is stored on a primitive.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct LightSlot {
    /// Attribute name (one of the primitive's `attributes`).
    pub attribute: String,
    /// Component of that attribute (0-based).
    pub component: usize,
    /// The light: `environments[environment].lights[light]` of the root object.
    pub environment: usize,
    pub light: usize,
}

/// `quantization` of a primitive: its attributes are normalized unsigned integers q ∈ [0, 1] and
/// value k (coefficient order, as in the packing rule) is g_k = offset[k] + scale[k]·q_k
/// (spec eq. 15).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Quantization {
    /// accessor componentType of every attribute: 5123 (UNSIGNED_SHORT) or 5121 (UNSIGNED_BYTE).
    pub component_type: u64,
    /// channels·n² offsets, in value order.
    pub offset: Vec<f64>,
    /// channels·n² scales (≥ 0), in value order.
    pub scale: Vec<f64>,
}

/// An enum the extension stores by its lower-case name.
pub trait Named: Sized + Copy + 'static {
    /// Every value, in the schema's order.
    const ALL: &'static [Self];
    /// The name in the extension.
    fn name(self) -> &'static str;
    /// The value of `name`, if it is one.
    fn parse(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|v| v.name() == name)
    }
}

impl Named for TransferKind {
    const ALL: &'static [Self] = &[
        TransferKind::Unshadowed,
        TransferKind::Shadowed,
        TransferKind::Interreflected,
    ];
    fn name(self) -> &'static str {
        TransferKind::name(self)
    }
}

impl Named for Packing {
    const ALL: &'static [Self] = &[Packing::Texcoord, Packing::Custom];
    fn name(self) -> &'static str {
        Packing::name(self)
    }
}

impl Named for PointSet {
    const ALL: &'static [Self] = &PointSet::ALL;
    fn name(self) -> &'static str {
        PointSet::name(self)
    }
}

impl Named for Importance {
    const ALL: &'static [Self] = &Importance::ALL;
    fn name(self) -> &'static str {
        Importance::name(self)
    }
}

impl Named for WindowKind {
    const ALL: &'static [Self] = &[
        WindowKind::Hann,
        WindowKind::Lanczos,
        WindowKind::Gauss,
        WindowKind::Sloan,
    ];
    fn name(self) -> &'static str {
        WindowKind::name(self)
    }
}

/// serde of a [`Named`] value as its name.
mod by_name {
    use super::Named;
    use serde::{de::Error, Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer, T: Named>(v: &T, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(v.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>, T: Named>(d: D) -> Result<T, D::Error> {
        let name = String::deserialize(d)?;
        T::parse(&name).ok_or_else(|| {
            let names: Vec<&str> = T::ALL.iter().map(|v| v.name()).collect();
            D::Error::custom(format!("unknown value {name:?}, expected one of {names:?}"))
        })
    }
}

/// serde of an optional [`Named`] value as its name.
mod by_name_opt {
    use super::Named;
    use serde::{Deserializer, Serializer};

    #[allow(clippy::ref_option)] // serde's `with` passes the field by reference
    pub fn serialize<S: Serializer, T: Named>(v: &Option<T>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(v) => super::by_name::serialize(v, s),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>, T: Named>(d: D) -> Result<Option<T>, D::Error> {
        super::by_name::deserialize(d).map(Some)
    }
}

/// JSON pointer of the root object.
#[must_use]
pub fn root_pointer() -> String {
    format!("/extensions/{NAME}")
}

/// True when `extensionsUsed` of the document lists the extension.
#[must_use]
pub fn declared(json: &Value) -> bool {
    json.get("extensionsUsed")
        .and_then(Value::as_array)
        .is_some_and(|a| a.iter().any(|e| e.as_str() == Some(NAME)))
}

/// The root object of a glTF document: `Ok(None)` when absent, `Err` (serde's message) when it
/// does not match the schema.
///
/// # Errors
/// The reason the object does not match [`Root`].
pub fn read_root(json: &Value) -> Result<Option<Root>, String> {
    json.get("extensions")
        .and_then(|e| e.get(NAME))
        .map(|v| Root::deserialize(v).map_err(|e| e.to_string()))
        .transpose()
}

/// The extension object of a glTF primitive: `Ok(None)` when absent, `Err` when it does not
/// match the schema.
///
/// # Errors
/// The reason the object does not match [`Primitive`].
pub fn read_primitive(prim: &Value) -> Result<Option<Primitive>, String> {
    prim.get("extensions")
        .and_then(|e| e.get(NAME))
        .map(|v| Primitive::deserialize(v).map_err(|e| e.to_string()))
        .transpose()
}
