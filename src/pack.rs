//! Coefficients → vertex-attribute layout (spec: "Packing").
//!
//! Coefficient i of a vertex is component `i mod c` of attribute `i / c`, c = 2 for
//! [`Packing::Texcoord`] (VEC2 float `TEXCOORD_k`) and 4 for [`Packing::Custom`] (VEC4 float
//! `_SH_TRANSFER_k`); unused trailing components are 0. Everything here is pure: no files, no JSON.

use crate::error::{Error, Result};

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
    /// `data[j]`: vertex-major c-component elements of `names[j]`.
    pub data: Vec<Vec<f32>>,
    /// Engine-limit warnings (see [`limit_warnings`]).
    pub warnings: Vec<String>,
}

/// [`attribute_names`] + [`pack`] + [`limit_warnings`] for one primitive.
pub fn pack_primitive<S: AsRef<str>>(
    coeffs: &[f32],
    vertices: usize,
    coeffs_per_vertex: usize,
    packing: Packing,
    existing: &[S],
) -> Result<Packed> {
    let data = pack(coeffs, vertices, coeffs_per_vertex, packing)?;
    let names = attribute_names(packing, coeffs_per_vertex, existing);
    let warnings = limit_warnings(packing, &names, existing.len());
    Ok(Packed {
        packing,
        names,
        data,
        warnings,
    })
}

/// Highest TEXCOORD set index each engine reads (inclusive), for the warnings.
const TEXCOORD_LIMITS: [(&str, usize); 5] = [
    ("Bevy/Filament", 1),
    ("three.js", 3),
    ("Babylon.js", 5),
    ("Godot", 7),
    ("Unity glTFast", 7),
];

/// WebGL2 guarantees this many vertex attribute slots (MAX_VERTEX_ATTRIBS ≥ 16).
pub const WEBGL2_ATTRIBUTES: usize = 16;

/// Warnings for a packing that exceeds common engine limits: the highest new TEXCOORD set
/// beyond what Bevy/Filament (0–1), three.js (0–3), Babylon.js (0–5), Godot (0–7) or Unity glTFast
/// (8 sets) read, and a total attribute count (`existing` + new) above WebGL2's guaranteed 16.
#[must_use]
pub fn limit_warnings(packing: Packing, names: &[String], existing: usize) -> Vec<String> {
    let mut warnings = Vec::new();
    if packing == Packing::Texcoord {
        if let Some(highest) = names.iter().filter_map(|n| set_index(n, "TEXCOORD_")).max() {
            let over: Vec<String> = TEXCOORD_LIMITS
                .iter()
                .filter(|&&(_, limit)| highest > limit)
                .map(|&(engine, limit)| format!("{engine} (TEXCOORD_0..{limit})"))
                .collect();
            if !over.is_empty() {
                warnings.push(format!(
                    "uses TEXCOORD sets up to TEXCOORD_{highest}, beyond what {} read{}",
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
    fn warnings_follow_engine_limits() {
        let w = |existing: &[&str], n2| {
            let p = pack_primitive(&vec![0.0; n2], 1, n2, Packing::Texcoord, existing).unwrap();
            p.warnings
        };
        // 4 coefficients, no own sets: TEXCOORD_0..1 — fine everywhere.
        assert!(w(&["POSITION"], 4).is_empty());
        // 9 coefficients after TEXCOORD_0: sets 1..5 → beyond Bevy/Filament and three.js only.
        let ws = w(&["POSITION", "NORMAL", "TEXCOORD_0"], 9);
        assert_eq!(ws.len(), 1, "{ws:?}");
        assert!(
            ws[0].contains("TEXCOORD_5") && ws[0].contains("three.js") && ws[0].contains("Bevy")
        );
        assert!(!ws[0].contains("Babylon"));
        // 16 coefficients: sets 0..7 → Babylon too, not Godot/glTFast.
        let ws = w(&["POSITION"], 16);
        assert!(ws[0].contains("Babylon") && !ws[0].contains("Godot"));
        // 25 coefficients: sets 0..12 → all, and 1 + 13 = 14 attributes is still within WebGL2.
        let ws = w(&["POSITION"], 25);
        assert_eq!(ws.len(), 1);
        assert!(ws[0].contains("Godot") && ws[0].contains("glTFast"));
        // 36 coefficients → 18 sets + POSITION = 19 > 16.
        let ws = w(&["POSITION"], 36);
        assert_eq!(ws.len(), 2);
        assert!(ws[1].contains("19 vertex attributes"));
        // Custom packing: only the slot count matters.
        let p = pack_primitive(&vec![0.0; 64], 1, 64, Packing::Custom, &["POSITION"]).unwrap();
        assert_eq!(p.names.len(), 16);
        assert_eq!(p.warnings.len(), 1);
        assert!(p.warnings[0].contains("17 vertex attributes"));
    }
}
