//! Projection of an equirectangular map onto SH by exact per-pixel solid angle (spec eq. "L_i").

use super::{EnvMap, ShRgb};
use glam::DVec3;

/// Unit glTF direction of equirectangular coordinates (u, v), the inverse of [`dir_to_uv`].
#[must_use]
pub fn uv_to_dir(u: f64, v: f64) -> DVec3 {
    let _ = (u, v);
    todo!("uv_to_dir")
}

/// three.js `equirectUv`: u = atan2(d.z, d.x)/(2π) + 0.5, v = asin(d.y)/π + 0.5.
#[must_use]
pub fn dir_to_uv(d: DVec3) -> (f64, f64) {
    let _ = d;
    todo!("dir_to_uv")
}

/// Projects `env` onto `bands` bands after rotating it by `rotate_y_deg` about +Y
/// (counter-clockwise seen from above).
#[must_use]
pub fn project(env: &EnvMap, bands: usize, rotate_y_deg: f64) -> ShRgb {
    let _ = (env, bands, rotate_y_deg);
    todo!("project")
}
