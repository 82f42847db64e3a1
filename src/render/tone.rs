//! Tone mapping and sRGB encoding, matching three.js's output stage.
//!
//! The formulas are those of three.js `src/renderers/shaders/ShaderChunk/tonemapping_pars_fragment.glsl.js`
//! (`LinearToneMapping`, `ACESFilmicToneMapping`: Stephen Hill's RRT+ODT fit from
//! `selfshadow/ltc_code` `ltc_blit.fs`, with three.js's `exposure / 0.6` brightening) followed by
//! the sRGB transfer function (IEC 61966-2-1) and round-to-nearest 8-bit quantisation, as a GPU
//! writes a unorm8 canvas. Evaluated in `f64`; NaN inputs map to 0.

/// Which tone-mapping operator turns linear radiance into display-referred `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ToneMap {
    /// three.js `LinearToneMapping`: `clamp(exposure · c, 0, 1)`.
    Linear,
    /// three.js `ACESFilmicToneMapping` (the default).
    #[default]
    AcesFilmic,
}

impl ToneMap {
    /// Applies the operator to linear-sRGB `rgb` with the given exposure; result in `[0, 1]`.
    #[must_use]
    pub fn apply(self, rgb: [f64; 3], exposure: f64) -> [f64; 3] {
        match self {
            ToneMap::Linear => rgb.map(|c| saturate(exposure * c)),
            ToneMap::AcesFilmic => aces_filmic(rgb, exposure),
        }
    }
}

/// `clamp(x, 0, 1)` that maps NaN to 0 (GLSL's `clamp` of NaN is undefined; we pick 0).
#[must_use]
pub fn saturate(x: f64) -> f64 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(0.0, 1.0)
    }
}

/// three.js `RRTAndODTFit`: `(v(v + 0.0245786) − 0.000090537) / (v(0.983729v + 0.4329510) + 0.238081)`.
#[must_use]
pub fn rrt_and_odt_fit(v: f64) -> f64 {
    let a = v * (v + 0.0245786) - 0.000090537;
    let b = v * (0.983729 * v + 0.4329510) + 0.238081;
    a / b
}

/// three.js `ACESInputMat` (sRGB → XYZ → D65→D60 → AP1 → RRT_SAT), row-major (the GLSL source
/// lists it column by column).
pub const ACES_INPUT: [[f64; 3]; 3] = [
    [0.59719, 0.35458, 0.04823],
    [0.07600, 0.90834, 0.01566],
    [0.02840, 0.13383, 0.83777],
];

/// three.js `ACESOutputMat` (ODT_SAT → XYZ → D60→D65 → sRGB), row-major.
pub const ACES_OUTPUT: [[f64; 3]; 3] = [
    [1.60475, -0.53108, -0.07367],
    [-0.10208, 1.10813, -0.00605],
    [-0.00327, -0.07276, 1.07602],
];

fn mul(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    m.map(|row| row[0] * v[0] + row[1] * v[1] + row[2] * v[2])
}

/// three.js `ACESFilmicToneMapping`: `c ·= exposure / 0.6; c = Out · fit(In · c); saturate(c)`.
///
/// Inputs are clamped to ±1e30 first so that huge values cannot overflow to `inf / inf`.
#[must_use]
pub fn aces_filmic(rgb: [f64; 3], exposure: f64) -> [f64; 3] {
    let scaled = rgb.map(|c| {
        let c = if c.is_nan() { 0.0 } else { c };
        (c * exposure / 0.6).clamp(-1e30, 1e30)
    });
    let fitted = mul(&ACES_INPUT, scaled).map(rrt_and_odt_fit);
    mul(&ACES_OUTPUT, fitted).map(saturate)
}

/// The sRGB OETF (IEC 61966-2-1): `12.92·x` for `x ≤ 0.0031308`, else `1.055·x^(1/2.4) − 0.055`.
/// Input is saturated first. (three.js's `sRGBTransferOETF` writes the exponent as `0.41666`;
/// the difference is below 1e-5 and never changes an 8-bit value by more than one step.)
#[must_use]
pub fn srgb_oetf(x: f64) -> f64 {
    let x = saturate(x);
    if x <= 0.0031308 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// Quantises `[0, 1]` to 8 bits with round-to-nearest (`⌊255·x + 0.5⌋`), NaN → 0.
#[must_use]
pub fn quantize_u8(x: f64) -> u8 {
    (saturate(x) * 255.0 + 0.5).floor() as u8
}
