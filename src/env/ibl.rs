//! `EXT_lights_image_based` compatibility data (spec/conventions.md, "EXT_lights_image_based";
//! spec/EXT_sh_radiance_transfer/README.md, "EXT_lights_image_based compatibility"): the
//! irradiance coefficients in that extension's own convention and a GGX-prefiltered specular
//! cube map with mip levels, as float data. Pure: reads no files; the JSON and PNG writing is
//! `crate::export`.
//!
//! **Irradiance convention** (the one Babylon.js's loader implements, `SphericalHarmonics`
//! `SH3ylmBasisConstants`/`SH3ylmBasisTrigonometricTerms`): nine RGB values
//! E_k = Â_l·∫ L(ω)·b_k(ω) dω (irradiance, Ramamoorthi & Hanrahan 2001 eq. 7), in the order
//! l00, l1−1, l10, l11, l2−2, l2−1, l20, l21, l22, with the real Condon–Shortley basis written
//! in the direction's own (x, y, z) = glTF (X, Y, Z) and z as the polar axis:
//!
//! b = (0.282095, −0.488603·y, 0.488603·z, −0.488603·x, 1.092548·xy, −1.092548·yz,
//!      0.315392·(3z² − 1), −1.092548·xz, 0.546274·(x² − y²)).
//!
//! That is our basis evaluated at P·ω with P(X, Y, Z) = (Y, Z, X) (a proper rotation), so
//! b_k(ω) = y_k(Pω) = Σ_n M(P)_kn·y_n(ω) and E = Â·M(P)·L ([`irradiance_coefficients`]).
//! The irradiance at normal n is E(n) = Σ_k E_k·b_k(n); a loader divides by π for the
//! Lambertian outgoing radiance (Babylon's `convertIrradianceToLambertianRadiance`).
//!
//! **Cube faces** in the order +X, −X, +Y, −Y, +Z, −Z with the OpenGL orientation the extension
//! refers to (OpenGL ES 3.0 §3.8.10, "major axis" table): image row 0 is t = 0, column 0 is s = 0.

use super::{LayoutMap, ShRgb};
use crate::env::layout::face_rect_solid_angle;
use crate::math::sh::clamped_cosine_zh;
use glam::{DQuat, DVec3};
use rayon::prelude::*;
use std::f64::consts::PI;

/// The extension's name.
pub const NAME: &str = "EXT_lights_image_based";

/// Largest face size used for the GGX convolution's source (see [`prefilter_ggx`]).
pub const PREFILTER_SOURCE_MAX: usize = 32;

/// Options of the compatibility output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IblOptions {
    /// Largest `specularImageSize` (a power of two; lowered when the source map is too coarse
    /// to fill every texel, see [`base_size`]).
    pub size: usize,
}

impl Default for IblOptions {
    fn default() -> Self {
        IblOptions { size: 128 }
    }
}

/// Cube faces of one size: `faces[f][row * size + col]`, linear RGB radiance.
#[derive(Debug, Clone, PartialEq)]
pub struct Cube {
    pub size: usize,
    pub faces: [Vec<[f32; 3]>; 6],
}

/// One mip level of the specular cube.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// Roughness this level was prefiltered for: k/(N − 1) for level k of N.
    pub roughness: f64,
    pub cube: Cube,
}

/// Everything one `EXT_lights_image_based` light holds, as numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Ibl {
    pub name: String,
    /// E_k of the unrotated (scaled, windowed) environment in the extension's convention.
    pub irradiance: [[f64; 3]; 9],
    /// Unit quaternion [x, y, z, w] (glTF axes): the environment is shown as L(R⁻¹ω).
    pub rotation: [f64; 4],
    /// Always 1: the data carry the radiance scale themselves.
    pub intensity: f64,
    /// Mip 0 (roughness 0) first; sizes halve.
    pub levels: Vec<Level>,
}

/// The extension's basis b_0 … b_8 at unit direction `d` (glTF axes), see the module docs.
#[must_use]
pub fn basis(d: DVec3) -> [f64; 9] {
    let c0 = 0.5 * (1.0 / PI).sqrt();
    let c1 = (3.0 / (4.0 * PI)).sqrt();
    let c2 = 0.5 * (15.0 / PI).sqrt();
    let c3 = 0.25 * (5.0 / PI).sqrt();
    let c4 = 0.25 * (15.0 / PI).sqrt();
    let (x, y, z) = (d.x, d.y, d.z);
    [
        c0,
        -c1 * y,
        c1 * z,
        -c1 * x,
        c2 * x * y,
        -c2 * y * z,
        c3 * (3.0 * z * z - 1.0),
        -c2 * x * z,
        c4 * (x * x - y * y),
    ]
}

/// Converts our radiance coefficients L (spec/conventions.md basis, any band count; missing
/// bands count as 0, bands above 2 are dropped) into the extension's irradiance coefficients
/// E_k = Â_l·(M(P)·L)_k, P(X, Y, Z) = (Y, Z, X):
///
/// band 0: E_0 = π·L_0; band 1: (E_1, E_2, E_3) = (2π/3)·(−L_2, −L_3, L_1);
/// band 2: (E_4 … E_8) = (π/4)·(−L_5, L_7, −½L_6 + (√3/2)L_8, −L_4, −(√3/2)L_6 − ½L_8).
#[must_use]
pub fn irradiance_coefficients(coeffs: &[[f64; 3]]) -> [[f64; 3]; 9] {
    let l = |i: usize| coeffs.get(i).copied().unwrap_or([0.0; 3]);
    let h = 0.75_f64.sqrt();
    let mut out = [[0.0; 3]; 9];
    for ch in 0..3 {
        let c = |i: usize| l(i)[ch];
        let a0 = clamped_cosine_zh(0);
        let a1 = clamped_cosine_zh(1);
        let a2 = clamped_cosine_zh(2);
        let e = [
            a0 * c(0),
            -a1 * c(2),
            -a1 * c(3),
            a1 * c(1),
            -a2 * c(5),
            a2 * c(7),
            a2 * (-0.5 * c(6) + h * c(8)),
            -a2 * c(4),
            a2 * (-h * c(6) - 0.5 * c(8)),
        ];
        for (o, v) in out.iter_mut().zip(e) {
            o[ch] = v;
        }
    }
    out
}

/// Irradiance at unit normal `n` from the extension's coefficients: Σ_k E_k·b_k(n).
#[must_use]
pub fn irradiance_at(e: &[[f64; 3]; 9], n: DVec3) -> [f64; 3] {
    let b = basis(n);
    let mut out = [0.0; 3];
    for (ek, bk) in e.iter().zip(b) {
        for ch in 0..3 {
            out[ch] += ek[ch] * bk;
        }
    }
    out
}

/// Direction (unit, glTF axes) and exact solid angle of texel (`col`, `row`) of face `face`
/// (0…5 = +X, −X, +Y, −Y, +Z, −Z) of a `size`×`size` cube, OpenGL orientation: with
/// s_c = 2(col + ½)/size − 1 and t_c = 2(row + ½)/size − 1 the unnormalised direction is
/// +X (1, −t_c, −s_c), −X (−1, −t_c, s_c), +Y (s_c, 1, t_c), −Y (s_c, −1, −t_c),
/// +Z (s_c, −t_c, 1), −Z (−s_c, −t_c, −1).
#[must_use]
pub fn face_texel(face: usize, size: usize, col: usize, row: usize) -> (DVec3, f64) {
    let n = size as f64;
    let (s0, s1) = (2.0 * col as f64 / n - 1.0, 2.0 * (col + 1) as f64 / n - 1.0);
    let (t0, t1) = (2.0 * row as f64 / n - 1.0, 2.0 * (row + 1) as f64 / n - 1.0);
    let (s, t) = (0.5 * (s0 + s1), 0.5 * (t0 + t1));
    let d = match face {
        0 => DVec3::new(1.0, -t, -s),
        1 => DVec3::new(-1.0, -t, s),
        2 => DVec3::new(s, 1.0, t),
        3 => DVec3::new(s, -1.0, -t),
        4 => DVec3::new(s, -t, 1.0),
        _ => DVec3::new(-s, -t, -1.0),
    };
    (d.normalize(), face_rect_solid_angle(s0, s1, t0, t1))
}

/// The cube texel containing direction `d` (any length > 0): (face, col, row), the OpenGL
/// major-axis selection (ties go to X, then Y). `None` for a zero or non-finite direction.
#[must_use]
pub fn texel_of(d: DVec3, size: usize) -> Option<(usize, usize, usize)> {
    if !d.is_finite() || d == DVec3::ZERO || size == 0 {
        return None;
    }
    let a = d.abs();
    let (face, sc, tc, ma) = if a.x >= a.y && a.x >= a.z {
        if d.x > 0.0 {
            (0, -d.z, -d.y, a.x)
        } else {
            (1, d.z, -d.y, a.x)
        }
    } else if a.y >= a.z {
        if d.y > 0.0 {
            (2, d.x, d.z, a.y)
        } else {
            (3, d.x, -d.z, a.y)
        }
    } else if d.z > 0.0 {
        (4, d.x, -d.y, a.z)
    } else {
        (5, -d.x, -d.y, a.z)
    };
    let n = size as f64;
    let cell = |c: f64| (((c / ma + 1.0) * 0.5 * n).floor().max(0.0) as usize).min(size - 1);
    Some((face, cell(sc), cell(tc)))
}

/// The specular base size: the largest power of two ≤ `max` and ≤ the map's native resolution
/// per cube face (equirect and angular: width/4 pixels per 90°; cube layouts: the face size).
#[must_use]
pub fn base_size(map: &LayoutMap, max: usize) -> usize {
    let (w, h) = (map.image.width, map.image.height);
    let native = match map.layout {
        super::Layout::Equirect | super::Layout::Angular => w / 4,
        l => l.face_size(w, h).unwrap_or(1),
    };
    let s = max.min(native).max(1);
    1 << s.ilog2()
}

/// Resamples `map` (times `scale`) into an s×s cube with exact solid angles: every source texel
/// (direction ω, solid angle ΔΩ from [`crate::env::Layout::texel`]) is binned into the cube
/// texel containing ω, and each cube texel is Σ L·ΔΩ / Σ ΔΩ of its bin (an area-weighted box
/// filter). A texel no source texel falls into (where the source is coarser than the cube,
/// e.g. an equirect map near the cube's corners) takes the value of the texel containing its
/// centre in the resampling at s/2 (recursively). `None` when the image does not fit its
/// layout or has no texels.
#[must_use]
pub fn resample(map: &LayoutMap, size: usize, scale: f64) -> Option<Cube> {
    let (w, h) = (map.image.width, map.image.height);
    map.layout.face_size(w, h).ok()?;
    if map.image.data.len() != w * h || size == 0 {
        return None;
    }
    let n = size * size;
    let mut sum = vec![[0.0_f64; 4]; 6 * n];
    for (row, px_row) in map.image.data.chunks_exact(w).enumerate() {
        for (col, p) in px_row.iter().enumerate() {
            let Some((d, dw)) = map.layout.texel(w, h, col, row) else {
                continue;
            };
            let Some((f, c, r)) = texel_of(d, size) else {
                continue;
            };
            let acc = &mut sum[f * n + r * size + c];
            for ch in 0..3 {
                acc[ch] += f64::from(p[ch]) * dw;
            }
            acc[3] += dw;
        }
    }
    let coarse = if sum.iter().any(|a| a[3] <= 0.0) {
        if size == 1 {
            return None;
        }
        Some(resample(map, size / 2, scale)?)
    } else {
        None
    };
    let faces: [Vec<[f32; 3]>; 6] = std::array::from_fn(|f| {
        sum[f * n..(f + 1) * n]
            .iter()
            .enumerate()
            .map(|(k, a)| match &coarse {
                Some(cc) if a[3] <= 0.0 => {
                    let (d, _) = face_texel(f, size, k % size, k / size);
                    texel_of(d, cc.size)
                        .and_then(|(g, c, r)| cc.faces[g].get(r * cc.size + c).copied())
                        .unwrap_or([0.0; 3])
                }
                _ => {
                    let k = scale / a[3];
                    [(a[0] * k) as f32, (a[1] * k) as f32, (a[2] * k) as f32]
                }
            })
            .collect()
    });
    Some(Cube { size, faces })
}

/// Halves a cube: each texel is the solid-angle-weighted mean of its four children.
#[must_use]
pub fn downsample(cube: &Cube) -> Cube {
    let s = (cube.size / 2).max(1);
    if cube.size < 2 {
        return cube.clone();
    }
    let faces: [Vec<[f32; 3]>; 6] = std::array::from_fn(|f| {
        let src = &cube.faces[f];
        let mut out = Vec::with_capacity(s * s);
        for row in 0..s {
            for col in 0..s {
                let mut acc = [0.0_f64; 3];
                let mut wsum = 0.0;
                for (dc, dr) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let (c, r) = (2 * col + dc, 2 * row + dr);
                    let (_, dw) = face_texel(f, cube.size, c, r);
                    let p = src.get(r * cube.size + c).copied().unwrap_or([0.0; 3]);
                    for ch in 0..3 {
                        acc[ch] += f64::from(p[ch]) * dw;
                    }
                    wsum += dw;
                }
                out.push([
                    (acc[0] / wsum) as f32,
                    (acc[1] / wsum) as f32,
                    (acc[2] / wsum) as f32,
                ]);
            }
        }
        out
    });
    Cube { size: s, faces }
}

/// The GGX prefilter weight of a source direction l for output direction R, as a function of
/// c = R·l with n = v = R (Karis 2013, "Real Shading in Unreal Engine 4"): the split-sum
/// prefiltered radiance is ∫ L(l)·D(h)·max(R·l, 0) dl / ∫ D(h)·max(R·l, 0) dl, h = (R + l)/|R + l|,
/// and (R·h)² = (1 + c)/2, D(h) = α² / (π·((R·h)²(α² − 1) + 1)²), α = roughness².
#[must_use]
pub fn ggx_weight(c: f64, alpha: f64) -> f64 {
    if c <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let nh2 = 0.5 * (1.0 + c);
    let d = nh2 * (a2 - 1.0) + 1.0;
    a2 / (PI * d * d) * c
}

/// GGX-prefilters `source` for `roughness` into a `size`×`size` cube: each output texel (centre
/// direction R) is Σ_j L_j·ΔΩ_j·w_j / Σ_j ΔΩ_j·w_j over every source texel j with
/// w_j = [`ggx_weight`](R·l_j, roughness²) — a deterministic quadrature of the split-sum integral
/// with exact texel solid angles. Roughness 0 is not a convolution: use the source itself.
#[must_use]
pub fn prefilter_ggx(source: &Cube, size: usize, roughness: f64) -> Cube {
    let alpha = (roughness * roughness).max(1e-4);
    let src: Vec<(DVec3, f64, [f64; 3])> = (0..6)
        .flat_map(|f| {
            (0..source.size * source.size).map(move |k| (f, k % source.size, k / source.size))
        })
        .map(|(f, c, r)| {
            let (d, dw) = face_texel(f, source.size, c, r);
            let p = source.faces[f]
                .get(r * source.size + c)
                .copied()
                .unwrap_or([0.0; 3]);
            (d, dw, [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])])
        })
        .collect();
    let n = size * size;
    let texels: Vec<[f32; 3]> = (0..6 * n)
        .into_par_iter()
        .map(|k| {
            let (f, rc) = (k / n, k % n);
            let (r_dir, _) = face_texel(f, size, rc % size, rc / size);
            let mut acc = [0.0_f64; 3];
            let mut wsum = 0.0;
            for (d, dw, p) in &src {
                let w = ggx_weight(r_dir.dot(*d), alpha) * dw;
                if w > 0.0 {
                    acc[0] += p[0] * w;
                    acc[1] += p[1] * w;
                    acc[2] += p[2] * w;
                    wsum += w;
                }
            }
            if wsum > 0.0 {
                [
                    (acc[0] / wsum) as f32,
                    (acc[1] / wsum) as f32,
                    (acc[2] / wsum) as f32,
                ]
            } else {
                [0.0; 3]
            }
        })
        .collect();
    let faces: [Vec<[f32; 3]>; 6] = std::array::from_fn(|f| texels[f * n..(f + 1) * n].to_vec());
    Cube { size, faces }
}

/// Mip sizes from `base` down to 16 (or to ⌈base/2⌉ for bases below 32; one level for 1).
#[must_use]
pub fn mip_sizes(base: usize) -> Vec<usize> {
    let smallest = if base >= 32 { 16 } else { (base / 2).max(1) };
    let mut v = vec![base.max(1)];
    while let Some(&s) = v.last() {
        if s / 2 < smallest || s < 2 {
            break;
        }
        v.push(s / 2);
    }
    v
}

/// Builds the light for `map` (times `scale`) whose stored SH environment is `sh` (already
/// rotated by `rotation`, scaled and windowed, as written to `EXT_sh_radiance_transfer`):
/// the irradiance of the unrotated `sh` (R⁻¹ applied exactly by SH rotation, so the two
/// extensions show the same diffuse lighting), `rotation` as the light's rotation, and the
/// specular cube: level 0 = [`resample`] at [`base_size`]; level k of N (roughness k/(N − 1))
/// = [`prefilter_ggx`] of the level-0 cube box-[`downsample`]d to
/// min(size_k, [`PREFILTER_SOURCE_MAX`]).
///
/// # Errors
/// When the map does not fit its layout.
pub fn build(
    name: &str,
    map: &LayoutMap,
    scale: f64,
    sh: &ShRgb,
    rotation: DQuat,
    opts: &IblOptions,
) -> std::result::Result<Ibl, String> {
    map.layout.face_size(map.image.width, map.image.height)?;
    let q = rotation.normalize();
    let unrotated = crate::math::rotate::rotate(&sh.coeffs, q.inverse());
    let base = base_size(map, opts.size);
    let cube0 = resample(map, base, scale).ok_or_else(|| "cannot resample the map".to_string())?;
    let sizes = mip_sizes(base);
    let last = (sizes.len().max(2) - 1) as f64;
    let mut levels = Vec::with_capacity(sizes.len());
    for (k, &s) in sizes.iter().enumerate() {
        let roughness = if sizes.len() == 1 {
            0.0
        } else {
            k as f64 / last
        };
        let cube = if k == 0 {
            cube0.clone()
        } else {
            let mut src = cube0.clone();
            while src.size > s.min(PREFILTER_SOURCE_MAX) {
                src = downsample(&src);
            }
            prefilter_ggx(&src, s, roughness)
        };
        levels.push(Level { roughness, cube });
    }
    Ok(Ibl {
        name: name.to_string(),
        irradiance: irradiance_coefficients(&unrotated),
        rotation: [q.x, q.y, q.z, q.w],
        intensity: 1.0,
        levels,
    })
}

/// Largest radiance RGBD can hold (Babylon.js `rgbdMaxRange`).
pub const RGBD_MAX: f32 = 255.0;

/// RGBD encoding of linear RGB as Babylon.js writes and reads it (`toRGBD`/`fromRGBD`):
/// D = clamp(⌊max(255 / max(r, g, b), 1)⌋ / 255, 0, 1), rgb' = (rgb·D)^(1/2.2) clamped to
/// [0, 1]; stored as round(255·rgb'), alpha 255·D. Values above [`RGBD_MAX`] clamp; negative
/// and NaN values are 0. Returns the bytes and whether the texel was clamped.
#[must_use]
pub fn rgbd_encode(rgb: [f32; 3]) -> ([u8; 4], bool) {
    let c = rgb.map(|v| if v.is_finite() { v.max(0.0) } else { 0.0 });
    let max_rgb = c[0].max(c[1]).max(c[2]).max(1e-7);
    let d = ((RGBD_MAX / max_rgb).max(1.0).floor() / 255.0).clamp(0.0, 1.0);
    let d_byte = (d * 255.0).round().clamp(1.0, 255.0) as u8;
    let d = f32::from(d_byte) / 255.0;
    let enc = |v: f32| ((v * d).powf(1.0 / 2.2).clamp(0.0, 1.0) * 255.0).round() as u8;
    (
        [enc(c[0]), enc(c[1]), enc(c[2]), d_byte],
        max_rgb > RGBD_MAX,
    )
}

/// Inverse of [`rgbd_encode`] (Babylon.js `fromRGBD`): (rgb/255)^2.2 / (a/255).
#[must_use]
pub fn rgbd_decode(p: [u8; 4]) -> [f32; 3] {
    let d = f32::from(p[3].max(1)) / 255.0;
    let dec = |v: u8| (f32::from(v) / 255.0).powf(2.2) / d;
    [dec(p[0]), dec(p[1]), dec(p[2])]
}

/// The RGBA8 bytes (row 0 first) of one face, and how many texels were clamped.
#[must_use]
pub fn rgbd_face(face: &[[f32; 3]]) -> (Vec<u8>, usize) {
    let mut out = Vec::with_capacity(face.len() * 4);
    let mut clamped = 0;
    for p in face {
        let (b, c) = rgbd_encode(*p);
        out.extend_from_slice(&b);
        clamped += usize::from(c);
    }
    (out, clamped)
}
