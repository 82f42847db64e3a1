//! Dominant small sources of an environment map (a sun, studio lamps), taken out as analytic
//! directional lights: SH needs ever more bands for a small bright source, a directional light
//! holds it in a direction, an RGB irradiance and an angular radius. Pure: an [`EnvMap`] in,
//! the lights and the residual map out.
//!
//! The rule, on an equirectangular map (three.js mapping, [`super::project::pixel_dir`]):
//! 1. Luminance Y = 0.2126 R + 0.7152 G + 0.0722 B (Rec. 709); the map's mean radiance
//!    Ȳ = ∫ Y dω / 4π with exact pixel solid angles ([`super::project::row_solid_angle`]).
//! 2. A pixel is bright when Y > [`BRIGHT`]·Ȳ; bright pixels form lobes by 8-connectivity
//!    (longitude wraps).
//! 3. Each lobe is filled with its surroundings: the mean radiance of the pixels within
//!    [`RING`] pixels of it that are not bright. Its light takes what lies above that fill:
//!    irradiance E = Σ (L − fill)·ΔΩ over the lobe (per channel, spec: "irradiance … in the
//!    units of the coefficients"), direction the unit mean of the pixel directions weighted by
//!    their excess luminance, angular radius that of the uniform disc with the excess's angular
//!    spread: on a disc of radius α around d, cos θ is uniform on [cos α, 1], so
//!    α = acos(1 − 2·m) with m the excess-weighted mean of 1 − d·ω over the lobe (each
//!    pixel's own extent included). A lobe is a bright core in a fainter glow; the spread
//!    follows the energy, which casts the penumbrae, where a disc of the lobe's whole solid
//!    angle would blur the shadow of `pedestrian_overpass_1k.hdr`'s sun over 2.9° instead of
//!    0.69° (docs/lights.md).
//! 4. A lobe is a light when its excess carries at least [`MIN_SHARE`] of the map's power
//!    ∫ Y dω within at most [`MAX_SOLID_ANGLE`]; the strongest `max` such lobes are taken.
//!
//! The residual map is the input with each taken lobe's pixels replaced by its fill, so the
//! lights plus the residual are the map, pixel for pixel: energy is conserved exactly, and
//! the SH projection of the map equals the residual's plus that of the lobes' excess.

use super::project::{pixel_dir, row_solid_angle};
use super::sampling::luminance;
use super::EnvMap;
use glam::DVec3;
use std::f64::consts::{PI, TAU};

/// Lights `--lights auto` takes at most.
pub const AUTO_MAX: usize = 4;
/// A pixel is bright above this multiple of the map's mean luminance.
pub const BRIGHT: f64 = 20.0;
/// A light carries at least this share of the map's power.
pub const MIN_SHARE: f64 = 0.1;
/// A light subtends at most this solid angle in steradians (a disc of 5° radius).
pub const MAX_SOLID_ANGLE: f64 = TAU * (1.0 - 0.996_194_698_091_745_5); // 2π(1 − cos 5°)
/// Width in pixels of the ring whose radiance fills a lobe.
pub const RING: usize = 2;

/// An extracted light.
#[derive(Debug, Clone, PartialEq)]
pub struct Light {
    /// Unit direction towards the light, glTF axes.
    pub direction: DVec3,
    /// E = ∫ (L − fill) dω over the lobe, linear RGB.
    pub irradiance: [f64; 3],
    /// Radius of the uniform disc with the excess's angular spread (module docs), radians.
    pub angular_radius: f64,
    /// The lobe's solid angle, steradians.
    pub solid_angle: f64,
    /// Share of the map's power ∫ Y dω the light carries.
    pub share: f64,
    /// The lobe's pixels (row-major indices), their radiance in the map, and the fill that
    /// replaces them in the residual.
    pub pixels: Vec<usize>,
    pub values: Vec<[f32; 3]>,
    pub fill: [f32; 3],
}

/// `residual` with the pixels of `lights` given back their radiance: the map they were
/// taken from.
#[must_use]
pub fn restore(residual: &EnvMap, lights: &[Light]) -> EnvMap {
    let mut map = residual.clone();
    for l in lights {
        for (&p, &v) in l.pixels.iter().zip(&l.values) {
            if let Some(px) = map.data.get_mut(p) {
                *px = v;
            }
        }
    }
    map
}

/// The lights of a map and what remains of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Extraction {
    /// Strongest first.
    pub lights: Vec<Light>,
    /// The map with each light's pixels replaced by its fill.
    pub residual: EnvMap,
}

/// The lights of `env` by the rule of this module, at most `max` (0: none).
#[must_use]
pub fn extract(env: &EnvMap, max: usize) -> Extraction {
    let (w, h) = (env.width, env.height);
    let mut out = Extraction {
        lights: Vec::new(),
        residual: env.clone(),
    };
    if max == 0 || w == 0 || h == 0 || env.data.len() != w * h {
        return out;
    }
    let d_omega: Vec<f64> = (0..h).map(|r| row_solid_angle(r, w, h)).collect();
    let power: f64 = env
        .data
        .iter()
        .enumerate()
        .map(|(i, &c)| luminance(c).max(0.0) * d_omega[i / w])
        .sum();
    if !(power > 0.0 && power.is_finite()) {
        return out;
    }
    let threshold = BRIGHT * power / (4.0 * PI);
    let bright: Vec<bool> = env.data.iter().map(|&c| luminance(c) > threshold).collect();
    let mut candidates: Vec<Light> = lobes(&bright, w, h)
        .into_iter()
        .filter_map(|pixels| light_of(env, &bright, &d_omega, pixels, power))
        .filter(|l| l.share >= MIN_SHARE && l.solid_angle <= MAX_SOLID_ANGLE)
        .collect();
    candidates.sort_by(|a, b| b.share.total_cmp(&a.share));
    candidates.truncate(max);
    for l in &candidates {
        for &p in &l.pixels {
            out.residual.data[p] = l.fill;
        }
    }
    out.lights = candidates;
    out
}

/// 8-connected components of `bright` (longitude wraps), each as its pixel indices in
/// row-major order.
fn lobes(bright: &[bool], w: usize, h: usize) -> Vec<Vec<usize>> {
    let mut seen = vec![false; bright.len()];
    let mut out = Vec::new();
    for start in 0..bright.len() {
        if !bright[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        let mut stack = vec![start];
        let mut lobe = Vec::new();
        while let Some(p) = stack.pop() {
            lobe.push(p);
            let (r, c) = (p / w, p % w);
            for dr in [-1i64, 0, 1] {
                let rr = r as i64 + dr;
                if rr < 0 || rr >= h as i64 {
                    continue;
                }
                for dc in [w - 1, 0, 1] {
                    let q = rr as usize * w + (c + dc) % w;
                    if bright[q] && !seen[q] {
                        seen[q] = true;
                        stack.push(q);
                    }
                }
            }
        }
        lobe.sort_unstable();
        out.push(lobe);
    }
    out
}

/// The light of one lobe (`None` when nothing lies above its fill).
fn light_of(
    env: &EnvMap,
    bright: &[bool],
    d_omega: &[f64],
    pixels: Vec<usize>,
    power: f64,
) -> Option<Light> {
    let (w, h) = (env.width, env.height);
    // The ring: non-bright pixels within RING of the lobe.
    let mut ring = std::collections::BTreeSet::new();
    let k = RING as i64;
    for &p in &pixels {
        let (r, c) = ((p / w) as i64, (p % w) as i64);
        for dr in -k..=k {
            let rr = r + dr;
            if rr < 0 || rr >= h as i64 {
                continue;
            }
            for dc in -k..=k {
                let q = rr as usize * w + (c + dc).rem_euclid(w as i64) as usize;
                if !bright[q] {
                    ring.insert(q);
                }
            }
        }
    }
    let mut fill = [0.0f64; 3];
    let mut weight = 0.0;
    for &q in &ring {
        let dw = d_omega[q / w];
        for (f, v) in fill.iter_mut().zip(env.data[q]) {
            *f += f64::from(v) * dw;
        }
        weight += dw;
    }
    if weight > 0.0 {
        fill.iter_mut().for_each(|f| *f /= weight);
    }
    let fill32 = fill.map(|f| f as f32);
    let mut irradiance = [0.0f64; 3];
    let mut dir = DVec3::ZERO;
    let mut solid_angle = 0.0;
    let mut excess_power = 0.0;
    for &p in &pixels {
        let dw = d_omega[p / w];
        let c = env.data[p];
        for ch in 0..3 {
            irradiance[ch] += (f64::from(c[ch]) - f64::from(fill32[ch])) * dw;
        }
        let excess = (luminance(c) - luminance(fill32)).max(0.0) * dw;
        dir += pixel_dir(p % w, p / w, w, h) * excess;
        excess_power += excess;
        solid_angle += dw;
    }
    let direction = dir.try_normalize()?;
    // The disc with the excess's spread: on a uniform cap of radius α, cos θ is uniform on
    // [cos α, 1], so mean(1 − cos θ) = (1 − cos α)/2. A pixel of angular size a × b spreads
    // its own light too: 1 − cos θ ≈ θ²/2, and θ² over the pixel averages that of its
    // centre plus (a² + b²)/12, so a source of one pixel is not a point.
    let mut spread = 0.0;
    for &p in &pixels {
        let (col, row) = (p % w, p / w);
        let excess = (luminance(env.data[p]) - luminance(fill32)).max(0.0) * d_omega[row];
        let centre = pixel_dir(col, row, w, h);
        // a along the row (2π/w at the pixel's latitude, cos λ = √(1 − y²)), b along a column.
        let a = TAU / w as f64 * (1.0 - centre.y * centre.y).max(0.0).sqrt();
        let b = PI / h as f64;
        spread += excess * ((1.0 - centre.dot(direction)) + (a * a + b * b) / 24.0);
    }
    let mean_spread = if excess_power > 0.0 {
        spread / excess_power
    } else {
        0.0
    };
    Some(Light {
        direction,
        irradiance,
        angular_radius: (1.0 - 2.0 * mean_spread).clamp(-1.0, 1.0).acos(),
        solid_angle,
        share: excess_power / power,
        values: pixels.iter().map(|&p| env.data[p]).collect(),
        pixels,
        fill: fill32,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A blue-white sky gradient plus a sun of `radius` degrees at `sun` carrying radiance
    /// `sun_radiance` (pixel centres inside the disc).
    fn sky(sun: DVec3, radius_deg: f64, sun_radiance: f32) -> EnvMap {
        let cos_r = radius_deg.to_radians().cos();
        EnvMap::from_fn(1024, 512, |d| {
            let base = if d.y > 0.0 {
                [0.4 + 0.4 * d.y as f32, 0.6 + 0.3 * d.y as f32, 1.0]
            } else {
                [0.3, 0.25, 0.2]
            };
            if d.dot(sun) >= cos_r {
                base.map(|b| b + sun_radiance)
            } else {
                base
            }
        })
    }

    #[test]
    fn a_sun_is_found_where_it_is_with_its_energy() {
        let sun = DVec3::new(1.0, 1.0, 0.5).normalize();
        let env = sky(sun, 0.5, 40_000.0);
        let x = extract(&env, 4);
        assert_eq!(
            x.lights.len(),
            1,
            "{:?}",
            x.lights.iter().map(|l| l.share).collect::<Vec<_>>()
        );
        let l = &x.lights[0];
        assert!(
            l.direction.angle_between(sun) < 0.5f64.to_radians(),
            "{}",
            l.direction
        );
        // The map's own sun energy: the added radiance times the disc's pixel solid angles.
        let cos_r = 0.5f64.to_radians().cos();
        let mut e = 0.0;
        for r in 0..env.height {
            for c in 0..env.width {
                if pixel_dir(c, r, env.width, env.height).dot(sun) >= cos_r {
                    e += 40_000.0 * row_solid_angle(r, env.width, env.height);
                }
            }
        }
        for ch in 0..3 {
            assert!(
                (l.irradiance[ch] / e - 1.0).abs() < 0.01,
                "{:?} vs {e}",
                l.irradiance
            );
        }
        // The disc's radius, to a third of a pixel (0.35°).
        assert!(
            (l.angular_radius.to_degrees() - 0.5).abs() < 0.12,
            "{}°",
            l.angular_radius.to_degrees()
        );
        // Energy: lights plus residual are the map, pixel for pixel.
        let total = |m: &EnvMap| -> [f64; 3] {
            let mut t = [0.0; 3];
            for (i, c) in m.data.iter().enumerate() {
                for ch in 0..3 {
                    t[ch] += f64::from(c[ch]) * row_solid_angle(i / m.width, m.width, m.height);
                }
            }
            t
        };
        let (a, b) = (total(&env), total(&x.residual));
        for ch in 0..3 {
            let rel = (b[ch] + l.irradiance[ch] - a[ch]).abs() / a[ch];
            assert!(rel < 1e-6, "channel {ch}: {rel}");
        }
    }

    /// The map's projection is the residual's plus the light's (a directional light of E at
    /// its direction: the disc's 0.5° changes bands ≤ 4 by < 1e-4), to 0.1% of the largest.
    #[test]
    fn lights_plus_residual_project_to_the_map() {
        let sun = DVec3::new(-0.3, 0.8, 0.6).normalize();
        let env = sky(sun, 0.5, 40_000.0);
        let x = extract(&env, 4);
        let bands = 5;
        let full = super::super::project::project(&env, bands, 0.0);
        let rest = super::super::project::project(&x.residual, bands, 0.0);
        let l = &x.lights[0];
        let light = crate::math::lights::directional(l.direction, l.irradiance, bands);
        let largest = full
            .coeffs
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        for (i, ((f, r), d)) in full.coeffs.iter().zip(&rest.coeffs).zip(&light).enumerate() {
            for ch in 0..3 {
                let err = (f[ch] - r[ch] - d[ch]).abs() / largest;
                assert!(err < 1e-3, "coefficient {i} channel {ch}: {err}");
            }
        }
    }

    /// A bright glow around the sun joins its lobe but carries little of its energy: the
    /// light's radius follows the energy, not the glow's extent, so its shadows keep about the
    /// sun's penumbrae.
    #[test]
    fn the_radius_follows_the_core_not_the_glow() {
        let sun = DVec3::new(0.5, 0.6, -0.6).normalize();
        let (core, glow) = (0.5f64.to_radians().cos(), 3.0f64.to_radians().cos());
        let env = EnvMap::from_fn(1024, 512, |d| {
            let c = d.dot(sun);
            let v = if c >= core {
                40_000.0
            } else if c >= glow {
                40.0
            } else {
                0.5
            };
            [v; 3]
        });
        let x = extract(&env, 4);
        assert_eq!(x.lights.len(), 1);
        let l = &x.lights[0];
        // The lobe is the whole glow…
        let glow_disc = TAU * (1.0 - glow);
        assert!(
            (l.solid_angle / glow_disc - 1.0).abs() < 0.05,
            "{} sr vs {glow_disc}",
            l.solid_angle
        );
        // …but the light is near the core: the glow's 3.5% of the excess, at up to 3°, adds
        // its share of the second moment (a penumbra's blur), which widens the disc to about
        // 0.73°, not to the glow's 3°.
        let r = l.angular_radius.to_degrees();
        assert!((0.6..0.85).contains(&r), "{r}°");
    }

    #[test]
    fn a_soft_sky_has_no_light_and_off_takes_none() {
        let soft = sky(DVec3::Y, 0.0, 0.0);
        let x = extract(&soft, 4);
        assert!(x.lights.is_empty());
        assert_eq!(x.residual, soft);
        let sunny = sky(DVec3::Y, 0.5, 40_000.0);
        assert!(extract(&sunny, 0).lights.is_empty());
        // A faint sun carries too small a share of the power.
        assert!(extract(&sky(DVec3::Y, 0.5, 100.0), 4).lights.is_empty());
    }

    #[test]
    fn the_strongest_lobes_are_taken_up_to_max() {
        let a = DVec3::new(1.0, 0.6, 0.0).normalize();
        let b = DVec3::new(-1.0, 0.4, 0.3).normalize();
        let cos_r = 1.0f64.to_radians().cos();
        let env = EnvMap::from_fn(512, 256, |d| {
            let mut v = 0.5f32;
            if d.dot(a) >= cos_r {
                v += 20_000.0;
            }
            if d.dot(b) >= cos_r {
                v += 10_000.0;
            }
            [v; 3]
        });
        let two = extract(&env, 4);
        assert_eq!(two.lights.len(), 2);
        assert!(two.lights[0].direction.angle_between(a) < 1f64.to_radians());
        assert!(two.lights[1].direction.angle_between(b) < 1f64.to_radians());
        let one = extract(&env, 1);
        assert_eq!(one.lights.len(), 1);
        assert_eq!(one.lights[0], two.lights[0]);
        // Longitude wraps: a lobe across u = 0 is one light.
        let seam = DVec3::new(-1.0, 0.2, 0.0).normalize();
        let env = EnvMap::from_fn(512, 256, |d| {
            [if d.dot(seam) >= cos_r { 30_000.0 } else { 0.5 }; 3]
        });
        assert_eq!(extract(&env, 4).lights.len(), 1);
    }
}
