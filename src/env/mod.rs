//! The lighting branch: environment maps and their projection onto SH.
//!
//! `load` is the only module of shbake that touches `image` and `exr`; `project` is pure.

pub mod default;
pub mod load;
pub mod project;

/// A linear-radiance RGB environment map in three.js's equirectangular layout
/// (spec: "Environment mapping"): row 0 is the top (v = 1), `data[row * width + col]`.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvMap {
    pub width: usize,
    pub height: usize,
    pub data: Vec<[f32; 3]>,
}

/// RGB SH coefficients of a projected environment, L_i = ∫ L(ω)·y_i(ω) dω.
#[derive(Debug, Clone, PartialEq)]
pub struct ShRgb {
    pub bands: usize,
    /// n² entries of [r, g, b], in [`crate::math::sh::index`] order.
    pub coeffs: Vec<[f64; 3]>,
}
