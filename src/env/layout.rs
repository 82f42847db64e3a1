//! Environment-map layouts besides the equirect fast path: Debevec angular light probes, cube
//! maps as a horizontal or vertical cross, and six faces stacked in a strip (OpenEXR's
//! `envmap=cube` layout). Axis mappings are pinned in spec/environment.md ("Layouts").
//!
//! Every layout maps a texel (col, row) to a direction (its centre) and an exact (cube) or
//! converged (angular) solid angle; [`project_layout`] then sums L·y_i(ω_texel)·ΔΩ_texel. Rows
//! are reduced in parallel and accumulated in row order (bit-identical at any thread count).
//!
//! Cube faces. A face is given by its forward axis F, right axis R and up axis U (glTF axes, all
//! seen from inside the cube, not mirrored: R = F × U). Texel (i, j) of an s×s face (i the
//! column, left → right; j the row, top → bottom) has face coordinates
//! x = 2(i + ½)/s − 1, y = 1 − 2(j + ½)/s and direction normalise(F + x·R + y·U). Its solid angle
//! is exact (the area of the gnomonic projection of a rectangle; Filament's CubemapUtils):
//!
//! ```text
//!   ΔΩ = A(x0, y0) − A(x0, y1) − A(x1, y0) + A(x1, y1),   A(x, y) = atan2(x·y, √(x² + y² + 1))
//!
//!        y1 +-----------+            x0 < x1, y0 < y1: the texel's corners on the face plane
//!           |  texel    |            at distance 1 from the centre; A(x, y) is the solid angle
//!        y0 +-----------+            of the rectangle [0, x]×[0, y] seen from the centre.
//!           x0          x1
//! ```

use super::{EnvMap, ShRgb};
use crate::math::sh::{num_coeffs, Basis};
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// How the pixels of an image map to directions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Layout {
    /// three.js equirect (2:1), the fast exact path of [`super::project::project`].
    Equirect,
    /// Debevec's angular map (1:1): the centre looks along −Z, a radius r ∈ [0, 1] of the
    /// inscribed disc is the angle π·r from −Z.
    Angular,
    /// 4:3 cross: row 1 holds +X, +Z, −X, −Z; +Y above +Z, −Y below +Z.
    CrossHorizontal,
    /// 3:4 cross: +Y at the top, then +X, +Z, −X, then −Y, then −Z (upside down) below +Z.
    CrossVertical,
    /// 1:6 strip of OpenEXR `envmap=cube` faces, top to bottom +X, −X, +Y, −Y, +Z, −Z.
    StripVertical,
    /// 6:1 strip, the same six faces (same orientations) left to right.
    StripHorizontal,
}

impl Layout {
    /// A short stable name (reports, `shbake env --json`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Layout::Equirect => "equirect",
            Layout::Angular => "angular",
            Layout::CrossHorizontal => "cross-horizontal",
            Layout::CrossVertical => "cross-vertical",
            Layout::StripVertical => "strip-vertical",
            Layout::StripHorizontal => "strip-horizontal",
        }
    }
}

/// The `--env-layout` choice: `auto` or a layout family (`cross` picks the horizontal or
/// vertical cross by aspect ratio; `faces` is six separate images, see [`strip_from_faces`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LayoutChoice {
    Auto,
    Equirect,
    Angular,
    Cross,
    Faces,
}

impl LayoutChoice {
    /// Parses `auto|equirect|angular|cross|faces`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "auto" => LayoutChoice::Auto,
            "equirect" => LayoutChoice::Equirect,
            "angular" => LayoutChoice::Angular,
            "cross" => LayoutChoice::Cross,
            "faces" => LayoutChoice::Faces,
            _ => return None,
        })
    }
}

/// A cube face: forward, right and up axes in glTF coordinates (R = F × U).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Face {
    pub forward: DVec3,
    pub right: DVec3,
    pub up: DVec3,
}

const fn face(forward: DVec3, right: DVec3, up: DVec3) -> Face {
    Face { forward, right, up }
}

const X: DVec3 = DVec3::X;
const Y: DVec3 = DVec3::Y;
const Z: DVec3 = DVec3::Z;
const NX: DVec3 = DVec3::NEG_X;
const NY: DVec3 = DVec3::NEG_Y;
const NZ: DVec3 = DVec3::NEG_Z;

/// OpenEXR's cube faces in strip order (ImfEnvmap.cpp, `CubeMap::direction` and
/// `pixelPosition`), which are read directly as glTF axes.
pub const STRIP_FACES: [Face; 6] = [
    face(X, Z, Y),   // +X
    face(NX, NZ, Y), // −X
    face(Y, X, Z),   // +Y (image top towards +Z)
    face(NY, X, NZ), // −Y (image top towards −Z)
    face(Z, NX, Y),  // +Z
    face(NZ, X, Y),  // −Z
];

/// Cells (column, row, face) of the horizontal cross, in face units.
pub const CROSS_HORIZONTAL: [(usize, usize, Face); 6] = [
    (1, 0, face(Y, NX, NZ)),
    (0, 1, face(X, Z, Y)),
    (1, 1, face(Z, NX, Y)),
    (2, 1, face(NX, NZ, Y)),
    (3, 1, face(NZ, X, Y)),
    (1, 2, face(NY, NX, Z)),
];

/// Cells (column, row, face) of the vertical cross, in face units.
pub const CROSS_VERTICAL: [(usize, usize, Face); 6] = [
    (1, 0, face(Y, NX, NZ)),
    (0, 1, face(X, Z, Y)),
    (1, 1, face(Z, NX, Y)),
    (2, 1, face(NX, NZ, Y)),
    (1, 2, face(NY, NX, Z)),
    (1, 3, face(NZ, NX, NY)),
];

impl Layout {
    /// The layout `auto` picks for a `width`×`height` image: an OpenEXR `envmap` attribute wins
    /// (`cube` → [`Layout::StripVertical`], `latlong` → [`Layout::Equirect`]); otherwise by
    /// aspect ratio: 2:1 equirect, 1:1 angular, 4:3 / 3:4 cross, 1:6 / 6:1 strip; anything
    /// else is read as equirect (the loader adds a note).
    #[must_use]
    pub fn detect(width: usize, height: usize, exr_envmap_cube: Option<bool>) -> Layout {
        match exr_envmap_cube {
            Some(true) => return Layout::StripVertical,
            Some(false) => return Layout::Equirect,
            None => {}
        }
        let (w, h) = (width, height);
        if w == 2 * h {
            Layout::Equirect
        } else if w == h {
            Layout::Angular
        } else if 3 * w == 4 * h {
            Layout::CrossHorizontal
        } else if 4 * w == 3 * h {
            Layout::CrossVertical
        } else if h == 6 * w {
            Layout::StripVertical
        } else if w == 6 * h {
            Layout::StripHorizontal
        } else {
            Layout::Equirect
        }
    }

    /// Resolves an explicit `--env-layout` choice for a `width`×`height` image.
    ///
    /// # Errors
    /// A message when the image cannot have that layout (e.g. `cross` on a 2:1 image).
    pub fn resolve(
        choice: LayoutChoice,
        width: usize,
        height: usize,
        exr_envmap_cube: Option<bool>,
    ) -> std::result::Result<Layout, String> {
        let l = match choice {
            LayoutChoice::Auto => Layout::detect(width, height, exr_envmap_cube),
            LayoutChoice::Equirect => Layout::Equirect,
            LayoutChoice::Angular => Layout::Angular,
            LayoutChoice::Cross => {
                if 3 * width == 4 * height {
                    Layout::CrossHorizontal
                } else if 4 * width == 3 * height {
                    Layout::CrossVertical
                } else {
                    return Err(format!(
                        "a cross layout needs a 4:3 or 3:4 image, this one is {width}x{height}"
                    ));
                }
            }
            LayoutChoice::Faces => {
                if height == 6 * width {
                    Layout::StripVertical
                } else if width == 6 * height {
                    Layout::StripHorizontal
                } else {
                    return Err(format!(
                        "a cube-face strip needs a 1:6 or 6:1 image, this one is {width}x{height}"
                    ));
                }
            }
        };
        l.face_size(width, height)?;
        Ok(l)
    }

    /// Face size in pixels for cube layouts (1 for the others), or why the size does not fit.
    ///
    /// # Errors
    /// When `width`×`height` does not have the layout's aspect ratio or is empty.
    pub fn face_size(self, width: usize, height: usize) -> std::result::Result<usize, String> {
        let (w, h) = (width, height);
        let ok = match self {
            Layout::Equirect => w > 0 && h > 0,
            Layout::Angular => w == h && w > 0,
            Layout::CrossHorizontal => w % 4 == 0 && 3 * w == 4 * h && w > 0,
            Layout::CrossVertical => h % 4 == 0 && 4 * w == 3 * h && w > 0,
            Layout::StripVertical => h == 6 * w && w > 0,
            Layout::StripHorizontal => w == 6 * h && h > 0,
        };
        if !ok {
            return Err(format!("a {w}x{h} image does not fit the {self:?} layout"));
        }
        Ok(match self {
            Layout::Equirect | Layout::Angular => 1,
            Layout::CrossHorizontal => w / 4,
            Layout::CrossVertical => w / 3,
            Layout::StripVertical => w,
            Layout::StripHorizontal => h,
        })
    }

    /// Direction (texel centre, unit, glTF axes) and solid angle of texel (col, row) of a
    /// `width`×`height` image, or `None` for texels outside the map (unused cross cells, the
    /// corners outside an angular map's disc). The size must fit (see [`Layout::face_size`]).
    #[must_use]
    pub fn texel(
        self,
        width: usize,
        height: usize,
        col: usize,
        row: usize,
    ) -> Option<(DVec3, f64)> {
        match self {
            Layout::Equirect => Some((
                super::pixel_dir(col, row, width, height),
                super::row_solid_angle(row, width, height),
            )),
            Layout::Angular => angular_texel(width, col, row),
            _ => {
                let s = self.face_size(width, height).ok()?;
                let (fc, fr) = (col / s, row / s);
                let f = match self {
                    Layout::CrossHorizontal => CROSS_HORIZONTAL
                        .iter()
                        .find(|c| c.0 == fc && c.1 == fr)
                        .map(|c| c.2)?,
                    Layout::CrossVertical => CROSS_VERTICAL
                        .iter()
                        .find(|c| c.0 == fc && c.1 == fr)
                        .map(|c| c.2)?,
                    Layout::StripVertical => *STRIP_FACES.get(fr)?,
                    Layout::StripHorizontal => *STRIP_FACES.get(fc)?,
                    Layout::Equirect | Layout::Angular => return None,
                };
                Some(face_texel(&f, s, col % s, row % s))
            }
        }
    }
}

/// Solid angle of the rectangle [0, x]×[0, y] on the face plane at distance 1.
fn area_element(x: f64, y: f64) -> f64 {
    (x * y).atan2((x * x + y * y + 1.0).sqrt())
}

/// Exact solid angle of the face-plane rectangle [x0, x1]×[y0, y1].
#[must_use]
pub fn face_rect_solid_angle(x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    area_element(x0, y0) - area_element(x0, y1) - area_element(x1, y0) + area_element(x1, y1)
}

/// Direction and exact solid angle of texel (i, j) of an s×s face.
#[must_use]
pub fn face_texel(f: &Face, s: usize, i: usize, j: usize) -> (DVec3, f64) {
    let sf = s as f64;
    let x0 = 2.0 * i as f64 / sf - 1.0;
    let x1 = 2.0 * (i + 1) as f64 / sf - 1.0;
    let y1 = 1.0 - 2.0 * j as f64 / sf;
    let y0 = 1.0 - 2.0 * (j + 1) as f64 / sf;
    let (x, y) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let d = (f.forward + f.right * x + f.up * y).normalize();
    (d, face_rect_solid_angle(x0, x1, y0, y1))
}

/// Debevec angular map: pixel centre (u, v) ∈ [−1, 1]² (v up), r = √(u² + v²) ≤ 1,
/// direction (u/r·sin πr, v/r·sin πr, −cos πr) (glTF axes; centre −Z, r = 1 is +Z). The area
/// element is dω = (π sin(πr)/r)·du dv, integrated over the pixel by an 8×8 midpoint rule
/// (16×16 on the pixels the unit circle crosses, clipped to r ≤ 1); pixels whose centre lies
/// outside the disc are skipped (their partial area goes to the neighbours' sub-samples).
fn angular_texel(size: usize, col: usize, row: usize) -> Option<(DVec3, f64)> {
    let s = size as f64;
    let to_uv = |c: f64, r: f64| (2.0 * c / s - 1.0, 1.0 - 2.0 * r / s);
    let (u, v) = to_uv(col as f64 + 0.5, row as f64 + 0.5);
    let r = (u * u + v * v).sqrt();
    // Corners' radii: does the circle cross this pixel?
    let half = 1.0 / s;
    let r_far = ((u.abs() + half).powi(2) + (v.abs() + half).powi(2)).sqrt();
    let r_near = ((u.abs() - half).max(0.0).powi(2) + (v.abs() - half).max(0.0).powi(2)).sqrt();
    if r_near >= 1.0 {
        return None;
    }
    let n = if r_far > 1.0 { 16 } else { 8 };
    let mut omega = 0.0;
    for a in 0..n {
        for b in 0..n {
            let (su, sv) = to_uv(
                col as f64 + (a as f64 + 0.5) / n as f64,
                row as f64 + (b as f64 + 0.5) / n as f64,
            );
            let sr = (su * su + sv * sv).sqrt();
            if sr > 1.0 {
                continue;
            }
            let jac = if sr < 1e-12 {
                PI * PI
            } else {
                PI * (PI * sr).sin() / sr
            };
            omega += jac;
        }
    }
    omega *= (2.0 / s) * (2.0 / s) / (n * n) as f64;
    if r > 1.0 {
        return Some((angular_dir(u / r, v / r), omega));
    }
    Some((angular_dir(u, v), omega))
}

fn angular_dir(u: f64, v: f64) -> DVec3 {
    let r = (u * u + v * v).sqrt();
    if r < 1e-300 {
        return DVec3::NEG_Z;
    }
    let (st, ct) = (PI * r).sin_cos();
    DVec3::new(u / r * st, v / r * st, -ct).normalize()
}

/// Projects an image of any layout onto `bands` bands: Σ_texels L·y_i(ω)·ΔΩ (equirect goes to
/// the exact pixel-patch path [`super::project::project`] instead).
///
/// # Errors
/// When the image size does not fit `layout` (see [`Layout::face_size`]).
///
/// # Panics
/// If `bands` is outside `1..=MAX_BANDS` or `image.data.len()` is not `width·height`.
pub fn project_layout(
    image: &EnvMap,
    layout: Layout,
    bands: usize,
) -> std::result::Result<ShRgb, String> {
    if layout == Layout::Equirect {
        return Ok(super::project::project(image, bands, 0.0));
    }
    let (w, h) = (image.width, image.height);
    layout.face_size(w, h)?;
    assert_eq!(
        image.data.len(),
        w * h,
        "EnvMap data length must be width·height"
    );
    let basis = Basis::new(bands);
    let n = num_coeffs(bands);
    let rows: Vec<Vec<[f64; 3]>> = image
        .data
        .par_chunks_exact(w)
        .enumerate()
        .map(|(row, px)| {
            let mut acc = vec![[0.0_f64; 3]; n];
            let mut y = vec![0.0_f64; n];
            for (col, p) in px.iter().enumerate() {
                let Some((d, dw)) = layout.texel(w, h, col, row) else {
                    continue;
                };
                basis.eval(d, &mut y);
                let l = [
                    f64::from(p[0]) * dw,
                    f64::from(p[1]) * dw,
                    f64::from(p[2]) * dw,
                ];
                for (a, yi) in acc.iter_mut().zip(&y) {
                    a[0] += l[0] * yi;
                    a[1] += l[1] * yi;
                    a[2] += l[2] * yi;
                }
            }
            acc
        })
        .collect();
    let mut coeffs = vec![[0.0_f64; 3]; n];
    for r in rows {
        for (c, a) in coeffs.iter_mut().zip(&r) {
            for ch in 0..3 {
                c[ch] += a[ch];
            }
        }
    }
    Ok(ShRgb { bands, coeffs })
}

/// Builds a [`Layout::StripVertical`] image from six square faces given in the order
/// +X, −X, +Y, −Y, +Z, −Z (glTF axes), each oriented as in [`STRIP_FACES`] (for +X, −X, +Z, −Z:
/// seen from inside with +Y up, i.e. as in the horizontal cross; +Y with its top towards +Z,
/// −Y with its top towards −Z).
///
/// # Errors
/// When the faces are not square or not all the same size.
pub fn strip_from_faces(faces: &[EnvMap; 6]) -> std::result::Result<EnvMap, String> {
    let s = faces[0].width;
    for (k, f) in faces.iter().enumerate() {
        if f.width != s || f.height != s || f.data.len() != s * s || s == 0 {
            return Err(format!(
                "cube face {k} is {}x{}; all six faces must be square and {s}x{s}",
                f.width, f.height
            ));
        }
    }
    let mut data = Vec::with_capacity(6 * s * s);
    for f in faces {
        data.extend_from_slice(&f.data);
    }
    Ok(EnvMap {
        width: s,
        height: 6 * s,
        data,
    })
}

/// Draws `f(direction)` at every texel centre of a `width`×`height` image of `layout` (texels
/// outside the map are 0): the inverse of the layout mapping, for tests and conversions.
#[must_use]
pub fn draw(layout: Layout, width: usize, height: usize, f: impl Fn(DVec3) -> [f32; 3]) -> EnvMap {
    let mut data = vec![[0.0_f32; 3]; width * height];
    for row in 0..height {
        for col in 0..width {
            if let Some((d, _)) = layout.texel(width, height, col, row) {
                data[row * width + col] = f(d);
            }
        }
    }
    EnvMap {
        width,
        height,
        data,
    }
}
