//! Per-vertex diffuse albedo ρ of a placement, for interreflected transfer (spec README,
//! "Interreflected transfer"): ρ = `baseColorFactor`.rgb × `baseColorTexture`.rgb (sampled at the
//! vertex's TEXCOORD, decoded from sRGB) × `COLOR_0`.rgb, clamped to [0, 1]. Alpha is ignored.
//!
//! * The texture is read through `textures[i].source` (PNG or JPEG; `uri` relative to the asset,
//!   `data:` URI, or `bufferView`), sampled bilinearly with the sampler's `wrapS`/`wrapT`
//!   (REPEAT, CLAMP_TO_EDGE, MIRRORED_REPEAT; default REPEAT) after sRGB → linear per texel
//!   (as a GPU's sRGB texture does). UV (0, 0) is the first texel's corner (glTF §3.8.1).
//! * `KHR_texture_transform` on the texture info is applied (uv' = T·R·S·uv, with its
//!   `texCoord` override).
//! * A vertex is a point sample of the texture: detail finer than the vertex spacing is lost
//!   (no footprint filtering).
//! * Placements whose [`Placement::unweld`] is `Some` read source vertex `map[i]` for output
//!   vertex i.
//! * Metallic/roughness are ignored: the transfer models a diffuse surface shaded with the base
//!   colour (README eq. 9), so the bounced light uses the same ρ the shader uses.

use super::accessor;
use super::asset::SourceAsset;
use super::json::{element, Obj};
use super::{Placement, Scene};
use crate::error::{Error, Result};
use std::collections::HashMap;

/// Albedo and `doubleSided` of every placement of a scene (`albedo[p][v]` for vertex v of
/// `scene.placements[p]`).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneAlbedo {
    pub albedo: Vec<Vec<[f32; 3]>>,
    pub double_sided: Vec<bool>,
}

/// A texture decoded to linear RGB.
struct Texture {
    width: usize,
    height: usize,
    texels: Vec<[f32; 3]>,
}

/// Decoded images by `images` index (shared between placements).
type Cache = HashMap<usize, std::rc::Rc<Texture>>;

/// sRGB transfer function → linear (IEC 61966-2-1).
#[must_use]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Per-vertex linear albedo of `placement` (one RGB triple per output vertex).
pub fn vertex_albedo(asset: &SourceAsset, placement: &Placement) -> Result<Vec<[f32; 3]>> {
    placement_albedo(asset, placement, &mut Cache::new())
}

/// `materials[m].doubleSided` of the placement's material (false without a material).
pub fn double_sided(asset: &SourceAsset, placement: &Placement) -> Result<bool> {
    let Some(m) = placement.material else {
        return Ok(false);
    };
    let referrer = prim_pointer(placement) + "/material";
    let (ptr, v) = element(&asset.path, &asset.json, "materials", m, &referrer)?;
    Ok(Obj::new(&asset.path, &ptr, v)?
        .opt_bool("doubleSided")?
        .unwrap_or(false))
}

/// [`vertex_albedo`] and [`double_sided`] of every placement, decoding each image once.
pub fn scene_albedo(asset: &SourceAsset, scene: &Scene) -> Result<SceneAlbedo> {
    let mut cache = Cache::new();
    let mut albedo = Vec::with_capacity(scene.placements.len());
    let mut sided = Vec::with_capacity(scene.placements.len());
    for pl in &scene.placements {
        albedo.push(placement_albedo(asset, pl, &mut cache)?);
        sided.push(double_sided(asset, pl)?);
    }
    Ok(SceneAlbedo {
        albedo,
        double_sided: sided,
    })
}

fn prim_pointer(pl: &Placement) -> String {
    format!("/meshes/{}/primitives/{}", pl.mesh, pl.primitive)
}

/// Source vertex of output vertex `i`.
fn source_index(pl: &Placement, i: usize) -> usize {
    match &pl.unweld {
        Some(map) => map.get(i).map_or(usize::MAX, |&s| s as usize),
        None => i,
    }
}

fn placement_albedo(
    asset: &SourceAsset,
    pl: &Placement,
    cache: &mut Cache,
) -> Result<Vec<[f32; 3]>> {
    let path = &asset.path;
    let n = pl.positions.len();
    let mut out = vec![[1.0_f32; 3]; n];
    let pptr = prim_pointer(pl);
    let prim = asset
        .json
        .pointer(&pptr)
        .ok_or_else(|| Error::invalid_at(path, pptr.as_str(), "no such primitive"))?;
    let prim = Obj::new(path, &pptr, prim)?;
    let attrs = prim.opt_obj("attributes")?;

    if let Some(m) = pl.material {
        let (mptr, mv) = element(
            path,
            &asset.json,
            "materials",
            m,
            &(pptr.clone() + "/material"),
        )?;
        let mat = Obj::new(path, &mptr, mv)?;
        if let Some((pbr_ptr, pbr)) = mat.opt_obj("pbrMetallicRoughness")? {
            let pbr = Obj::new(path, &pbr_ptr, pbr)?;
            if let Some(f) = pbr.opt_numbers("baseColorFactor", 4)? {
                let f = [f[0] as f32, f[1] as f32, f[2] as f32];
                out.fill(f);
            }
            if let Some((tptr, ti)) = pbr.opt_obj("baseColorTexture")? {
                let ti = Obj::new(path, &tptr, ti)?;
                apply_texture(asset, pl, &ti, attrs.as_ref(), cache, &mut out)?;
            }
        }
    }

    if let Some((aptr, a)) = &attrs {
        let a = Obj::new(path, aptr, a)?;
        if let Some(ci) = a.opt_usize("COLOR_0")? {
            let d = accessor::read_f32(asset, ci)?;
            if d.components != 3 && d.components != 4 {
                return Err(a.err_key(
                    "COLOR_0",
                    format!(
                        "COLOR_0 must be VEC3 or VEC4, accessors[{ci}] has {} components",
                        d.components
                    ),
                ));
            }
            for (i, o) in out.iter_mut().enumerate() {
                let s = source_index(pl, i);
                let c = s
                    .checked_mul(d.components)
                    .and_then(|k| d.data.get(k..k + 3))
                    .ok_or_else(|| {
                        a.err_key(
                            "COLOR_0",
                            format!(
                                "COLOR_0 has {} elements, vertex {s} is past its end",
                                d.count
                            ),
                        )
                    })?;
                for k in 0..3 {
                    o[k] *= c[k];
                }
            }
        }
    }
    for o in &mut out {
        for c in o.iter_mut() {
            // NaN and out-of-range factors/colours: ρ must lie in [0, 1] for the series to converge.
            *c = if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) };
        }
    }
    Ok(out)
}

/// glTF sampler wrap mode.
#[derive(Clone, Copy)]
enum Wrap {
    Repeat,
    Clamp,
    Mirror,
}

fn wrap_mode(s: &Obj, key: &str) -> Result<Wrap> {
    Ok(match s.opt_usize(key)? {
        None | Some(10497) => Wrap::Repeat,
        Some(33071) => Wrap::Clamp,
        Some(33648) => Wrap::Mirror,
        Some(x) => return Err(s.err_key(key, format!("invalid wrap mode {x}"))),
    })
}

fn wrap(i: i64, n: usize, mode: Wrap) -> usize {
    let n = n as i64;
    let k = match mode {
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::Clamp => i.clamp(0, n - 1),
        Wrap::Mirror => {
            let k = i.rem_euclid(2 * n);
            if k >= n {
                2 * n - 1 - k
            } else {
                k
            }
        }
    };
    k as usize
}

impl Texture {
    /// Bilinear sample at (u, v) (glTF UV: (0,0) = top-left corner of the first texel).
    fn sample(&self, u: f32, v: f32, ws: Wrap, wt: Wrap) -> [f32; 3] {
        let x = f64::from(u) * self.width as f64 - 0.5;
        let y = f64::from(v) * self.height as f64 - 0.5;
        if !(x.is_finite() && y.is_finite()) {
            return [0.0; 3];
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let xs = [
            wrap(x0, self.width, ws),
            wrap(x0.saturating_add(1), self.width, ws),
        ];
        let ys = [
            wrap(y0, self.height, wt),
            wrap(y0.saturating_add(1), self.height, wt),
        ];
        let mut acc = [0.0_f32; 3];
        for (j, &yy) in ys.iter().enumerate() {
            let wy = if j == 0 { 1.0 - fy } else { fy };
            for (i, &xx) in xs.iter().enumerate() {
                let w = wy * if i == 0 { 1.0 - fx } else { fx };
                let t = self
                    .texels
                    .get(yy * self.width + xx)
                    .copied()
                    .unwrap_or([0.0; 3]);
                for c in 0..3 {
                    acc[c] += w * t[c];
                }
            }
        }
        acc
    }
}

/// Multiplies `out` by the base colour texture described by texture info `ti`.
fn apply_texture(
    asset: &SourceAsset,
    pl: &Placement,
    ti: &Obj,
    attrs: Option<&(String, &serde_json::Value)>,
    cache: &mut Cache,
    out: &mut [[f32; 3]],
) -> Result<()> {
    let index = ti.req_usize("index")?;
    let texcoord = ti.opt_usize("texCoord")?.unwrap_or(0);
    let (xf, texcoord) = texture_transform(ti, texcoord)?;
    let (tptr, source, ws, wt) = texture_source(asset, ti, index)?;
    let texture = match cache.get(&source) {
        Some(t) => t.clone(),
        None => {
            let t = std::rc::Rc::new(load_image(asset, source, &format!("{tptr}/source"))?);
            cache.insert(source, t.clone());
            t
        }
    };

    let name = format!("TEXCOORD_{texcoord}");
    let (a, uv) = read_texcoord(asset, pl, ti, attrs, &name)?;
    let (c, s) = (xf.rotation.cos(), xf.rotation.sin());
    for (i, o) in out.iter_mut().enumerate() {
        let sidx = source_index(pl, i);
        let t = sidx
            .checked_mul(2)
            .and_then(|k| uv.data.get(k..k + 2))
            .ok_or_else(|| {
                a.err_key(
                    &name,
                    format!(
                        "{name} has {} elements, vertex {sidx} is past its end",
                        uv.count
                    ),
                )
            })?;
        // uv' = T·R·S·uv (KHR_texture_transform).
        let (su, sv) = (f64::from(t[0]) * xf.scale[0], f64::from(t[1]) * xf.scale[1]);
        let u = c * su + s * sv + xf.offset[0];
        let v = -s * su + c * sv + xf.offset[1];
        let rgb = texture.sample(u as f32, v as f32, ws, wt);
        for k in 0..3 {
            o[k] *= rgb[k];
        }
    }
    Ok(())
}

/// `KHR_texture_transform` of a texture info: offset, rotation (radians, counter-clockwise in
/// UV), scale; the identity without the extension.
struct UvTransform {
    offset: [f64; 2],
    rotation: f64,
    scale: [f64; 2],
}

/// The texture info's `KHR_texture_transform` and the TEXCOORD set to read (its `texCoord`
/// override, else `texcoord`).
fn texture_transform(ti: &Obj, mut texcoord: usize) -> Result<(UvTransform, usize)> {
    let path = ti.path;
    let mut xf = UvTransform {
        offset: [0.0; 2],
        rotation: 0.0,
        scale: [1.0; 2],
    };
    if let Some((eptr, ext)) = ti.opt_obj("extensions")? {
        let ext = Obj::new(path, &eptr, ext)?;
        if let Some((kptr, k)) = ext.opt_obj("KHR_texture_transform")? {
            let k = Obj::new(path, &kptr, k)?;
            if let Some(o) = k.opt_numbers("offset", 2)? {
                xf.offset = [o[0], o[1]];
            }
            if let Some(r) = k.get("rotation") {
                xf.rotation = r
                    .as_f64()
                    .filter(|r| r.is_finite())
                    .ok_or_else(|| k.err_key("rotation", "must be a finite number"))?;
            }
            if let Some(s) = k.opt_numbers("scale", 2)? {
                xf.scale = [s[0], s[1]];
            }
            if let Some(tc) = k.opt_usize("texCoord")? {
                texcoord = tc;
            }
        }
    }
    Ok((xf, texcoord))
}

/// `textures[index]` (referenced from `ti`): its pointer, its `source` image and its sampler's
/// wrap modes (REPEAT without a sampler).
fn texture_source(
    asset: &SourceAsset,
    ti: &Obj,
    index: usize,
) -> Result<(String, usize, Wrap, Wrap)> {
    let path = &asset.path;
    let (tptr, tv) = element(
        path,
        &asset.json,
        "textures",
        index,
        &format!("{}/index", ti.pointer),
    )?;
    let tex = Obj::new(path, &tptr, tv)?;
    let source = tex.opt_usize("source")?.ok_or_else(|| {
        Error::unsupported(
            path,
            format!("{tptr} has no \"source\" (only extension image formats); cannot read its base colour"),
        )
    })?;
    let (ws, wt) = match tex.opt_usize("sampler")? {
        None => (Wrap::Repeat, Wrap::Repeat),
        Some(si) => {
            let (sptr, sv) = element(
                path,
                &asset.json,
                "samplers",
                si,
                &format!("{tptr}/sampler"),
            )?;
            let s = Obj::new(path, &sptr, sv)?;
            (wrap_mode(&s, "wrapS")?, wrap_mode(&s, "wrapT")?)
        }
    };
    Ok((tptr, source, ws, wt))
}

/// The primitive attribute `name` (a TEXCOORD set) as a VEC2 accessor, with the attributes
/// object for errors about it. `ti` is the texture info that asks for it.
fn read_texcoord<'a>(
    asset: &'a SourceAsset,
    pl: &Placement,
    ti: &Obj,
    attrs: Option<&'a (String, &'a serde_json::Value)>,
    name: &str,
) -> Result<(Obj<'a>, accessor::Decoded)> {
    let path = &asset.path;
    let Some((aptr, a)) = attrs else {
        return Err(Error::invalid_at(
            path,
            ti.pointer,
            format!("the primitive has no {name} for its base colour texture"),
        ));
    };
    let a = Obj::new(path, aptr, a)?;
    let uv_index = a.opt_usize(name)?.ok_or_else(|| {
        Error::invalid_at(
            path,
            ti.pointer,
            format!(
                "the base colour texture uses {name}, which {} does not have",
                prim_pointer(pl)
            ),
        )
    })?;
    let uv = accessor::read_f32(asset, uv_index)?;
    if uv.components != 2 {
        return Err(a.err_key(
            name,
            format!(
                "must be VEC2, accessors[{uv_index}] has {} components",
                uv.components
            ),
        ));
    }
    Ok((a, uv))
}

/// Pixels of the base-colour images that [`scene_albedo`] will decode: (sum, largest). Read from
/// the image headers without decoding; images it cannot read count as 0 here (the decode itself
/// reports them). Used to estimate memory before decoding ([`crate::memory`]).
#[must_use]
pub fn texture_pixels(asset: &SourceAsset, scene: &Scene) -> (u64, u64) {
    let json = &asset.json;
    let mut sources: Vec<usize> = scene
        .placements
        .iter()
        .filter_map(|pl| {
            let m = json.pointer(&format!("/materials/{}", pl.material?))?;
            let t = m.pointer("/pbrMetallicRoughness/baseColorTexture/index")?;
            let t = usize::try_from(t.as_u64()?).ok()?;
            let src = json.pointer(&format!("/textures/{t}/source"))?.as_u64()?;
            usize::try_from(src).ok()
        })
        .collect();
    sources.sort_unstable();
    sources.dedup();
    let mut sum = 0_u64;
    let mut max = 0_u64;
    for s in sources {
        let dims = image_bytes(asset, s, "/textures")
            .ok()
            .and_then(|b| crate::env::load::image_dimensions(&b));
        if let Some((w, h)) = dims {
            let px = u64::from(w) * u64::from(h);
            sum = sum.saturating_add(px);
            max = max.max(px);
        }
    }
    (sum, max)
}

/// Decodes `images[index]` into linear RGB.
fn load_image(asset: &SourceAsset, index: usize, referrer: &str) -> Result<Texture> {
    let path = &asset.path;
    let iptr = format!("/images/{index}");
    let bytes = image_bytes(asset, index, referrer)?;
    let (width, height, rgba) = crate::env::load::decode_texture(path, &bytes)
        .map_err(|e| Error::invalid_at(path, iptr.as_str(), e.to_string()))?;
    let texels = rgba
        .iter()
        .map(|p| {
            [
                srgb_to_linear(p[0]),
                srgb_to_linear(p[1]),
                srgb_to_linear(p[2]),
            ]
        })
        .collect();
    Ok(Texture {
        width,
        height,
        texels,
    })
}

/// The encoded bytes of `images[index]` (its URI's content or its buffer view).
fn image_bytes(asset: &SourceAsset, index: usize, referrer: &str) -> Result<Vec<u8>> {
    let path = &asset.path;
    let (iptr, iv) = element(path, &asset.json, "images", index, referrer)?;
    let img = Obj::new(path, &iptr, iv)?;
    let bytes: Vec<u8> = if let Some(uri) = img.opt_str("uri")? {
        super::uri::read(path, asset.root.as_deref(), &iptr, uri)?
    } else if let Some(bv) = img.opt_usize("bufferView")? {
        let (bptr, b) = element(
            path,
            &asset.json,
            "bufferViews",
            bv,
            &format!("{iptr}/bufferView"),
        )?;
        let b = Obj::new(path, &bptr, b)?;
        let buffer = b.req_usize("buffer")?;
        let off = b.opt_usize("byteOffset")?.unwrap_or(0);
        let len = b.req_usize("byteLength")?;
        let data = asset.buffers.get(buffer).ok_or_else(|| {
            b.err_key(
                "buffer",
                format!("references buffers[{buffer}], which does not exist"),
            )
        })?;
        off.checked_add(len)
            .and_then(|end| data.get(off..end))
            .ok_or_else(|| {
                b.err(format!(
                    "byteOffset {off} + byteLength {len} exceeds the {} bytes of buffers[{buffer}]",
                    data.len()
                ))
            })?
            .to_vec()
    } else {
        return Err(img.err("image has neither \"uri\" nor \"bufferView\""));
    };
    Ok(bytes)
}
