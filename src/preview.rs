//! Reading a baked asset back: `shbake inspect` and the CPU preview of `shbake render`.
//!
//! The preview shades each vertex exactly as the spec's shader snippet does (spec eq. 9):
//! L_out = baseColorFactor × Σ_i L_i·g_i, then Gouraud-interpolates in [`crate::render`].
//! Textures and COLOR_0 are not sampled by the preview (documented in the README).

use crate::bake::EnvInput;
use crate::error::{Error, Result};
use crate::extension;
use crate::inspect::{self, Summary};
use crate::render::{self, Camera, Mesh};
use crate::scene::{accessor, asset, import};
use glam::Vec3;
use serde_json::Value;
use std::path::Path;

/// `shbake inspect FILE`.
/// The summary ends with a hash of the file and the buffers it references
/// ([`inspect::content_hash`]), so that as a git textconv every change to the asset shows.
pub fn inspect(path: &Path) -> Result<Summary> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let asset = asset::parse(path, &bytes)?;
    let mut summary = inspect::summarize(&asset.json, |i| {
        accessor::read_f32(&asset, i).map(|d| d.data)
    });
    summary.content = Some(inspect::content_hash(
        std::iter::once(bytes.as_slice()).chain(asset.buffers.iter().map(Vec::as_slice)),
    ));
    Ok(summary)
}

/// One baked placement ready to draw: world positions, triangles and per-vertex radiance.
#[derive(Debug, Clone)]
pub struct Shaded {
    pub positions: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub radiance: Vec<[f32; 3]>,
}

/// Shades every baked placement of the asset at `path` with `env` (projected to each
/// primitive's band count), or with the environment each primitive names when `env` is `None`.
pub fn shade_file(path: &Path, env: Option<&EnvInput>) -> Result<Vec<Shaded>> {
    let asset = asset::read(path)?;
    let scene = import::import(&asset, None)?;
    let root = extension::read_root(&asset.json)
        .map_err(|e| Error::invalid_at(path, extension::root_pointer(), e))?;
    let punctual = punctual_terms(&scene, root.as_ref());
    let mut out = Vec::new();
    for (index, p) in scene.placements.iter().enumerate() {
        let pointer = format!("/meshes/{}/primitives/{}", p.mesh, p.primitive);
        let prim = asset.json.pointer(&pointer).unwrap_or(&Value::Null);
        let Some(ext) =
            extension::read_primitive(prim).map_err(|e| Error::invalid_at(path, &pointer, e))?
        else {
            continue; // not baked (e.g. added after the bake): nothing to preview
        };
        let channels = ext.channels.unwrap_or(1);
        let (vertices, coeffs) = inspect::read_coefficients(prim, &ext, &|i| {
            accessor::read_f32(&asset, i).map(|d| d.data)
        })
        .map_err(|m| Error::invalid_at(path, &pointer, m))?;
        if vertices != p.positions.len() {
            return Err(Error::invalid_at(
                path,
                &pointer,
                format!("{vertices} SH vertices for {} positions", p.positions.len()),
            ));
        }
        let sh = match env {
            Some(e) => e.project(ext.bands)?.sh(),
            None => {
                let e = root
                    .as_ref()
                    .and_then(|r| r.environments.get(ext.environment))
                    .ok_or_else(|| {
                        Error::invalid_at(
                            path,
                            &pointer,
                            format!("environment {} not found", ext.environment),
                        )
                    })?;
                e.sh()
            }
        };
        let base = base_colour(&asset.json, p.material);
        let sh_values = ext.bands * ext.bands * channels;
        let per_vertex = sh_values + ext.lights.len();
        // Baked lights shine only in their own environment, and not under `--env`.
        let irradiance: Vec<[f64; 3]> = ext
            .lights
            .iter()
            .map(|slot| {
                root.as_ref()
                    .filter(|_| env.is_none() && slot.environment == ext.environment)
                    .and_then(|r| r.environments.get(slot.environment))
                    .and_then(|e| e.lights.get(slot.light))
                    .map_or([0.0; 3], |l| l.irradiance)
            })
            .collect();
        let mut radiance: Vec<[f32; 3]> = coeffs
            .chunks_exact(per_vertex)
            .map(|g| {
                crate::shading::shade_lit(g, channels, sh_values, &sh.coeffs, &irradiance)
                    .map(|x| x as f32)
            })
            .collect();
        if env.is_none() {
            for (e, l, t) in &punctual {
                if *e != ext.environment {
                    continue;
                }
                for (r, &t) in radiance.iter_mut().zip(&t[index]) {
                    for (c, x) in r.iter_mut().zip(l.irradiance) {
                        *c += (x * f64::from(t)) as f32;
                    }
                }
            }
        }
        for r in &mut radiance {
            for (c, b) in r.iter_mut().zip(base) {
                *c *= b;
            }
        }
        out.push(Shaded {
            positions: p.positions.clone(),
            triangles: p.triangles.clone(),
            radiance,
        });
    }
    Ok(out)
}

/// "light" mode lights, as an engine shades them: per light (environment, light, and per
/// placement and vertex the shadowed disc transfer t of [`crate::transfer::sun`], which a
/// shadow-mapped directional light approximates), so that a vertex shows E·t.
fn punctual_terms(
    scene: &crate::scene::Scene,
    root: Option<&extension::Root>,
) -> Vec<(usize, extension::Light, Vec<Vec<f32>>)> {
    let Some(root) = root else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (e, env) in root.environments.iter().enumerate() {
        for l in &env.lights {
            if l.mode != extension::LightsMode::Light {
                continue;
            }
            let t = crate::transfer::sun::bake(
                scene,
                glam::DVec3::from_array(l.direction),
                l.angular_radius,
                crate::bake::DEFAULT_LIGHT_SAMPLES,
                0,
                true,
            );
            out.push((e, l.clone(), t));
        }
    }
    out
}

/// The material's linear baseColorFactor RGB (white when absent).
fn base_colour(json: &Value, material: Option<usize>) -> [f32; 3] {
    let f = material
        .and_then(|m| {
            json.pointer(&format!(
                "/materials/{m}/pbrMetallicRoughness/baseColorFactor"
            ))
        })
        .and_then(Value::as_array);
    let mut c = [1.0f32; 3];
    if let Some(f) = f {
        for (k, v) in f.iter().take(3).enumerate() {
            c[k] = v.as_f64().unwrap_or(1.0) as f32;
        }
    }
    c
}

/// `shbake render`: shades the asset, frames it, rasterizes and writes a PNG.
pub fn render_file(
    path: &Path,
    env: Option<&EnvInput>,
    opts: &render::Options,
    out: &Path,
) -> Result<()> {
    let shaded = shade_file(path, env)?;
    if shaded.is_empty() {
        return Err(Error::invalid(
            path,
            "no baked primitive to render (bake it first)",
        ));
    }
    let (lo, hi) = shaded
        .iter()
        .flat_map(|s| s.positions.iter())
        .filter(|p| p.is_finite())
        .fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
    let camera = Camera::framing(lo, hi, opts.width as f32 / opts.height as f32);
    let meshes: Vec<Mesh> = shaded
        .iter()
        .map(|s| Mesh {
            positions: &s.positions,
            triangles: &s.triangles,
            radiance: &s.radiance,
        })
        .collect();
    let img = render::render(&meshes, &camera, opts)?;
    render::write_png(out, &img)
}
