//! A small CPU preview rasterizer that renders a baked asset the way an engine using the shader
//! snippet does: per-vertex linear radiance (base colour × Σ Lᵢgᵢ, computed by the caller),
//! interpolated perspective-correctly across each triangle (Gouraud), z-buffered, tone-mapped
//! and sRGB-encoded to 8 bits, written as PNG.
//!
//! It is meant to match a three.js render of the same asset (`MeshBasicMaterial` with vertex
//! colours, `renderer.toneMapping = ACESFilmicToneMapping`, `outputColorSpace = SRGBColorSpace`):
//!
//! * camera: three.js `PerspectiveCamera` + `lookAt` ([`Camera`], see [`camera`] for the
//!   matrices); `aspect = width / height`; row 0 of the image is the top; pixel centres at +0.5;
//! * rasterisation ([`raster`]): homogeneous near-plane clipping, 1/256-pixel snapping, exact
//!   integer edge functions with the top-left fill rule, depth test `≤` (three.js
//!   `LessEqualDepth`), far plane per fragment, triangles drawn in order (mesh by mesh);
//! * both faces of every triangle are drawn — glTF `doubleSided` is not known here, so a
//!   single-sided asset shows its back faces where a culling engine would show what lies behind;
//! * tone mapping ([`tone`]): three.js `ACESFilmicToneMapping` (default, with its `exposure / 0.6`)
//!   or `LinearToneMapping`, then the sRGB OETF and round-to-nearest 8-bit quantisation;
//! * the background is linear sRGB and, like three.js's clear colour, is sRGB-encoded but
//!   neither exposed nor tone-mapped;
//! * non-finite radiance is sanitised per vertex: NaN → 0, ±∞ → ±`f32::MAX`; negative values
//!   (SH ringing) are kept, as a GPU keeps them, and clamp to 0 in tone mapping. Triangles with
//!   non-finite positions are skipped.
//!
//! Output is deterministic and bit-identical for any thread count: triangles are set up in
//! parallel but kept in input order, and each band of rows is rasterised by one task that visits
//! the triangles in that order.

pub mod camera;
pub mod raster;
pub mod tone;

use std::io::BufWriter;
use std::path::Path;

use glam::Vec3;
use rayon::prelude::*;

pub use camera::Camera;
pub use tone::ToneMap;

use crate::error::{Error, Result};
use raster::{Band, ScreenTri};

/// Largest accepted image side, pixels.
pub const MAX_SIDE: u32 = 16384;
/// Largest accepted pixel count.
pub const MAX_PIXELS: u64 = 1 << 26;
/// Rows per rasterisation task.
const BAND_ROWS: u32 = 16;
/// Triangles per setup task.
const SETUP_CHUNK: usize = 1024;

/// One triangle mesh, world space, with one linear radiance value per vertex.
#[derive(Debug, Clone, Copy)]
pub struct Mesh<'a> {
    /// Vertex positions, world space.
    pub positions: &'a [Vec3],
    /// Vertex indices of each triangle (any winding; both faces are drawn).
    pub triangles: &'a [[u32; 3]],
    /// Linear-sRGB outgoing radiance of each vertex (same length as `positions`).
    pub radiance: &'a [[f32; 3]],
}

/// Image size and output transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Image width, pixels (1..=[`MAX_SIDE`]).
    pub width: u32,
    /// Image height, pixels (1..=[`MAX_SIDE`]).
    pub height: u32,
    /// three.js `toneMappingExposure`: scales radiance before tone mapping.
    pub exposure: f32,
    /// Linear-sRGB background, written where no triangle is (not tone-mapped).
    pub background: [f32; 3],
    /// Tone-mapping operator.
    pub tone_map: ToneMap,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            width: 512,
            height: 512,
            exposure: 1.0,
            background: [0.0; 3],
            tone_map: ToneMap::AcesFilmic,
        }
    }
}

/// A rendered image.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// 8-bit sRGB, row-major from the top row, 3 bytes per pixel.
    pub rgb8: Vec<u8>,
    /// Linear radiance per pixel before exposure and tone mapping (the background where no
    /// fragment was written).
    pub linear: Vec<[f32; 3]>,
    /// Number of fragments generated per pixel (inside a triangle and in front of the far plane,
    /// counted before the depth test). 0 means background.
    pub fragments: Vec<u32>,
}

impl Image {
    /// The 8-bit sRGB value of pixel `(x, y)` (y = 0 is the top row), if inside the image.
    #[must_use]
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = 3 * (y as usize * self.width as usize + x as usize);
        Some([
            *self.rgb8.get(i)?,
            *self.rgb8.get(i + 1)?,
            *self.rgb8.get(i + 2)?,
        ])
    }
}

impl Options {
    fn validate(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 || self.width > MAX_SIDE || self.height > MAX_SIDE {
            return Err(Error::Usage(format!(
                "render size {}x{} out of range 1..={MAX_SIDE}",
                self.width, self.height
            )));
        }
        if u64::from(self.width) * u64::from(self.height) > MAX_PIXELS {
            return Err(Error::Usage(format!(
                "render size {}x{} exceeds {MAX_PIXELS} pixels",
                self.width, self.height
            )));
        }
        if !(self.exposure.is_finite() && self.exposure >= 0.0) {
            return Err(Error::Usage(format!(
                "exposure must be finite and ≥ 0, got {}",
                self.exposure
            )));
        }
        if !self.background.iter().all(|c| c.is_finite()) {
            return Err(Error::Usage(format!(
                "background must be finite, got {:?}",
                self.background
            )));
        }
        Ok(())
    }
}

fn check_mesh(k: usize, mesh: &Mesh<'_>) -> Result<()> {
    if mesh.radiance.len() != mesh.positions.len() {
        return Err(Error::Internal(format!(
            "render mesh {k}: {} radiance values for {} positions",
            mesh.radiance.len(),
            mesh.positions.len()
        )));
    }
    let n = mesh.positions.len();
    if let Some((t, tri)) = mesh
        .triangles
        .iter()
        .enumerate()
        .find(|(_, tri)| tri.iter().any(|&i| i as usize >= n))
    {
        return Err(Error::Internal(format!(
            "render mesh {k}: triangle {t} {tri:?} indexes past {n} vertices"
        )));
    }
    Ok(())
}

/// NaN → 0, ±∞ → ±`f32::MAX`.
fn sanitize(c: f32) -> f64 {
    if c.is_nan() {
        0.0
    } else {
        f64::from(c.clamp(-f32::MAX, f32::MAX))
    }
}

/// Renders `meshes` (drawn in order) from `camera` (see the module docs for the exact model).
///
/// # Errors
/// [`Error::Usage`] for an invalid camera or options; [`Error::Internal`] if a mesh's radiance
/// length differs from its vertex count or an index is out of range (the caller built the mesh).
pub fn render(meshes: &[Mesh<'_>], camera: &Camera, opts: &Options) -> Result<Image> {
    opts.validate()?;
    camera.validate()?;
    for (k, m) in meshes.iter().enumerate() {
        check_mesh(k, m)?;
    }
    let (w, h) = (opts.width, opts.height);
    let view_proj = camera.view_projection(f64::from(w) / f64::from(h));

    // Setup: parallel over chunks, concatenated in input order.
    let mut tris: Vec<ScreenTri> = Vec::new();
    for mesh in meshes {
        let chunks: Vec<Vec<ScreenTri>> = mesh
            .triangles
            .par_chunks(SETUP_CHUNK)
            .map(|chunk| {
                let mut out = Vec::with_capacity(chunk.len());
                for tri in chunk {
                    // Indices were checked by `check_mesh`.
                    let p = tri.map(|i| mesh.positions[i as usize]);
                    let c = tri.map(|i| mesh.radiance[i as usize].map(sanitize));
                    raster::setup_triangle(&view_proj, p, c, w, h, &mut out);
                }
                out
            })
            .collect();
        tris.extend(chunks.into_iter().flatten());
    }

    // Bin by band of rows, keeping order.
    let bands = h.div_ceil(BAND_ROWS) as usize;
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); bands];
    for (t, tri) in tris.iter().enumerate() {
        for b in (tri.row0 / BAND_ROWS)..=(tri.row1 / BAND_ROWS) {
            if let Some(bin) = bins.get_mut(b as usize) {
                bin.push(t as u32);
            }
        }
    }

    let npix = w as usize * h as usize;
    let band_px = (BAND_ROWS * w) as usize;
    let mut linear = vec![opts.background; npix];
    let mut fragments = vec![0u32; npix];
    linear
        .par_chunks_mut(band_px)
        .zip(fragments.par_chunks_mut(band_px))
        .zip(bins.par_iter())
        .enumerate()
        .for_each(|(b, ((lin, frag), bin))| {
            let mut depth = vec![f64::INFINITY; frag.len()];
            let mut band = Band {
                row_start: b as u32 * BAND_ROWS,
                width: w,
                linear: lin,
                fragments: frag,
                depth: &mut depth,
            };
            for &t in bin {
                if let Some(tri) = tris.get(t as usize) {
                    raster::raster_band(tri, &mut band);
                }
            }
        });

    let exposure = f64::from(opts.exposure);
    let bg = opts
        .background
        .map(|c| tone::quantize_u8(tone::srgb_oetf(f64::from(c))));
    let mut rgb8 = vec![0u8; 3 * npix];
    rgb8.par_chunks_mut(3 * w as usize)
        .zip(linear.par_chunks(w as usize))
        .zip(fragments.par_chunks(w as usize))
        .for_each(|((out, lin), frag)| {
            for ((px, c), &f) in out.chunks_exact_mut(3).zip(lin).zip(frag) {
                let v = if f == 0 {
                    bg
                } else {
                    opts.tone_map
                        .apply(c.map(f64::from), exposure)
                        .map(|x| tone::quantize_u8(tone::srgb_oetf(x)))
                };
                px.copy_from_slice(&v);
            }
        });

    Ok(Image {
        width: w,
        height: h,
        rgb8,
        linear,
        fragments,
    })
}

/// Writes `img` as an 8-bit RGB PNG (with an sRGB chunk) to `path`, atomically: the data goes to
/// a temporary file in the same directory, which is then renamed over `path`.
///
/// # Errors
/// [`Error::Output`] if the image is inconsistent or the file cannot be written.
pub fn write_png(path: &Path, img: &Image) -> Result<()> {
    let expected = 3 * img.width as usize * img.height as usize;
    if img.width == 0 || img.height == 0 || img.rgb8.len() != expected {
        return Err(Error::output(
            path,
            format!(
                "image {}x{} has {} bytes, expected {expected}",
                img.width,
                img.height,
                img.rgb8.len()
            ),
        ));
    }
    crate::fsutil::write_atomically(path, |tmp| {
        write_png_to(tmp, img).map_err(|e| e.to_string())
    })
}

fn write_png_to(tmp: &Path, img: &Image) -> Result<()> {
    let err = |e: &dyn std::fmt::Display| Error::output(tmp, e.to_string());
    let file = std::fs::File::create(tmp).map_err(|e| err(&e))?;
    let mut out = BufWriter::new(file);
    {
        let mut enc = png::Encoder::new(&mut out, img.width, img.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut writer = enc.write_header().map_err(|e| err(&e))?;
        writer.write_image_data(&img.rgb8).map_err(|e| err(&e))?;
        writer.finish().map_err(|e| err(&e))?;
    }
    let file = out.into_inner().map_err(|e| err(&e.error()))?;
    file.sync_all().map_err(|e| err(&e))?;
    Ok(())
}
