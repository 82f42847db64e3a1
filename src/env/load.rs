//! Reading (and, for samples/, writing) .hdr and .exr environment maps. The only user of `image`
//! and `exr` in shbake.
//!
//! Policy (spec/environment.md, "Loading"): the format is chosen by extension, then by magic
//! bytes; sizes are checked against [`MAX_SIDE`] and [`MAX_PIXELS`] before any pixel is decoded;
//! NaN/±Inf pixels are an error; negative components are clamped to 0 and counted in the
//! [`LoadReport`]. Decoders run under `catch_unwind` as a last resort: a decoder panic on a
//! malformed file becomes an `Error::Invalid` naming the file (the default panic hook may still
//! print the panic message to stderr).

use super::layout::{Layout, LayoutChoice};
use super::{EnvMap, LayoutMap};
use crate::error::{Error, Result};
use std::io::Cursor;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

/// Largest accepted width or height, in pixels.
pub const MAX_SIDE: usize = 32_768;
/// Largest accepted pixel count (2²⁷, e.g. 16384×8192).
pub const MAX_PIXELS: usize = 1 << 27;

/// File format of an environment map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Radiance RGBE (.hdr).
    Hdr,
    /// OpenEXR (.exr).
    Exr,
    /// PNG, decoded as sRGB-encoded LDR (8 or 16 bits) to linear.
    Png,
    /// JPEG, decoded as sRGB-encoded LDR to linear.
    Jpeg,
}

/// Options of [`load_env`] (the `--env-layout` and `--env-layer` flags).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadOptions {
    /// Layout choice; `Auto` detects it (see [`Layout::detect`]).
    pub layout: LayoutChoice,
    /// OpenEXR layer to read (`--env-layer NAME`): the part whose layer name is NAME, or the
    /// channels NAME.R, NAME.G, NAME.B. `None`: the first layer with R, G, B.
    pub layer: Option<String>,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            layout: LayoutChoice::Auto,
            layer: None,
        }
    }
}

/// What [`load_with_report`] did to the pixels besides decoding them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadReport {
    pub format: Format,
    /// Pixels with at least one negative component (clamped to 0).
    pub negative_pixels: usize,
    /// (column, row) of the first such pixel in row-major order.
    pub first_negative: Option<(usize, usize)>,
    /// One-line human-readable notes (clamping, unusual aspect ratio, chosen EXR layer).
    pub notes: Vec<String>,
}

/// Loads an equirectangular .hdr or .exr file (chosen by extension, then by magic bytes).
/// Negative components are clamped to 0; use [`load_with_report`] to learn how many were.
pub fn load(path: &Path) -> Result<EnvMap> {
    load_with_report(path).map(|(env, _)| env)
}

/// [`load`], also returning what was done to the pixels.
pub fn load_with_report(path: &Path) -> Result<(EnvMap, LoadReport)> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::invalid(path, "not a regular file"));
    }
    let format = detect_format(path)?;
    let mut notes = Vec::new();
    let mut env = match format {
        Format::Hdr => load_hdr(path)?,
        Format::Exr => {
            let (env, cube) = load_exr(path, &mut notes, None)?;
            if cube == Some(true) {
                return Err(Error::unsupported(
                    path,
                    "cube-face environment map (envmap=cube); env::load reads only \
                     latitude-longitude maps (use env::load_env for other layouts)",
                ));
            }
            env
        }
        Format::Png | Format::Jpeg => load_ldr(path)?,
    };
    let (negative_pixels, first_negative) = sanitize(path, &mut env)?;
    if let Some((c, r)) = first_negative {
        notes.push(format!(
            "clamped {negative_pixels} pixel(s) with negative components to 0 \
             (first at column {c}, row {r})"
        ));
    }
    if env.width != 2 * env.height {
        notes.push(format!(
            "image is {}x{}, not 2:1; it is still read as a full equirectangular sphere",
            env.width, env.height
        ));
    }
    let report = LoadReport {
        format,
        negative_pixels,
        first_negative,
        notes,
    };
    Ok((env, report))
}

/// Loads an environment map of any layout and format (.hdr, .exr, .png, .jpg): the layout is
/// `options.layout`, or detected (OpenEXR `envmap` attribute, else aspect ratio). Same pixel
/// policy as [`load_with_report`]; 8-bit/16-bit PNG and JPEG are sRGB-decoded to linear.
pub fn load_env(path: &Path, options: &LoadOptions) -> Result<(LayoutMap, LoadReport)> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::invalid(path, "not a regular file"));
    }
    let format = detect_format(path)?;
    let mut notes = Vec::new();
    if options.layer.is_some() && format != Format::Exr {
        return Err(Error::invalid(
            path,
            "--env-layer applies to OpenEXR files only",
        ));
    }
    let (mut env, cube) = match format {
        Format::Hdr => (load_hdr(path)?, None),
        Format::Exr => load_exr(path, &mut notes, options.layer.as_deref())?,
        Format::Png | Format::Jpeg => (load_ldr(path)?, None),
    };
    let (negative_pixels, first_negative) = sanitize(path, &mut env)?;
    if let Some((c, r)) = first_negative {
        notes.push(format!(
            "clamped {negative_pixels} pixel(s) with negative components to 0 \
             (first at column {c}, row {r})"
        ));
    }
    let layout = Layout::resolve(options.layout, env.width, env.height, cube)
        .map_err(|m| Error::invalid(path, m))?;
    if layout == Layout::Equirect && env.width != 2 * env.height {
        notes.push(format!(
            "image is {}x{}, not 2:1; it is still read as a full equirectangular sphere",
            env.width, env.height
        ));
    }
    if options.layout == LayoutChoice::Auto {
        notes.push(format!("layout detected as {layout:?}"));
    }
    let report = LoadReport {
        format,
        negative_pixels,
        first_negative,
        notes,
    };
    Ok((LayoutMap { layout, image: env }, report))
}

/// Loads six square face images (+X, −X, +Y, −Y, +Z, −Z in glTF axes, oriented as
/// [`super::layout::strip_from_faces`] describes) as one [`Layout::StripVertical`] map
/// (repeated `--env` with `--env-layout faces`).
pub fn load_faces(paths: &[&Path; 6]) -> Result<(LayoutMap, LoadReport)> {
    let mut faces = Vec::with_capacity(6);
    let mut report = None;
    for p in paths {
        let (m, r) = load_env(
            p,
            &LoadOptions {
                layout: LayoutChoice::Equirect,
                layer: None,
            },
        )?;
        if m.image.width != m.image.height {
            return Err(Error::invalid(
                p,
                format!(
                    "cube face is {}x{}, not square",
                    m.image.width, m.image.height
                ),
            ));
        }
        faces.push(m.image);
        report.get_or_insert(r);
    }
    let faces: [EnvMap; 6] = faces
        .try_into()
        .map_err(|_| Error::invalid(paths[0], "expected six cube faces"))?;
    let strip = super::layout::strip_from_faces(&faces).map_err(|m| Error::invalid(paths[0], m))?;
    let mut report = report.ok_or_else(|| Error::invalid(paths[0], "no faces"))?;
    report.notes = vec!["six cube faces +X, -X, +Y, -Y, +Z, -Z".into()];
    Ok((
        LayoutMap {
            layout: Layout::StripVertical,
            image: strip,
        },
        report,
    ))
}

/// sRGB electro-optical transfer function (IEC 61966-2-1): encoded [0, 1] → linear.
#[must_use]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn load_ldr(path: &Path) -> Result<EnvMap> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    guarded(path, "PNG/JPEG", || {
        let reader = image::ImageReader::new(Cursor::new(&bytes))
            .with_guessed_format()
            .map_err(|e| Error::io(path, e))?;
        let (w, h) = reader
            .into_dimensions()
            .map_err(|e| Error::invalid(path, format!("invalid image: {e}")))?;
        check_size(path, w as usize, h as usize)?;
        let mut reader = image::ImageReader::new(Cursor::new(&bytes))
            .with_guessed_format()
            .map_err(|e| Error::io(path, e))?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_SIDE as u32);
        limits.max_image_height = Some(MAX_SIDE as u32);
        limits.max_alloc = Some((MAX_PIXELS as u64) * 16 + (1 << 20));
        reader.limits(limits);
        let img = reader
            .decode()
            .map_err(|e| Error::invalid(path, format!("invalid or truncated image: {e}")))?;
        let rgb = img.to_rgb32f();
        let data = rgb
            .pixels()
            .map(|p| {
                [
                    srgb_to_linear(p[0]),
                    srgb_to_linear(p[1]),
                    srgb_to_linear(p[2]),
                ]
            })
            .collect();
        Ok(EnvMap {
            width: w as usize,
            height: h as usize,
            data,
        })
    })
}

/// Writes `env` as Radiance RGBE .hdr (written to a temporary file, then renamed).
/// Negative components are written as 0; non-finite pixels are an error.
pub fn write_hdr(path: &Path, env: &EnvMap) -> Result<()> {
    check_writable(path, env)?;
    if let Some(i) = env
        .data
        .iter()
        .position(|p| p.iter().any(|c| !c.is_finite()))
    {
        return Err(Error::output(
            path,
            format!(
                "pixel (column {}, row {}) is not finite; RGBE cannot store it",
                i % env.width,
                i / env.width
            ),
        ));
    }
    let rgb: Vec<image::Rgb<f32>> = env
        .data
        .iter()
        .map(|p| image::Rgb([p[0].max(0.0), p[1].max(0.0), p[2].max(0.0)]))
        .collect();
    let mut bytes = Vec::with_capacity(env.data.len() * 4 + 128);
    image::codecs::hdr::HdrEncoder::new(&mut bytes)
        .encode(&rgb, env.width, env.height)
        .map_err(|e| Error::output(path, e.to_string()))?;
    crate::fsutil::write_atomically(path, |tmp| {
        std::fs::write(tmp, &bytes).map_err(|e| e.to_string())
    })
}

/// Writes `env` as OpenEXR (float RGB, scanline, ZIP compression; values as they are),
/// written to a temporary file, then renamed.
pub fn write_exr(path: &Path, env: &EnvMap) -> Result<()> {
    use exr::prelude::{
        Blocks, Compression, Encoding, Image, Layer, LayerAttributes, LineOrder, SpecificChannels,
        Vec2, WritableImage,
    };
    check_writable(path, env)?;
    let (w, data) = (env.width, &env.data);
    let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
        let p = data[pos.y() * w + pos.x()];
        (p[0], p[1], p[2])
    });
    let encoding = Encoding {
        compression: Compression::ZIP16,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new(
        (env.width, env.height),
        LayerAttributes::default(),
        encoding,
        channels,
    );
    let image = Image::from_layer(layer);
    crate::fsutil::write_atomically(path, |tmp| {
        image.write().to_file(tmp).map_err(|e| e.to_string())
    })
}

fn check_writable(path: &Path, env: &EnvMap) -> Result<()> {
    if env.width == 0 || env.height == 0 {
        return Err(Error::output(path, "environment map has zero size"));
    }
    if env.data.len() != env.width * env.height {
        return Err(Error::output(
            path,
            format!(
                "pixel count {} is not {}x{}",
                env.data.len(),
                env.width,
                env.height
            ),
        ));
    }
    Ok(())
}

const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

fn detect_format(path: &Path) -> Result<Format> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("hdr" | "rgbe" | "pic") => return Ok(Format::Hdr),
        Some("exr") => return Ok(Format::Exr),
        Some("png") => return Ok(Format::Png),
        Some("jpg" | "jpeg") => return Ok(Format::Jpeg),
        _ => {}
    }
    let mut head = [0u8; 4];
    let n = {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut n = 0;
        while n < head.len() {
            match f.read(&mut head[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(Error::io(path, e)),
            }
        }
        n
    };
    let head = &head[..n];
    if head.starts_with(b"#?") {
        Ok(Format::Hdr)
    } else if head == EXR_MAGIC {
        Ok(Format::Exr)
    } else if head == [0x89, b'P', b'N', b'G'] {
        Ok(Format::Png)
    } else if head.starts_with(&[0xff, 0xd8, 0xff]) {
        Ok(Format::Jpeg)
    } else {
        Err(Error::unsupported(
            path,
            "unknown environment map format (expected Radiance .hdr, OpenEXR .exr, PNG or JPEG)",
        ))
    }
}

fn check_size(path: &Path, width: usize, height: usize) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::invalid(
            path,
            format!("image has zero size ({width}x{height})"),
        ));
    }
    if width > MAX_SIDE || height > MAX_SIDE || width.saturating_mul(height) > MAX_PIXELS {
        return Err(Error::unsupported(
            path,
            format!(
                "image is {width}x{height}; the limit is {MAX_SIDE} pixels a side and \
                 {MAX_PIXELS} pixels in total"
            ),
        ));
    }
    Ok(())
}

/// Runs a decoder, turning a panic into an error (last resort; see the module docs).
fn guarded<T>(path: &Path, what: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(_) => Err(Error::invalid(
            path,
            format!("{what} decoder failed on malformed data"),
        )),
    }
}

fn load_hdr(path: &Path) -> Result<EnvMap> {
    use image::ImageDecoder;
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let bad = |e: image::ImageError| Error::invalid(path, format!("invalid Radiance .hdr: {e}"));
    guarded(path, "Radiance .hdr", || {
        // Old files say "#?RGBE" (or another program name); only "#?RADIANCE" passes the
        // strict signature check, the rest is read leniently.
        let strict = bytes.starts_with(b"#?RADIANCE");
        let mut decoder =
            image::codecs::hdr::HdrDecoder::with_strictness(Cursor::new(&bytes), strict)
                .map_err(bad)?;
        let (w, h) = decoder.dimensions();
        let (w, h) = (w as usize, h as usize);
        check_size(path, w, h)?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_SIDE as u32);
        limits.max_image_height = Some(MAX_SIDE as u32);
        limits.max_alloc = Some((MAX_PIXELS as u64) * 12 + (1 << 20));
        decoder.set_limits(limits).map_err(bad)?;
        let mut buf = vec![0u8; w * h * 12];
        decoder.read_image(&mut buf).map_err(|e| {
            Error::invalid(
                path,
                format!("Radiance .hdr pixel data is truncated or corrupt: {e}"),
            )
        })?;
        let data = buf
            .chunks_exact(12)
            .map(|px| {
                let f = |i: usize| f32::from_ne_bytes([px[i], px[i + 1], px[i + 2], px[i + 3]]);
                [f(0), f(4), f(8)]
            })
            .collect();
        Ok(EnvMap {
            width: w,
            height: h,
            data,
        })
    })
}

/// Width and height from an encoded image's header (PNG, JPEG, …) without decoding it, or
/// `None` when the format is not recognised.
#[must_use]
pub fn image_dimensions(bytes: &[u8]) -> Option<(u32, u32)> {
    image::ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .ok()?
        .into_dimensions()
        .ok()
}

/// Decodes a PNG or JPEG texture (for per-vertex albedo, `scene::albedo`) into `(width, height,
/// RGBA)` with every channel the stored value mapped to [0, 1] (8-bit /255, 16-bit /65535; no
/// colour-space conversion: sRGB decoding is the caller's). `path` names the asset in errors.
/// Sizes are checked against [`MAX_SIDE`] and [`MAX_PIXELS`] before decoding.
pub fn decode_texture(path: &Path, bytes: &[u8]) -> Result<(usize, usize, Vec<[f32; 4]>)> {
    let bad = |e: image::ImageError| Error::invalid(path, format!("invalid texture image: {e}"));
    guarded(path, "texture", || {
        let mut reader = image::ImageReader::new(Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| Error::invalid(path, format!("invalid texture image: {e}")))?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_SIDE as u32);
        limits.max_image_height = Some(MAX_SIDE as u32);
        limits.max_alloc = Some((MAX_PIXELS as u64) * 16 + (1 << 20));
        reader.limits(limits);
        let img = reader.decode().map_err(bad)?;
        let (w, h) = (img.width() as usize, img.height() as usize);
        check_size(path, w, h)?;
        let data = img
            .into_rgba32f()
            .pixels()
            .map(|p| [p.0[0], p.0[1], p.0[2], p.0[3]])
            .collect();
        Ok((w, h, data))
    })
}

/// Finds the R, G, B channels among `names`: exactly "R", "G", "B", else the alphabetically
/// first prefix P with "P.R", "P.G", "P.B". Returns (prefix, indices of R, G, B).
fn find_rgb(names: &[String]) -> Option<(String, [usize; 3])> {
    let find = |n: &str| names.iter().position(|x| x == n);
    if let (Some(r), Some(g), Some(b)) = (find("R"), find("G"), find("B")) {
        return Some((String::new(), [r, g, b]));
    }
    let mut prefixes: Vec<&str> = names.iter().filter_map(|n| n.strip_suffix(".R")).collect();
    prefixes.sort_unstable();
    prefixes.into_iter().find_map(|p| {
        let (r, g, b) = (
            find(&format!("{p}.R"))?,
            find(&format!("{p}.G"))?,
            find(&format!("{p}.B"))?,
        );
        Some((format!("{p}."), [r, g, b]))
    })
}

/// The channels `{prefix}R`, `{prefix}G`, `{prefix}B`, if all present.
fn find_rgb_with_prefix(names: &[String], prefix: &str) -> Option<(String, [usize; 3])> {
    let find = |c: &str| names.iter().position(|x| *x == format!("{prefix}{c}"));
    Some((prefix.to_string(), [find("R")?, find("G")?, find("B")?]))
}

fn load_exr(
    path: &Path,
    notes: &mut Vec<String>,
    layer: Option<&str>,
) -> Result<(EnvMap, Option<bool>)> {
    use exr::meta::attribute::EnvironmentMap;
    let bad = |e: exr::error::Error| Error::invalid(path, format!("invalid OpenEXR: {e}"));

    // Pass 1: headers only — choose the layer and check its size before decoding any pixel.
    let meta = guarded(path, "OpenEXR header", || {
        exr::meta::MetaData::read_from_file(path, false).map_err(bad)
    })?;
    let (layer_index, prefix, idx) = exr_choose_layer(path, &meta.headers, layer)?;
    let header = &meta.headers[layer_index];
    let cube = header
        .own_attributes
        .environment_map
        .map(|e| e == EnvironmentMap::Cube);
    let (w, h) = exr_check_layer(path, &meta.headers, layer_index, &idx)?;
    if meta.headers.len() > 1 || !prefix.is_empty() {
        notes.push(exr_layer_note(header, layer_index, &prefix));
    }
    // The other layers' sizes are checked too, since the decoder below reads every layer.
    for other in &meta.headers {
        check_size(path, other.layer_size.x(), other.layer_size.y())?;
    }

    let chosen_name = header.own_attributes.layer_name.as_ref();
    let data = exr_decode_rgb(path, w, h, &prefix, chosen_name)?;
    Ok((
        EnvMap {
            width: w,
            height: h,
            data,
        },
        cube,
    ))
}

/// The first flat part of `headers` with R, G, B channels ([`find_rgb`]), or with `layer`:
/// channels "{layer}.R/G/B", or a part named `layer` with R, G, B channels. Returns (part index,
/// channel prefix, indices of R, G, B); the error lists every channel seen.
fn exr_choose_layer(
    path: &Path,
    headers: &[exr::meta::header::Header],
    layer: Option<&str>,
) -> Result<(usize, String, [usize; 3])> {
    let mut all_channels = Vec::new();
    for (i, header) in headers.iter().enumerate() {
        let names: Vec<String> = header
            .channels
            .list
            .iter()
            .map(|c| c.name.to_string())
            .collect();
        if header.deep {
            continue;
        }
        let found = match layer {
            None => find_rgb(&names),
            Some(want) => {
                let part_named = header
                    .own_attributes
                    .layer_name
                    .as_ref()
                    .is_some_and(|n| n == want);
                let prefixed = find_rgb_with_prefix(&names, &format!("{want}."));
                prefixed.or_else(|| if part_named { find_rgb(&names) } else { None })
            }
        };
        if let Some((prefix, idx)) = found {
            return Ok((i, prefix, idx));
        }
        let layer_name = header
            .own_attributes
            .layer_name
            .as_ref()
            .map(ToString::to_string);
        all_channels.extend(names.into_iter().map(|n| match &layer_name {
            Some(l) => format!("{l}:{n}"),
            None => n,
        }));
    }
    let channels = if all_channels.is_empty() {
        "none".to_string()
    } else {
        all_channels.join(", ")
    };
    Err(Error::invalid(
        path,
        match layer {
            Some(want) => format!(
                "OpenEXR file has no layer \"{want}\" with R, G, B channels (channels: {channels})"
            ),
            None => {
                format!("OpenEXR file has no layer with R, G, B channels (channels: {channels})")
            }
        },
    ))
}

/// Checks that the chosen part's R, G, B channels `idx` are not subsampled and that its size is
/// within limits ([`check_size`]); returns (width, height).
fn exr_check_layer(
    path: &Path,
    headers: &[exr::meta::header::Header],
    layer_index: usize,
    idx: &[usize; 3],
) -> Result<(usize, usize)> {
    use exr::prelude::Vec2;
    let header = &headers[layer_index];
    for &c in idx {
        let s = header.channels.list[c].sampling;
        if s != Vec2(1, 1) {
            return Err(Error::unsupported(
                path,
                format!("subsampled channel {}", header.channels.list[c].name),
            ));
        }
    }
    let (w, h) = (header.layer_size.x(), header.layer_size.y());
    check_size(path, w, h)?;
    Ok((w, h))
}

/// The note naming the chosen part (by name, else "#index") and its channels.
fn exr_layer_note(header: &exr::meta::header::Header, layer_index: usize, prefix: &str) -> String {
    let name = header
        .own_attributes
        .layer_name
        .as_ref()
        .map_or_else(|| format!("#{layer_index}"), |n| format!("\"{n}\""));
    format!("using OpenEXR layer {name}, channels {prefix}R, {prefix}G, {prefix}B")
}

/// Pass 2: decodes the full-resolution level of every flat layer, then returns the RGB pixels of
/// the `w`×`h` layer named `chosen_name` with channels "{prefix}R/G/B".
fn exr_decode_rgb(
    path: &Path,
    w: usize,
    h: usize,
    prefix: &str,
    chosen_name: Option<&exr::meta::attribute::Text>,
) -> Result<Vec<[f32; 3]>> {
    use exr::prelude::{read, ReadChannels, ReadLayers, Vec2};
    let bad = |e: exr::error::Error| Error::invalid(path, format!("invalid OpenEXR: {e}"));
    let image = guarded(path, "OpenEXR", || {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .all_layers()
            .all_attributes()
            .from_file(path)
            .map_err(bad)
    })?;
    let layer = image.layer_data.iter().find_map(|layer| {
        let names: Vec<String> = layer
            .channel_data
            .list
            .iter()
            .map(|c| c.name.to_string())
            .collect();
        let (_, idx) = find_rgb_with_prefix(&names, prefix)?;
        (layer.size == Vec2(w, h) && layer.attributes.layer_name.as_ref() == chosen_name)
            .then_some((layer, idx))
    });
    let Some((layer, idx)) = layer else {
        return Err(Error::invalid(
            path,
            "OpenEXR layer with R, G, B channels could not be decoded",
        ));
    };
    exr_interleave(path, &layer.channel_data.list, &idx, w, h)
}

/// The channels `idx` (R, G, B) of `channels` as f32 (F16 widened, U32 converted), checked to
/// hold `w`×`h` samples each, interleaved into RGB pixels.
fn exr_interleave(
    path: &Path,
    channels: &[exr::image::AnyChannel<exr::prelude::FlatSamples>],
    idx: &[usize; 3],
    w: usize,
    h: usize,
) -> Result<Vec<[f32; 3]>> {
    use exr::prelude::FlatSamples;
    let n = w * h;
    let mut planes: Vec<Vec<f32>> = Vec::with_capacity(3);
    for &c in idx {
        let samples = &channels[c].sample_data;
        let plane: Vec<f32> = match samples {
            FlatSamples::F16(v) => v.iter().map(|x| x.to_f32()).collect(),
            FlatSamples::F32(v) => v.clone(),
            FlatSamples::U32(v) => v.iter().map(|&x| x as f32).collect(),
        };
        if plane.len() != n {
            return Err(Error::invalid(
                path,
                format!(
                    "channel has {} samples, expected {w}x{h} = {n}",
                    plane.len()
                ),
            ));
        }
        planes.push(plane);
    }
    Ok((0..n)
        .map(|i| [planes[0][i], planes[1][i], planes[2][i]])
        .collect())
}

/// Rejects NaN/±Inf pixels (one line: how many and the first one's coordinates) and clamps
/// negative components to 0, returning how many pixels had one and where the first was.
fn sanitize(path: &Path, env: &mut EnvMap) -> Result<(usize, Option<(usize, usize)>)> {
    let w = env.width.max(1);
    let mut bad = 0usize;
    let mut first_bad = None;
    let mut negative = 0usize;
    let mut first_negative = None;
    for (i, p) in env.data.iter_mut().enumerate() {
        if p.iter().any(|c| !c.is_finite()) {
            bad += 1;
            first_bad.get_or_insert((i % w, i / w, *p));
            continue;
        }
        if p.iter().any(|&c| c < 0.0) {
            negative += 1;
            first_negative.get_or_insert((i % w, i / w));
            for c in p.iter_mut() {
                *c = c.max(0.0);
            }
        }
    }
    if let Some((c, r, p)) = first_bad {
        return Err(Error::invalid(
            path,
            format!(
                "{bad} pixel(s) are NaN or infinite; the first is at column {c}, row {r} \
                 (value [{}, {}, {}])",
                p[0], p[1], p[2]
            ),
        ));
    }
    Ok((negative, first_negative))
}
