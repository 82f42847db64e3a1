//! The lighting branch: environment maps and their projection onto SH.
//!
//! `load` is the only module of shbake that touches `image` and `exr`; `project` and `default`
//! are pure. The layout, quadrature and default environment are pinned in
//! `spec/environment.md`.

pub mod default;
pub mod ibl;
pub mod layout;
pub mod lights;
pub mod load;
pub mod project;
pub mod sampling;

pub use default::{default_env, default_radiance, write_default_samples};
pub use layout::{project_layout, Layout, LayoutChoice};
pub use load::{
    load, load_env, load_faces, load_with_report, write_exr, write_hdr, Format, LoadOptions,
    LoadReport,
};
pub use project::{
    dir_to_uv, pixel_dir, project, project_quat, reconstruct, reconstruct_into, rotate_sh,
    row_solid_angle, uv_to_dir, LatitudeRule,
};

use glam::{DQuat, DVec3};

/// A linear-radiance RGB environment map in three.js's equirectangular layout
/// (spec: "Environment mapping"): row 0 is the top (v = 1), `data[row * width + col]`.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvMap {
    pub width: usize,
    pub height: usize,
    pub data: Vec<[f32; 3]>,
}

impl EnvMap {
    /// A map whose pixel (col, row) holds `f(pixel_dir(col, row))`, the radiance at the pixel
    /// centre's direction (see [`project::pixel_dir`]). Rows are generated top to bottom.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(DVec3) -> [f32; 3]) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for row in 0..height {
            for col in 0..width {
                data.push(f(project::pixel_dir(col, row, width, height)));
            }
        }
        EnvMap {
            width,
            height,
            data,
        }
    }

    /// A `width`×`height` map of constant radiance `rgb`.
    #[must_use]
    pub fn constant(width: usize, height: usize, rgb: [f32; 3]) -> Self {
        EnvMap {
            width,
            height,
            data: vec![rgb; width * height],
        }
    }

    /// Pixel (col, row), or `None` outside the map.
    #[must_use]
    pub fn get(&self, col: usize, row: usize) -> Option<[f32; 3]> {
        if col >= self.width || row >= self.height {
            return None;
        }
        self.data.get(row * self.width + col).copied()
    }
}

/// RGB SH coefficients of a projected environment, L_i = ∫ L(ω)·y_i(ω) dω.
#[derive(Debug, Clone, PartialEq)]
pub struct ShRgb {
    pub bands: usize,
    /// n² entries of [r, g, b], in [`crate::math::sh::index`] order.
    pub coeffs: Vec<[f64; 3]>,
}

impl ShRgb {
    /// Multiplies every coefficient by `factor` (projection is linear, so this equals scaling
    /// the map).
    pub fn scale(&mut self, factor: f64) {
        for c in &mut self.coeffs {
            for v in c.iter_mut() {
                *v *= factor;
            }
        }
    }
}

/// The radiance scale of `--env-intensity X --env-exposure EV`: X·2^EV.
#[must_use]
pub fn intensity_scale(intensity: f64, exposure_ev: f64) -> f64 {
    intensity * exposure_ev.exp2()
}

/// An image together with its layout (what [`load_env`] returns).
#[derive(Debug, Clone, PartialEq)]
pub struct LayoutMap {
    pub layout: Layout,
    pub image: EnvMap,
}

impl LayoutMap {
    /// Projects the map onto `bands` bands, rotated by `q` (glTF axes, L'(ω) = L(R⁻¹ω)): the
    /// equirect exact pixel-patch path for [`Layout::Equirect`], [`project_layout`] otherwise,
    /// followed by the SH rotation.
    ///
    /// # Errors
    /// When the image does not fit its layout (cannot happen for maps from [`load_env`]).
    pub fn project(&self, bands: usize, q: DQuat) -> std::result::Result<ShRgb, String> {
        let sh = project_layout(&self.image, self.layout, bands)?;
        Ok(if q == DQuat::IDENTITY {
            sh
        } else {
            rotate_sh(&sh, q)
        })
    }
}
