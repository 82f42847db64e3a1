//! The camera model, identical to three.js's `PerspectiveCamera` (with `zoom = 1`, no film offset,
//! no view offset) placed with `Object3D.lookAt`.
//!
//! * View: three.js `Matrix4.lookAt(eye, target, up)`: camera `z = normalize(eye − target)`,
//!   `x = normalize(up × z)`, `y = z × x`; the camera looks down its −Z axis. The degenerate cases
//!   are handled as three.js does (`eye == target` → `z = +Z`; `up ∥ z` → nudge `z` by 1e-4).
//! * Projection: three.js `PerspectiveCamera.updateProjectionMatrix` → `makePerspective`
//!   (WebGL clip space): `top = near·tan(fov_y/2)`, `right = aspect·top`, and
//!   `P = [[n/right,0,0,0],[0,n/top,0,0],[0,0,−(f+n)/(f−n),−2fn/(f−n)],[0,0,−1,0]]`;
//!   NDC is `[-1,1]³` after the divide by `w = −z_camera`.
//! * Viewport: `aspect = width / height` of the image; pixel `x = (ndc_x + 1)/2 · width`,
//!   `y = (1 − ndc_y)/2 · height` (row 0 at the top, as in a canvas screenshot), pixel `(i, j)`
//!   has its centre at `(i + 0.5, j + 0.5)`.
//!
//! All of this is evaluated in `f64`.

use glam::{DMat4, DVec3, DVec4, Vec3};

use crate::error::{Error, Result};

/// A perspective camera with three.js `PerspectiveCamera` semantics (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Camera position, world space.
    pub eye: Vec3,
    /// Point the camera looks at, world space.
    pub target: Vec3,
    /// Up direction (three.js `camera.up`, normally +Y).
    pub up: Vec3,
    /// Vertical field of view in degrees (three.js `fov`).
    pub fov_y_deg: f32,
    /// Near clip distance (> 0).
    pub near: f32,
    /// Far clip distance (> near).
    pub far: f32,
}

/// Vertical field of view used by [`Camera::framing`], degrees.
pub const FRAMING_FOV_Y_DEG: f32 = 45.0;
/// Azimuth of the [`Camera::framing`] view direction from +Z toward +X, degrees.
pub const FRAMING_AZIMUTH_DEG: f64 = 35.0;
/// Elevation of the [`Camera::framing`] view direction above the XZ plane, degrees.
pub const FRAMING_ELEVATION_DEG: f64 = 25.0;
/// [`Camera::framing`] keeps the bounds inside the central 1/margin of the image in each axis.
pub const FRAMING_MARGIN: f64 = 1.05;

impl Camera {
    /// A three-quarter view of the axis-aligned box `[bounds_min, bounds_max]` for an image of
    /// the given `aspect` (= width / height): looking at the box centre from the front-right and
    /// above (azimuth [`FRAMING_AZIMUTH_DEG`] from +Z toward +X, elevation
    /// [`FRAMING_ELEVATION_DEG`]; glTF assets face +Z), up +Y, fov [`FRAMING_FOV_Y_DEG`].
    ///
    /// The distance is the smallest at which all eight corners project inside the image shrunk
    /// by [`FRAMING_MARGIN`]: with the camera frame fixed by the direction, a corner at offset
    /// (x, y, z) from the centre in camera axes (z toward the eye) is inside when
    /// `|x| ≤ (d − z)·tan(fov_x/2)/margin` and likewise for y, so
    /// `d = max(|x|·margin/tan(fov_x/2), |y|·margin/tan(fov_y/2)) + z` over the corners. Near and far
    /// bracket the corners' depths. Empty, inverted or non-finite bounds frame the unit cube at the
    /// origin; a zero-size box is treated as a cube of side 2.
    #[must_use]
    pub fn framing(bounds_min: Vec3, bounds_max: Vec3, aspect: f32) -> Camera {
        let (lo, hi) = (bounds_min.as_dvec3(), bounds_max.as_dvec3());
        let valid = lo.is_finite() && hi.is_finite() && lo.cmple(hi).all();
        let (lo, hi) = if valid {
            (lo, hi)
        } else {
            (DVec3::splat(-0.5), DVec3::splat(0.5))
        };
        let centre = 0.5 * (lo + hi);
        let mut half = 0.5 * (hi - lo);
        let radius = half.length();
        if radius.is_nan() || radius <= 0.0 || radius.is_infinite() {
            half = DVec3::ONE;
        }
        let radius = half.length();
        let aspect = if aspect.is_finite() && aspect > 0.0 {
            f64::from(aspect)
        } else {
            1.0
        };
        let tan_y = (0.5 * f64::from(FRAMING_FOV_Y_DEG).to_radians()).tan();
        let tan_x = tan_y * aspect;
        let (az, el) = (
            FRAMING_AZIMUTH_DEG.to_radians(),
            FRAMING_ELEVATION_DEG.to_radians(),
        );
        // Camera axes: back (toward the eye), right = up × back, true up = back × right.
        let back = DVec3::new(az.sin() * el.cos(), el.sin(), az.cos() * el.cos());
        let right = DVec3::Y.cross(back).normalize();
        let up = back.cross(right);
        let mut distance = 0.0f64;
        let mut zs = [0.0f64; 8];
        for (k, zk) in zs.iter_mut().enumerate() {
            let sign = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
            let o = DVec3::new(sign(1) * half.x, sign(2) * half.y, sign(4) * half.z);
            let (x, y, z) = (o.dot(right), o.dot(up), o.dot(back));
            let need = (x.abs() / tan_x).max(y.abs() / tan_y) * FRAMING_MARGIN + z;
            distance = distance.max(need);
            *zk = z;
        }
        // Keep every corner at least 5 % of the radius in front of the eye.
        let z_max = zs.iter().copied().fold(f64::MIN, f64::max);
        let z_min = zs.iter().copied().fold(f64::MAX, f64::min);
        distance = distance.max(z_max + 0.05 * radius);
        let eye = centre + distance * back;
        let near = 0.5 * (distance - z_max);
        let far = 2.0 * (distance - z_min);
        Camera {
            eye: eye.as_vec3(),
            target: centre.as_vec3(),
            up: Vec3::Y,
            fov_y_deg: FRAMING_FOV_Y_DEG,
            near: near as f32,
            far: far as f32,
        }
    }

    /// Checks that the camera is usable: finite fields, `0 < fov_y_deg < 180`,
    /// `0 < near < far`, non-zero `up`.
    pub fn validate(&self) -> Result<()> {
        let finite = self.eye.is_finite()
            && self.target.is_finite()
            && self.up.is_finite()
            && self.fov_y_deg.is_finite()
            && self.near.is_finite()
            && self.far.is_finite();
        if !finite {
            return Err(Error::Usage(format!(
                "camera has non-finite fields: {self:?}"
            )));
        }
        if !(self.fov_y_deg > 0.0 && self.fov_y_deg < 180.0) {
            return Err(Error::Usage(format!(
                "camera fov_y_deg must be in (0, 180), got {}",
                self.fov_y_deg
            )));
        }
        if !(self.near > 0.0 && self.far > self.near) {
            return Err(Error::Usage(format!(
                "camera needs 0 < near < far, got near {} far {}",
                self.near, self.far
            )));
        }
        if self.up.length_squared() == 0.0 {
            return Err(Error::Usage("camera up vector is zero".into()));
        }
        Ok(())
    }

    /// World → camera matrix (the inverse of three.js's `camera.matrixWorld` after `lookAt`).
    #[must_use]
    pub fn view_matrix(&self) -> DMat4 {
        let eye = self.eye.as_dvec3();
        let up = self.up.as_dvec3();
        let mut z = eye - self.target.as_dvec3();
        if z.length_squared() == 0.0 {
            z.z = 1.0;
        }
        z = z.normalize();
        let mut x = up.cross(z);
        if x.length_squared() == 0.0 {
            if up.z.abs() == 1.0 {
                z.x += 0.0001;
            } else {
                z.z += 0.0001;
            }
            z = z.normalize();
            x = up.cross(z);
        }
        x = x.normalize();
        let y = z.cross(x);
        // Rows x, y, z of the rotation's transpose; translation −Rᵀ·eye.
        DMat4::from_cols(
            DVec4::new(x.x, y.x, z.x, 0.0),
            DVec4::new(x.y, y.y, z.y, 0.0),
            DVec4::new(x.z, y.z, z.z, 0.0),
            DVec4::new(-x.dot(eye), -y.dot(eye), -z.dot(eye), 1.0),
        )
    }

    /// Camera → clip matrix of three.js `makePerspective` for `aspect` = width / height.
    #[must_use]
    pub fn projection_matrix(&self, aspect: f64) -> DMat4 {
        let (n, f) = (f64::from(self.near), f64::from(self.far));
        let top = n * (0.5 * f64::from(self.fov_y_deg)).to_radians().tan();
        let height = 2.0 * top;
        let width = aspect * height;
        let left = -0.5 * width;
        let right = left + width;
        let bottom = top - height;
        let x = 2.0 * n / (right - left);
        let y = 2.0 * n / (top - bottom);
        let a = (right + left) / (right - left);
        let b = (top + bottom) / (top - bottom);
        let c = -(f + n) / (f - n);
        let d = -2.0 * f * n / (f - n);
        DMat4::from_cols(
            DVec4::new(x, 0.0, 0.0, 0.0),
            DVec4::new(0.0, y, 0.0, 0.0),
            DVec4::new(a, b, c, -1.0),
            DVec4::new(0.0, 0.0, d, 0.0),
        )
    }

    /// World → clip matrix, `projection · view`.
    #[must_use]
    pub fn view_projection(&self, aspect: f64) -> DMat4 {
        self.projection_matrix(aspect) * self.view_matrix()
    }
}
