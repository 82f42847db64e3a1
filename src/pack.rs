//! Coefficients → vertex-attribute layout (spec: "Packing").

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
}
