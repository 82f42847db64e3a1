//! `EXT_sh_radiance_transfer`: its name and serde types mirroring
//! spec/EXT_sh_radiance_transfer/schema exactly. The one owner of the extension's JSON shape.

use serde::{Deserialize, Serialize};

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
    /// "hann", "lanczos", "gauss" or "sloan".
    pub kind: String,
    /// The family's strength parameter (spec/environment.md).
    pub parameter: f64,
}

/// Primitive object: `primitives[i].extensions.EXT_sh_radiance_transfer`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Primitive {
    /// "unshadowed", "shadowed" or "interreflected".
    pub transfer: String,
    /// Band count n; the primitive stores n² coefficients per vertex.
    pub bands: usize,
    /// "texcoord" (VEC2 float TEXCOORD_k) or "custom" (VEC4 float _SH_TRANSFER_k).
    pub packing: String,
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampler: Option<String>,
    /// Ray-traced transfers: the hemisphere warp of the rays ("cosine" or "uniform").
    /// Informative.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub importance: Option<String>,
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
