//! Coefficients → vertex-attribute layout (spec: "Packing").
//!
//! Coefficient i of a vertex is component `i mod c` of attribute `i / c`, c = 2 for
//! [`Packing::Texcoord`] (VEC2 float `TEXCOORD_k`) and 4 for [`Packing::Custom`] (VEC4 float
//! `_SH_TRANSFER_k`); unused trailing components are 0. Everything here is pure: no files, no JSON.
//!
//! Quantized storage ([`Storage::U16`], [`Storage::U8`], spec eq. 15): coefficient i of every
//! vertex is stored as a normalized unsigned integer q ∈ [0, 1] with a per-coefficient offset and
//! scale, g_i = offset_i + scale_i·q, offset_i = min_v g_i(v), scale_i = max_v g_i(v) − offset_i,
//! q = round((g_i − offset_i)/scale_i · (2^b − 1)) / (2^b − 1). [`radiance_error`] measures what
//! that costs in the shaded result Σ_i L_i g_i (spec eq. 9).

use crate::error::{Error, Result};
use crate::shading::{radiance_error, ErrorSum, Lighting};

mod engine;
pub use engine::{packing_warning, Engine, Overflow};

/// How coefficients are stored on a primitive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Packing {
    /// VEC2 float TEXCOORD_k sets after the asset's own sets: ceil(n²/2) sets.
    Texcoord,
    /// VEC4 float `_SH_TRANSFER_k` attributes: ceil(n²/4) attributes.
    Custom,
}

impl Packing {
    /// Name in the extension.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Packing::Texcoord => "texcoord",
            Packing::Custom => "custom",
        }
    }

    /// Components per attribute (2 or 4).
    #[must_use]
    pub fn components(self) -> usize {
        match self {
            Packing::Texcoord => 2,
            Packing::Custom => 4,
        }
    }

    /// The packing named `name` in the extension ("texcoord" or "custom").
    #[must_use]
    pub fn from_name(name: &str) -> Option<Packing> {
        match name {
            "texcoord" => Some(Packing::Texcoord),
            "custom" => Some(Packing::Custom),
            _ => None,
        }
    }

    /// glTF accessor type of one attribute ("VEC2" or "VEC4").
    #[must_use]
    pub fn accessor_type(self) -> &'static str {
        match self {
            Packing::Texcoord => "VEC2",
            Packing::Custom => "VEC4",
        }
    }

    /// Attribute name prefix ("TEXCOORD_" or "_SH_TRANSFER_").
    #[must_use]
    pub fn prefix(self) -> &'static str {
        match self {
            Packing::Texcoord => "TEXCOORD_",
            Packing::Custom => "_SH_TRANSFER_",
        }
    }

    /// Number of attributes needed for `coeffs` coefficients per vertex: ceil(coeffs / c).
    #[must_use]
    pub fn attribute_count(self, coeffs: usize) -> usize {
        coeffs.div_ceil(self.components())
    }
}

/// Index k of an attribute named `{prefix}k` (decimal, no sign, no leading zeros except "0").
fn set_index(name: &str, prefix: &str) -> Option<usize> {
    let digits = name.strip_prefix(prefix)?;
    if digits.is_empty()
        || !digits.bytes().all(|b| b.is_ascii_digit())
        || (digits.len() > 1 && digits.starts_with('0'))
    {
        return None;
    }
    digits.parse().ok()
}

/// The attribute names for `coeffs` coefficients per vertex on a primitive whose (remaining)
/// attributes are `existing`: numbering starts after the highest existing set of the same prefix,
/// so the primitive's own sets are never touched.
#[must_use]
pub fn attribute_names<S: AsRef<str>>(
    packing: Packing,
    coeffs: usize,
    existing: &[S],
) -> Vec<String> {
    let prefix = packing.prefix();
    let start = existing
        .iter()
        .filter_map(|a| set_index(a.as_ref(), prefix))
        .max()
        .map_or(0, |k| k + 1);
    (0..packing.attribute_count(coeffs))
        .map(|j| format!("{prefix}{}", start + j))
        .collect()
}

/// Splits vertex-major coefficients (`coeffs_per_vertex` f32 per vertex, `vertices` vertices)
/// into one vertex-major array of c-component elements per attribute. Coefficient i of a vertex
/// goes to component `i mod c` of attribute `i / c`; trailing components are 0.
pub fn pack(
    coeffs: &[f32],
    vertices: usize,
    coeffs_per_vertex: usize,
    packing: Packing,
) -> Result<Vec<Vec<f32>>> {
    if coeffs_per_vertex == 0 || Some(coeffs.len()) != vertices.checked_mul(coeffs_per_vertex) {
        return Err(Error::Internal(format!(
            "pack: {} coefficients for {vertices} vertices × {coeffs_per_vertex}",
            coeffs.len()
        )));
    }
    let c = packing.components();
    let count = packing.attribute_count(coeffs_per_vertex);
    let mut out = vec![vec![0.0f32; vertices * c]; count];
    for (v, vertex) in coeffs.chunks_exact(coeffs_per_vertex).enumerate() {
        for (i, &g) in vertex.iter().enumerate() {
            out[i / c][v * c + i % c] = g;
        }
    }
    Ok(out)
}

/// Coefficients and names of one primitive's attributes.
#[derive(Debug, Clone, PartialEq)]
pub struct Packed {
    pub packing: Packing,
    /// Attribute names in coefficient order.
    pub names: Vec<String>,
    /// `data[j]`: vertex-major c-component elements of `names[j]`: the coefficients for
    /// [`Storage::F32`], the normalized values q ∈ [0, 1] (as f32) when quantized.
    pub data: Vec<Vec<f32>>,
    /// Engine-limit warnings that read the same for every primitive they concern (see
    /// [`limit_warnings`]).
    pub warnings: Vec<String>,
    /// TEXCOORD sets past the target engine's limit; the primitives of a bake share one
    /// warning ([`Overflow::warning`]).
    pub overflow: Option<Overflow>,
    /// Component type of the accessors.
    pub storage: Storage,
    /// Offsets and scales (`None` for [`Storage::F32`]).
    pub quantization: Option<Quantization>,
    /// `bytes[j]`: the little-endian accessor bytes of `names[j]`, each element padded to
    /// [`Storage::element_stride`] (the bufferView's byteStride when that differs from the
    /// element size).
    pub bytes: Vec<Vec<u8>>,
}

/// How a bake lays out every primitive's coefficients, and for whom.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Bands n and channels (1, or 3 for RGB transfer): channels·n² coefficients per vertex.
    pub bands: usize,
    pub channels: usize,
    /// Baked-light values per vertex after the coefficients (spec eq. 24), packed by the same
    /// rule as further coefficients.
    pub lights: usize,
    pub packing: Packing,
    /// Component type of the accessors.
    pub storage: Storage,
    /// The engine whose limits the warnings check.
    pub engine: Engine,
}

impl Layout {
    /// f32 coefficients of one-channel `bands`-band transfer, for no engine in particular.
    #[must_use]
    pub fn new(bands: usize, packing: Packing) -> Self {
        Layout {
            bands,
            channels: 1,
            lights: 0,
            packing,
            storage: Storage::F32,
            engine: Engine::Any,
        }
    }

    /// Values per vertex: channels·bands² coefficients and the baked lights' values.
    #[must_use]
    pub fn coeffs(&self) -> usize {
        self.channels * self.bands * self.bands + self.lights
    }
}

/// [`attribute_names`] + [`pack`] + [`limit_warnings`] for one primitive: `coeffs` holds
/// `vertices` × [`Layout::coeffs`] values, stored as `layout.storage` (quantized per
/// coefficient over this primitive's vertices, [`quantization`]).
pub fn pack_primitive<S: AsRef<str>>(
    coeffs: &[f32],
    vertices: usize,
    layout: &Layout,
    existing: &[S],
) -> Result<Packed> {
    let (packing, storage, n) = (layout.packing, layout.storage, layout.coeffs());
    let quant = quantization(coeffs, vertices, n, storage)?;
    let stored: std::borrow::Cow<[f32]> = match &quant {
        None => coeffs.into(),
        Some(q) => q
            .quantize(coeffs)
            .into_iter()
            .map(|k| (f64::from(k) / f64::from(q.levels())) as f32)
            .collect::<Vec<f32>>()
            .into(),
    };
    let data = pack(&stored, vertices, n, packing)?;
    let bytes = data
        .iter()
        .map(|d| encode(d, packing.components(), storage))
        .collect();
    let names = attribute_names(packing, n, existing);
    let warnings = limit_warnings(layout.engine, packing, &names, existing.len());
    let overflow = Overflow::of(
        layout.engine,
        packing,
        layout.bands,
        layout.channels,
        &names,
        existing,
    );
    Ok(Packed {
        packing,
        names,
        data,
        warnings,
        overflow,
        storage,
        quantization: quant,
        bytes,
    })
}

/// Component type of the coefficient accessors (`--quantize`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Storage {
    /// Normalized UNSIGNED_BYTE (5121): 255 levels per coefficient range.
    U8,
    /// Normalized UNSIGNED_SHORT (5123): 65535 levels per coefficient range.
    U16,
    /// FLOAT (5126): the coefficients themselves (the default; no quantization record).
    F32,
}

impl Storage {
    /// Every storage type, smallest first.
    pub const ALL: [Storage; 3] = [Storage::U8, Storage::U16, Storage::F32];

    /// Name on the command line and in the extension's `quantization.componentType`-free
    /// descriptions ("f32", "u16", "u8").
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Storage::F32 => "f32",
            Storage::U16 => "u16",
            Storage::U8 => "u8",
        }
    }

    /// The storage named `name` ("f32", "u16", "u8").
    #[must_use]
    pub fn from_name(name: &str) -> Option<Storage> {
        Storage::ALL.into_iter().find(|s| s.name() == name)
    }

    /// glTF accessor componentType (5126, 5123, 5121).
    #[must_use]
    pub fn component_type(self) -> u64 {
        match self {
            Storage::F32 => 5126,
            Storage::U16 => 5123,
            Storage::U8 => 5121,
        }
    }

    /// The storage of glTF componentType `code` (5126, 5123, 5121).
    #[must_use]
    pub fn from_component_type(code: u64) -> Option<Storage> {
        Storage::ALL
            .into_iter()
            .find(|s| s.component_type() == code)
    }

    /// Bytes of one component.
    #[must_use]
    pub fn component_bytes(self) -> usize {
        match self {
            Storage::F32 => 4,
            Storage::U16 => 2,
            Storage::U8 => 1,
        }
    }

    /// 2^b − 1, the largest stored integer (`None` for f32).
    #[must_use]
    pub fn levels(self) -> Option<u32> {
        match self {
            Storage::F32 => None,
            Storage::U16 => Some(u32::from(u16::MAX)),
            Storage::U8 => Some(u32::from(u8::MAX)),
        }
    }

    /// Bytes between consecutive elements of one attribute: the element size rounded up to 4
    /// (glTF 2.0 §3.6.2.4: vertex attribute elements are 4-byte aligned), so a VEC2 of u8 takes
    /// 4 bytes, the same as a VEC2 of u16.
    #[must_use]
    pub fn element_stride(self, packing: Packing) -> usize {
        (packing.components() * self.component_bytes()).div_ceil(4) * 4
    }

    /// Accessor bytes per vertex for `coeffs` coefficients per vertex.
    #[must_use]
    pub fn bytes_per_vertex(self, packing: Packing, coeffs: usize) -> usize {
        packing.attribute_count(coeffs) * self.element_stride(packing)
    }
}

/// Per-coefficient offsets and scales of one primitive (spec eq. 15): g_i = offset_i + scale_i·q.
#[derive(Debug, Clone, PartialEq)]
pub struct Quantization {
    pub storage: Storage,
    /// offset_i = min over vertices of g_i, in coefficient order.
    pub offset: Vec<f64>,
    /// scale_i = max − min over vertices of g_i (0 for a constant coefficient).
    pub scale: Vec<f64>,
}

impl Quantization {
    /// 2^b − 1 of the storage (1 for f32, which is never quantized).
    #[must_use]
    pub fn levels(&self) -> u32 {
        self.storage.levels().unwrap_or(1)
    }

    /// Coefficients per vertex.
    #[must_use]
    pub fn len(&self) -> usize {
        self.offset.len()
    }

    /// True when there are no coefficients.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.offset.is_empty()
    }

    /// The stored integer of coefficient `i` with value `g`: round to nearest of
    /// (g − offset_i)/scale_i·(2^b − 1), clamped to [0, 2^b − 1]; 0 when scale_i = 0.
    #[must_use]
    pub fn quantize_one(&self, i: usize, g: f32) -> u32 {
        let (Some(&o), Some(&s)) = (self.offset.get(i), self.scale.get(i)) else {
            return 0;
        };
        if s <= 0.0 || !s.is_finite() {
            return 0;
        }
        let levels = f64::from(self.levels());
        let x = ((f64::from(g) - o) / s * levels).round();
        x.clamp(0.0, levels) as u32
    }

    /// offset_i + scale_i·k/(2^b − 1) (spec eq. 15).
    #[must_use]
    pub fn dequantize_one(&self, i: usize, k: u32) -> f64 {
        let o = self.offset.get(i).copied().unwrap_or(0.0);
        let s = self.scale.get(i).copied().unwrap_or(0.0);
        o + s * (f64::from(k) / f64::from(self.levels()))
    }

    /// Stored integers of vertex-major coefficients (`self.len()` per vertex).
    #[must_use]
    pub fn quantize(&self, coeffs: &[f32]) -> Vec<u32> {
        let n = self.len().max(1);
        coeffs
            .iter()
            .enumerate()
            .map(|(j, &g)| self.quantize_one(j % n, g))
            .collect()
    }

    /// Coefficients from normalized values q ∈ [0, 1] as a glTF reader decodes them
    /// (vertex-major, `self.len()` per vertex): offset_i + scale_i·q.
    #[must_use]
    pub fn apply(&self, normalized: &[f32]) -> Vec<f32> {
        let n = self.len().max(1);
        normalized
            .iter()
            .enumerate()
            .map(|(j, &q)| {
                let i = j % n;
                let o = self.offset.get(i).copied().unwrap_or(0.0);
                let s = self.scale.get(i).copied().unwrap_or(0.0);
                (o + s * f64::from(q)) as f32
            })
            .collect()
    }

    /// dequant(quant(g)) of vertex-major coefficients: what a reader gets back.
    #[must_use]
    pub fn round_trip(&self, coeffs: &[f32]) -> Vec<f32> {
        let n = self.len().max(1);
        self.quantize(coeffs)
            .into_iter()
            .enumerate()
            .map(|(j, k)| self.dequantize_one(j % n, k) as f32)
            .collect()
    }
}

/// The min/max offsets and scales of vertex-major `coeffs` for `storage` (`None` for f32).
pub fn quantization(
    coeffs: &[f32],
    vertices: usize,
    coeffs_per_vertex: usize,
    storage: Storage,
) -> Result<Option<Quantization>> {
    if coeffs_per_vertex == 0 || Some(coeffs.len()) != vertices.checked_mul(coeffs_per_vertex) {
        return Err(Error::Internal(format!(
            "quantization: {} coefficients for {vertices} vertices × {coeffs_per_vertex}",
            coeffs.len()
        )));
    }
    if storage == Storage::F32 {
        return Ok(None);
    }
    let mut lo = vec![f64::INFINITY; coeffs_per_vertex];
    let mut hi = vec![f64::NEG_INFINITY; coeffs_per_vertex];
    for vertex in coeffs.chunks_exact(coeffs_per_vertex) {
        for ((l, h), &g) in lo.iter_mut().zip(hi.iter_mut()).zip(vertex) {
            let g = f64::from(g);
            if !g.is_finite() {
                return Err(Error::Internal(format!(
                    "quantization: coefficient {g} is not finite"
                )));
            }
            *l = l.min(g);
            *h = h.max(g);
        }
    }
    let (offset, scale) = lo
        .iter()
        .zip(&hi)
        .map(|(&l, &h)| if l <= h { (l, h - l) } else { (0.0, 0.0) })
        .unzip();
    Ok(Some(Quantization {
        storage,
        offset,
        scale,
    }))
}

/// Little-endian bytes of `data` (elements of `components` values; normalized q ∈ [0, 1] for a
/// quantized storage, rounded to the nearest integer step) with each element padded to
/// [`Storage::element_stride`].
fn encode(data: &[f32], components: usize, storage: Storage) -> Vec<u8> {
    let stride = (components * storage.component_bytes()).div_ceil(4) * 4;
    let pad = stride - components * storage.component_bytes();
    let mut out = Vec::with_capacity(data.len() / components.max(1) * stride);
    for element in data.chunks(components.max(1)) {
        for &x in element {
            match storage {
                Storage::F32 => out.extend_from_slice(&x.to_le_bytes()),
                Storage::U16 => {
                    let k = (f64::from(x) * 65535.0).round().clamp(0.0, 65535.0) as u16;
                    out.extend_from_slice(&k.to_le_bytes());
                }
                Storage::U8 => out.push((f64::from(x) * 255.0).round().clamp(0.0, 255.0) as u8),
            }
        }
        out.extend(std::iter::repeat_n(0u8, pad));
    }
    out
}

/// `--quantize`: a fixed storage type, or `auto` (the smallest within the tolerance, [`choose`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QuantizeChoice {
    /// Always this storage.
    Fixed(Storage),
    /// [`choose`] among [`Storage::ALL`].
    Auto,
}

impl Default for QuantizeChoice {
    /// f32, byte-identical to the output before quantization existed.
    fn default() -> Self {
        QuantizeChoice::Fixed(Storage::F32)
    }
}

impl QuantizeChoice {
    /// The candidates to measure.
    #[must_use]
    pub fn candidates(self) -> Vec<Storage> {
        match self {
            QuantizeChoice::Fixed(s) => vec![s],
            QuantizeChoice::Auto => Storage::ALL.to_vec(),
        }
    }
}

/// What `--quantize` measured and chose for an asset.
#[derive(Debug, Clone, PartialEq)]
pub struct QuantizeReport {
    /// The storage written.
    pub chosen: Storage,
    /// Every measured candidate, smallest storage first.
    pub candidates: Vec<Candidate>,
    /// The tolerance `auto` chose against.
    pub tolerance: f64,
}

impl QuantizeReport {
    /// The chosen candidate's measurement.
    #[must_use]
    pub fn chosen(&self) -> Option<&Candidate> {
        self.candidates.iter().find(|c| c.storage == self.chosen)
    }
}

/// Measures `storage` on every primitive's vertex-major values (`coeffs_per_vertex`
/// coefficients and baked-light values each; quantized per primitive as the export does) under
/// each environment's lighting (≥ n² RGB coefficients): the relative RMS error of the shaded
/// result, worst over the environments (0 for f32 and when there are no environments).
pub fn measure(
    primitives: &[&[f32]],
    coeffs_per_vertex: usize,
    channels: usize,
    packing: Packing,
    storage: Storage,
    environments: &[Lighting],
) -> Result<Candidate> {
    let mut sums = vec![ErrorSum::default(); environments.len()];
    if storage != Storage::F32 {
        for coeffs in primitives {
            let vertices = coeffs.len() / coeffs_per_vertex.max(1);
            let Some(q) = quantization(coeffs, vertices, coeffs_per_vertex, storage)? else {
                continue;
            };
            let back = q.round_trip(coeffs);
            for (sum, env) in sums.iter_mut().zip(environments) {
                sum.add(radiance_error(
                    coeffs,
                    &back,
                    coeffs_per_vertex,
                    channels,
                    *env,
                )?);
            }
        }
    }
    Ok(Candidate {
        storage,
        bytes_per_vertex: storage.bytes_per_vertex(packing, coeffs_per_vertex),
        error: sums.iter().map(ErrorSum::relative_rms).fold(0.0, f64::max),
    })
}

/// [`measure`]s the candidates of `choice` and picks one ([`choose`] for `auto`).
pub fn decide(
    choice: QuantizeChoice,
    tolerance: f64,
    primitives: &[&[f32]],
    coeffs_per_vertex: usize,
    channels: usize,
    packing: Packing,
    environments: &[Lighting],
) -> Result<QuantizeReport> {
    let candidates = choice
        .candidates()
        .into_iter()
        .map(|s| {
            measure(
                primitives,
                coeffs_per_vertex,
                channels,
                packing,
                s,
                environments,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let chosen = match choice {
        QuantizeChoice::Auto => choose(&candidates, tolerance),
        QuantizeChoice::Fixed(s) => s,
    };
    Ok(QuantizeReport {
        chosen,
        candidates,
        tolerance,
    })
}

/// One `--quantize` candidate: its size and the error it costs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub storage: Storage,
    /// Accessor bytes per vertex ([`Storage::bytes_per_vertex`]).
    pub bytes_per_vertex: usize,
    /// Relative RMS error of the shaded result, worst over the environments.
    pub error: f64,
}

/// `--quantize auto`: the candidate with the fewest bytes per vertex whose error is at most
/// `tolerance`; among equal sizes the more precise one (a VEC2 of u8 is padded to the size of a
/// VEC2 of u16). f32 (error 0) when nothing else qualifies.
#[must_use]
pub fn choose(candidates: &[Candidate], tolerance: f64) -> Storage {
    candidates
        .iter()
        .filter(|c| c.error <= tolerance || c.storage == Storage::F32)
        .min_by(|a, b| {
            a.bytes_per_vertex
                .cmp(&b.bytes_per_vertex)
                .then(b.storage.cmp(&a.storage))
        })
        .map_or(Storage::F32, |c| c.storage)
}

/// WebGL2 guarantees this many vertex attribute slots (MAX_VERTEX_ATTRIBS ≥ 16).
pub const WEBGL2_ATTRIBUTES: usize = 16;

/// The warnings of one primitive that read the same for every primitive they concern:
/// `packing` dropped entirely by `engine` ([`packing_warning`]); for [`Engine::Any`], the highest
/// new TEXCOORD set beyond what Bevy/Filament (0–1), three.js (0–3), Babylon.js (0–5), Godot
/// (0–7) or Unity glTFast (8 sets) read with their stock loaders; and a total attribute count
/// (`existing` + new) above WebGL2's guaranteed 16. A chosen engine's own TEXCOORD limit is an
/// [`Overflow`].
#[must_use]
pub fn limit_warnings(
    engine: Engine,
    packing: Packing,
    names: &[String],
    existing: usize,
) -> Vec<String> {
    let mut warnings: Vec<String> = packing_warning(engine, packing).into_iter().collect();
    if packing == Packing::Texcoord && engine == Engine::Any {
        if let Some(highest) = names.iter().filter_map(|n| set_index(n, "TEXCOORD_")).max() {
            let over: Vec<String> = engine::STOCK_TEXCOORD_LIMITS
                .iter()
                .filter(|&&(_, limit)| highest > limit)
                .map(|&(engine, limit)| format!("{engine} (TEXCOORD_0..{limit})"))
                .collect();
            if !over.is_empty() {
                warnings.push(format!(
                    "uses TEXCOORD sets up to TEXCOORD_{highest}, beyond what the stock glTF \
                     loader{} of {} map{} (the three.js and Babylon.js integrations in spec/ \
                     read every set; --pack custom needs fewer; --engine E checks only E's limits)",
                    if over.len() == 1 { "" } else { "s" },
                    over.join(", "),
                    if over.len() == 1 { "s" } else { "" }
                ));
            }
        }
    }
    let total = existing + names.len();
    if total > WEBGL2_ATTRIBUTES {
        warnings.push(format!(
            "has {total} vertex attributes ({existing} own + {} SH), more than the {WEBGL2_ATTRIBUTES} WebGL2 guarantees",
            names.len()
        ));
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_sum_between_is_the_relative_rms_of_the_shaded_pairs() {
        let r = [[1.0, 2.0, 2.0], [0.0, 0.0, 0.0]];
        let same = ErrorSum::between(&r, &r);
        assert_eq!(same.relative_rms(), 0.0);
        // Every value 10% high: relative RMS exactly 0.1 (in f64 of the f32 inputs).
        let high = [[1.1_f32, 2.2, 2.2], [0.0, 0.0, 0.0]];
        let e = ErrorSum::between(&r, &high).relative_rms();
        assert!((e - 0.1).abs() < 1e-6, "{e}");
        // Zero reference, non-zero other: infinite, not 0.
        let z = [[0.0_f32; 3]];
        assert!(ErrorSum::between(&z, &[[1.0, 0.0, 0.0]])
            .relative_rms()
            .is_infinite());
    }

    #[test]
    fn counts_are_ceilings() {
        for n in 1..=8usize {
            let n2 = n * n;
            assert_eq!(
                Packing::Texcoord.attribute_count(n2),
                (n2 as f64 / 2.0).ceil() as usize
            );
            assert_eq!(
                Packing::Custom.attribute_count(n2),
                (n2 as f64 / 4.0).ceil() as usize
            );
        }
    }

    #[test]
    fn names_start_after_existing_sets() {
        let existing = [
            "POSITION",
            "NORMAL",
            "TEXCOORD_0",
            "TEXCOORD_1",
            "TEXCOORD_x",
        ];
        assert_eq!(
            attribute_names(Packing::Texcoord, 9, &existing),
            [
                "TEXCOORD_2",
                "TEXCOORD_3",
                "TEXCOORD_4",
                "TEXCOORD_5",
                "TEXCOORD_6"
            ]
        );
        assert_eq!(
            attribute_names(Packing::Custom, 9, &existing),
            ["_SH_TRANSFER_0", "_SH_TRANSFER_1", "_SH_TRANSFER_2"]
        );
        let none: [&str; 0] = [];
        assert_eq!(
            attribute_names(Packing::Texcoord, 4, &none),
            ["TEXCOORD_0", "TEXCOORD_1"]
        );
        // A gap (invalid glTF, but possible) still never collides.
        assert_eq!(
            attribute_names(Packing::Texcoord, 1, &["TEXCOORD_3"]),
            ["TEXCOORD_4"]
        );
        assert_eq!(
            attribute_names(Packing::Custom, 1, &["_SH_TRANSFER_0"]),
            ["_SH_TRANSFER_1"]
        );
        // "TEXCOORD_01" is not set 1.
        assert_eq!(set_index("TEXCOORD_01", "TEXCOORD_"), None);
    }

    #[test]
    fn coefficient_i_is_component_i_mod_c_of_attribute_i_div_c() {
        // 2 vertices × 9 coefficients, value = 100·v + i.
        let coeffs: Vec<f32> = (0..2)
            .flat_map(|v| (0..9).map(move |i| (100 * v + i) as f32))
            .collect();
        for packing in [Packing::Texcoord, Packing::Custom] {
            let c = packing.components();
            let out = pack(&coeffs, 2, 9, packing).unwrap();
            assert_eq!(out.len(), 9usize.div_ceil(c));
            for (a, attr) in out.iter().enumerate() {
                assert_eq!(attr.len(), 2 * c);
                for v in 0..2 {
                    for k in 0..c {
                        let i = a * c + k;
                        let want = if i < 9 { (100 * v + i) as f32 } else { 0.0 };
                        assert_eq!(attr[v * c + k], want, "{packing:?} attr {a} v {v} k {k}");
                    }
                }
            }
        }
    }

    #[test]
    fn pack_rejects_wrong_lengths() {
        assert!(pack(&[0.0; 8], 1, 9, Packing::Texcoord).is_err());
        assert!(pack(&[], 0, 0, Packing::Custom).is_err());
        assert_eq!(
            pack(&[], 0, 4, Packing::Custom).unwrap(),
            vec![Vec::<f32>::new()]
        );
    }

    #[test]
    fn storage_sizes_follow_the_4_byte_element_alignment() {
        for s in Storage::ALL {
            assert_eq!(Storage::from_name(s.name()), Some(s));
            assert_eq!(Storage::from_component_type(s.component_type()), Some(s));
        }
        // VEC2: f32 8, u16 4, u8 2 → padded to 4. VEC4: 16, 8, 4.
        let t: Vec<usize> = Storage::ALL
            .iter()
            .map(|s| s.element_stride(Packing::Texcoord))
            .collect();
        assert_eq!(t, [4, 4, 8]);
        let c: Vec<usize> = Storage::ALL
            .iter()
            .map(|s| s.element_stride(Packing::Custom))
            .collect();
        assert_eq!(c, [4, 8, 16]);
        // 9 coefficients: 5 VEC2 or 3 VEC4.
        assert_eq!(Storage::U8.bytes_per_vertex(Packing::Texcoord, 9), 20);
        assert_eq!(Storage::U8.bytes_per_vertex(Packing::Custom, 9), 12);
        // u8 VEC2 bytes carry 2 padding bytes per element.
        let layout = Layout {
            storage: Storage::U8,
            ..Layout::new(1, Packing::Texcoord)
        };
        let p = pack_primitive(&[0.0, 1.0, 0.5], 3, &layout, &["POSITION"]).unwrap();
        assert_eq!(p.bytes, vec![vec![0, 0, 0, 0, 255, 0, 0, 0, 128, 0, 0, 0]]);
        let layout = Layout {
            storage: Storage::U16,
            ..Layout::new(1, Packing::Texcoord)
        };
        let p = pack_primitive(&[0.0, 1.0, 0.5], 3, &layout, &["POSITION"]).unwrap();
        assert_eq!(p.bytes[0][4..6], 65535u16.to_le_bytes());
        assert_eq!(p.bytes[0][8..10], 32768u16.to_le_bytes());
        // f32 bytes are the coefficients' own.
        let layout = Layout::new(1, Packing::Texcoord);
        let p = pack_primitive(&[0.25, -2.0], 2, &layout, &["POSITION"]).unwrap();
        let want: Vec<u8> = [0.25f32, 0.0, -2.0, 0.0]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        assert_eq!(p.bytes, vec![want]);
        assert!(p.quantization.is_none());
    }

    #[test]
    fn auto_takes_the_fewest_bytes_within_tolerance_and_precision_on_ties() {
        let c = |storage, bytes_per_vertex, error| Candidate {
            storage,
            bytes_per_vertex,
            error,
        };
        let custom = [
            c(Storage::U8, 12, 3e-3),
            c(Storage::U16, 24, 1e-5),
            c(Storage::F32, 48, 0.0),
        ];
        assert_eq!(choose(&custom, 0.01), Storage::U8);
        assert_eq!(choose(&custom, 1e-3), Storage::U16);
        assert_eq!(choose(&custom, 1e-6), Storage::F32);
        assert_eq!(choose(&custom, 0.0), Storage::F32);
        // Texcoord: u8 is padded to u16's size, so u16 wins at equal bytes.
        let texcoord = [
            c(Storage::U8, 20, 3e-3),
            c(Storage::U16, 20, 1e-5),
            c(Storage::F32, 40, 0.0),
        ];
        assert_eq!(choose(&texcoord, 0.5), Storage::U16);
        assert_eq!(choose(&[], 0.5), Storage::F32);
        // NaN errors never qualify.
        assert_eq!(choose(&[c(Storage::U8, 4, f64::NAN)], 0.5), Storage::F32);
    }

    #[test]
    fn warnings_follow_engine_limits() {
        let w = |existing: &[&str], n: usize| {
            let layout = Layout::new(n, Packing::Texcoord);
            let p = pack_primitive(&vec![0.0; n * n], 1, &layout, existing).unwrap();
            p.warnings
        };
        // 4 coefficients, no own sets: TEXCOORD_0..1 — fine everywhere.
        assert!(w(&["POSITION"], 2).is_empty());
        // 9 coefficients after TEXCOORD_0: sets 1..5 → beyond Bevy/Filament and three.js only.
        let ws = w(&["POSITION", "NORMAL", "TEXCOORD_0"], 3);
        assert_eq!(ws.len(), 1, "{ws:?}");
        assert!(
            ws[0].contains("TEXCOORD_5") && ws[0].contains("three.js") && ws[0].contains("Bevy")
        );
        assert!(!ws[0].contains("Babylon.js (TEXCOORD_0..5)"));
        // 16 coefficients: sets 0..7 → Babylon too, not Godot/glTFast.
        let ws = w(&["POSITION"], 4);
        assert!(ws[0].contains("Babylon.js (TEXCOORD_0..5)") && !ws[0].contains("Godot"));
        // 25 coefficients: sets 0..12 → all, and 1 + 13 = 14 attributes is still within WebGL2.
        let ws = w(&["POSITION"], 5);
        assert_eq!(ws.len(), 1);
        assert!(ws[0].contains("Godot") && ws[0].contains("glTFast"));
        // 36 coefficients → 18 sets + POSITION = 19 > 16.
        let ws = w(&["POSITION"], 6);
        assert_eq!(ws.len(), 2);
        assert!(ws[1].contains("19 vertex attributes"));
        // Custom packing: only the slot count matters.
        let layout = Layout::new(8, Packing::Custom);
        let p = pack_primitive(&vec![0.0; 64], 1, &layout, &["POSITION"]).unwrap();
        assert_eq!(p.names.len(), 16);
        assert_eq!(p.warnings.len(), 1);
        assert!(p.warnings[0].contains("17 vertex attributes"));
        // A chosen engine replaces the stock-loader warning with its own limit (an Overflow).
        let at = |engine, n: usize, packing| {
            let layout = Layout {
                engine,
                ..Layout::new(n, packing)
            };
            pack_primitive(&vec![0.0; n * n], 1, &layout, &["POSITION"]).unwrap()
        };
        for engine in [Engine::Three, Engine::Babylon] {
            let p = at(engine, 5, Packing::Texcoord);
            assert!(p.warnings.is_empty() && p.overflow.is_none(), "{p:?}");
        }
        let p = at(Engine::Godot, 5, Packing::Texcoord);
        assert!(p.warnings.is_empty());
        assert_eq!(p.overflow.map(|o| (o.own_sets, o.highest)), Some((0, 12)));
        let p = at(Engine::Godot, 3, Packing::Custom);
        assert_eq!(p.warnings.len(), 1);
        assert!(p.warnings[0].contains("drops the custom packing's coefficients"));
    }
}
