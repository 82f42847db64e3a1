//! Decoding of glTF accessors from raw JSON + buffer bytes: every component type, normalized
//! integers (KHR_mesh_quantization), interleaved buffer views and sparse accessors, with every
//! offset and length checked against the buffer before it is read.
//!
//! Layout rules follow glTF 2.0 §3.6.2 (buffer views, strides, alignment, matrix column padding)
//! and §3.6.2.4 (normalized integers): i8 → max(c/127, −1), u8 → c/255, i16 → max(c/32767, −1),
//! u16 → c/65535. Sparse accessors (§3.6.2.3) start from the buffer view data (or zeros without
//! one) and substitute `values[k]` at element `indices[k]`.

use super::asset::SourceAsset;
use super::json::{element, Obj};
use crate::error::{Error, Result};

/// A decoded accessor: `count` elements of `components` f32 each (normalized integers mapped to
/// [0,1]/[−1,1] per the glTF spec, other integers converted exactly), element-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub count: usize,
    pub components: usize,
    pub data: Vec<f32>,
}

/// Upper bound on decoded components (count × components) of one accessor: 2^28 (1 GiB of f32).
/// Only accessors without a buffer view can reach it (others are bounded by their buffer), so an
/// absurd `count` is refused before anything is allocated.
pub const MAX_COMPONENTS: usize = 1 << 28;

/// glTF `componentType`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ComponentType {
    I8,
    U8,
    I16,
    U16,
    U32,
    F32,
}

impl ComponentType {
    /// From the glTF code (5120…5126, 5124 is not allowed in glTF 2.0).
    #[must_use]
    pub fn from_code(code: usize) -> Option<Self> {
        Some(match code {
            5120 => Self::I8,
            5121 => Self::U8,
            5122 => Self::I16,
            5123 => Self::U16,
            5125 => Self::U32,
            5126 => Self::F32,
            _ => return None,
        })
    }

    /// The glTF code.
    #[must_use]
    pub fn code(self) -> u32 {
        match self {
            Self::I8 => 5120,
            Self::U8 => 5121,
            Self::I16 => 5122,
            Self::U16 => 5123,
            Self::U32 => 5125,
            Self::F32 => 5126,
        }
    }

    /// Size in bytes.
    #[must_use]
    pub fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::U32 | Self::F32 => 4,
        }
    }

    /// One component from exactly `self.size()` little-endian bytes, as f32 (normalized per spec).
    fn to_f32(self, b: &[u8], normalized: bool) -> f32 {
        match (self, b) {
            (Self::I8, &[x]) => {
                let c = f32::from(x as i8);
                if normalized {
                    (c / 127.0).max(-1.0)
                } else {
                    c
                }
            }
            (Self::U8, &[x]) => {
                let c = f32::from(x);
                if normalized {
                    c / 255.0
                } else {
                    c
                }
            }
            (Self::I16, &[x, y]) => {
                let c = f32::from(i16::from_le_bytes([x, y]));
                if normalized {
                    (c / 32767.0).max(-1.0)
                } else {
                    c
                }
            }
            (Self::U16, &[x, y]) => {
                let c = f32::from(u16::from_le_bytes([x, y]));
                if normalized {
                    c / 65535.0
                } else {
                    c
                }
            }
            (Self::U32, &[a, b2, c, d]) => u32::from_le_bytes([a, b2, c, d]) as f32,
            (Self::F32, &[a, b2, c, d]) => f32::from_le_bytes([a, b2, c, d]),
            _ => f32::NAN, // unreachable: slices are always cut to `size()`
        }
    }

    /// One unsigned integer component (U8/U16/U32) from exactly `self.size()` bytes.
    fn to_u32(self, b: &[u8]) -> u32 {
        match (self, b) {
            (Self::U8, &[x]) => u32::from(x),
            (Self::U16, &[x, y]) => u32::from(u16::from_le_bytes([x, y])),
            (Self::U32, &[a, b2, c, d]) => u32::from_le_bytes([a, b2, c, d]),
            _ => u32::MAX, // unreachable: only called for unsigned types with sized slices
        }
    }
}

/// What an accessor declares, checked: element count, type and component type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Info {
    /// JSON pointer of the accessor, e.g. `/accessors/3`.
    pub pointer: String,
    pub count: usize,
    pub component_type: ComponentType,
    pub normalized: bool,
    /// The glTF `type` string (`SCALAR`, `VEC3`, `MAT4`, …).
    pub type_name: &'static str,
    /// Components per element (1…16).
    pub components: usize,
    /// Matrix columns (1 for SCALAR/VECn) and rows (components per column).
    columns: usize,
    rows: usize,
}

impl Info {
    /// Bytes between the start of one column and the next (matrix columns are 4-byte aligned).
    fn column_stride(&self) -> usize {
        let raw = self.rows * self.component_type.size();
        if self.columns > 1 {
            raw.div_ceil(4) * 4
        } else {
            raw
        }
    }

    /// Bytes of one tightly packed element (including matrix column padding).
    #[must_use]
    pub fn element_size(&self) -> usize {
        self.columns * self.column_stride()
    }
}

/// Reads and checks the declaration of `accessors[index]` (no buffer access).
pub fn info(asset: &SourceAsset, index: usize) -> Result<Info> {
    let path = &asset.path;
    let (pointer, v) = element(path, &asset.json, "accessors", index, "/accessors")?;
    let acc = Obj::new(path, &pointer, v)?;
    let code = acc.req_usize("componentType")?;
    let component_type = ComponentType::from_code(code)
        .ok_or_else(|| acc.err_key("componentType", format!("invalid componentType {code}")))?;
    let normalized = acc.opt_bool("normalized")?.unwrap_or(false);
    if normalized && matches!(component_type, ComponentType::U32 | ComponentType::F32) {
        return Err(acc.err_key(
            "normalized",
            format!("componentType {code} cannot be normalized"),
        ));
    }
    let type_str = acc
        .opt_str("type")?
        .ok_or_else(|| acc.err("missing required member \"type\""))?;
    let (type_name, columns, rows) = match type_str {
        "SCALAR" => ("SCALAR", 1, 1),
        "VEC2" => ("VEC2", 1, 2),
        "VEC3" => ("VEC3", 1, 3),
        "VEC4" => ("VEC4", 1, 4),
        "MAT2" => ("MAT2", 2, 2),
        "MAT3" => ("MAT3", 3, 3),
        "MAT4" => ("MAT4", 4, 4),
        other => return Err(acc.err_key("type", format!("invalid accessor type {other:?}"))),
    };
    let count = acc.req_usize("count")?;
    Ok(Info {
        pointer,
        count,
        component_type,
        normalized,
        type_name,
        components: columns * rows,
        columns,
        rows,
    })
}

/// A buffer view's bytes and declared stride, checked against its buffer.
struct View<'a> {
    pointer: String,
    bytes: &'a [u8],
    stride: Option<usize>,
    /// The view's byteOffset into its buffer (for alignment checks).
    buffer_offset: usize,
}

fn view<'a>(asset: &'a SourceAsset, index: usize, referrer: &str) -> Result<View<'a>> {
    let path = &asset.path;
    let (pointer, v) = element(path, &asset.json, "bufferViews", index, referrer)?;
    let bv = Obj::new(path, &pointer, v)?;
    let buffer = bv.req_usize("buffer")?;
    let data = asset.buffers.get(buffer).ok_or_else(|| {
        bv.err_key(
            "buffer",
            format!(
                "references buffers[{buffer}], but the asset has {} buffers",
                asset.buffers.len()
            ),
        )
    })?;
    let offset = bv.opt_usize("byteOffset")?.unwrap_or(0);
    let length = bv.req_usize("byteLength")?;
    let end = offset
        .checked_add(length)
        .filter(|&e| e <= data.len())
        .ok_or_else(|| {
            bv.err(format!(
                "byteOffset {offset} + byteLength {length} exceeds the length {} of buffers[{buffer}]",
                data.len()
            ))
        })?;
    let stride = bv.opt_usize("byteStride")?;
    if let Some(s) = stride {
        if !(4..=252).contains(&s) || s % 4 != 0 {
            return Err(bv.err_key(
                "byteStride",
                format!("byteStride {s} must be a multiple of 4 in 4..=252"),
            ));
        }
    }
    Ok(View {
        bytes: &data[offset..end],
        stride,
        buffer_offset: offset,
        pointer,
    })
}

/// Decodes every component of `accessors[index]` with `conv` (component type, bytes) → T.
fn decode<T: Copy>(
    asset: &SourceAsset,
    info: &Info,
    zero: T,
    conv: impl Fn(&[u8]) -> T,
) -> Result<Vec<T>> {
    let path = &asset.path;
    let index_ptr = info.pointer.as_str();
    // info() already validated that this pointer names an accessor object.
    let v = asset
        .json
        .pointer(index_ptr)
        .ok_or_else(|| Error::invalid_at(path, index_ptr, "no such accessor"))?;
    let acc = Obj::new(path, index_ptr, v)?;
    let count = info.count;
    let limit = || {
        count
            .checked_mul(info.components)
            .filter(|&t| t <= MAX_COMPONENTS)
            .ok_or_else(|| {
                acc.err(format!(
                    "count {count} × {} components exceeds the limit of {MAX_COMPONENTS} components",
                    info.components
                ))
            })
    };
    let csize = info.component_type.size();
    let elem = info.element_size();
    let col_stride = info.column_stride();

    let mut out: Vec<T>;
    if let Some(view_index) = acc.opt_usize("bufferView")? {
        let bv = view(asset, view_index, &format!("{index_ptr}/bufferView"))?;
        let offset = acc.opt_usize("byteOffset")?.unwrap_or(0);
        if offset % csize != 0 || (bv.buffer_offset.wrapping_add(offset)) % csize != 0 {
            return Err(acc.err(format!(
                "byteOffset {offset} (buffer offset {}) is not a multiple of the component size {csize}",
                bv.buffer_offset.wrapping_add(offset)
            )));
        }
        let stride = bv.stride.unwrap_or(elem);
        if stride < elem {
            return Err(acc.err(format!(
                "byteStride {stride} of {} is smaller than the element size {elem}",
                bv.pointer
            )));
        }
        let need = match count.checked_sub(1) {
            None => Some(0),
            Some(last) => last
                .checked_mul(stride)
                .and_then(|x| x.checked_add(offset))
                .and_then(|x| x.checked_add(elem)),
        };
        match need {
            Some(n) if n <= bv.bytes.len() => {}
            _ => {
                return Err(acc.err(format!(
                    "count {count} exceeds buffer view length: {count} elements of {elem} bytes at stride {stride} from byteOffset {offset} do not fit in the {} bytes of {}",
                    bv.bytes.len(),
                    bv.pointer
                )))
            }
        }
        out = Vec::with_capacity(limit()?);
        for i in 0..count {
            let base = offset + i * stride;
            for c in 0..info.columns {
                let cb = base + c * col_stride;
                for r in 0..info.rows {
                    let at = cb + r * csize;
                    // In bounds by the `need` check above; `get` keeps this panic-free anyway.
                    out.push(bv.bytes.get(at..at + csize).map_or(zero, &conv));
                }
            }
        }
    } else {
        out = vec![zero; limit()?];
    }

    if let Some((sptr, s)) = acc.opt_obj("sparse")? {
        apply_sparse(asset, info, &sptr, s, &mut out, &conv)?;
    }
    Ok(out)
}

fn apply_sparse<T: Copy>(
    asset: &SourceAsset,
    info: &Info,
    sptr: &str,
    s: &serde_json::Value,
    out: &mut [T],
    conv: &impl Fn(&[u8]) -> T,
) -> Result<()> {
    let path = &asset.path;
    let sp = Obj::new(path, sptr, s)?;
    let n = sp.req_usize("count")?;
    if n == 0 || n > info.count {
        return Err(sp.err_key(
            "count",
            format!(
                "sparse count {n} must be in 1..={} (the accessor count)",
                info.count
            ),
        ));
    }
    let (iptr, iv) = sp
        .opt_obj("indices")?
        .ok_or_else(|| sp.err("missing required member \"indices\""))?;
    let (vptr, vv) = sp
        .opt_obj("values")?
        .ok_or_else(|| sp.err("missing required member \"values\""))?;
    let io = Obj::new(path, &iptr, iv)?;
    let vo = Obj::new(path, &vptr, vv)?;

    // Indices: tightly packed unsigned integers, strictly increasing, < count.
    let icode = io.req_usize("componentType")?;
    let itype = match ComponentType::from_code(icode) {
        Some(t @ (ComponentType::U8 | ComponentType::U16 | ComponentType::U32)) => t,
        _ => {
            return Err(io.err_key(
                "componentType",
                format!("sparse indices componentType {icode} must be 5121, 5123 or 5125"),
            ))
        }
    };
    let ibytes = sparse_slice(asset, &io, n, itype.size(), itype.size())?;
    let elem = info.element_size();
    let vbytes = sparse_slice(asset, &vo, n, elem, info.component_type.size())?;

    let csize = info.component_type.size();
    let col_stride = info.column_stride();
    let isz = itype.size();
    let mut prev: Option<u32> = None;
    for k in 0..n {
        let idx = ibytes
            .get(k * isz..(k + 1) * isz)
            .map_or(u32::MAX, |b| itype.to_u32(b));
        let target = idx as usize;
        if target >= info.count {
            return Err(io.err(format!(
                "sparse index {idx} at position {k} is out of range (accessor count {})",
                info.count
            )));
        }
        if prev.is_some_and(|p| idx <= p) {
            return Err(io.err(format!(
                "sparse indices must strictly increase ({idx} at position {k} follows {})",
                prev.unwrap_or(0)
            )));
        }
        prev = Some(idx);
        let mut o = target * info.components;
        for c in 0..info.columns {
            for r in 0..info.rows {
                let at = k * elem + c * col_stride + r * csize;
                if let (Some(b), Some(slot)) = (vbytes.get(at..at + csize), out.get_mut(o)) {
                    *slot = conv(b);
                }
                o += 1;
            }
        }
    }
    Ok(())
}

/// The bytes of a sparse `indices`/`values` block: `n` tightly packed items of `item` bytes.
fn sparse_slice<'a>(
    asset: &'a SourceAsset,
    o: &Obj,
    n: usize,
    item: usize,
    align: usize,
) -> Result<&'a [u8]> {
    let vi = o.req_usize("bufferView")?;
    let bv = view(asset, vi, &format!("{}/bufferView", o.pointer))?;
    if bv.stride.is_some() {
        return Err(o.err(format!(
            "{} is used by a sparse accessor and must not define byteStride",
            bv.pointer
        )));
    }
    let offset = o.opt_usize("byteOffset")?.unwrap_or(0);
    if offset % align != 0 || bv.buffer_offset.wrapping_add(offset) % align != 0 {
        return Err(o.err(format!(
            "byteOffset {offset} is not a multiple of the component size {align}"
        )));
    }
    let end = n
        .checked_mul(item)
        .and_then(|x| x.checked_add(offset))
        .filter(|&e| e <= bv.bytes.len())
        .ok_or_else(|| {
            o.err(format!(
                "sparse count {n} exceeds buffer view length: {n} items of {item} bytes from byteOffset {offset} do not fit in the {} bytes of {}",
                bv.bytes.len(),
                bv.pointer
            ))
        })?;
    Ok(&bv.bytes[offset..end])
}

/// Decodes `accessors[index]` of `asset` as f32.
pub fn read_f32(asset: &SourceAsset, index: usize) -> Result<Decoded> {
    let info = info(asset, index)?;
    let (ct, norm) = (info.component_type, info.normalized);
    let data = decode(asset, &info, 0.0f32, |b| ct.to_f32(b, norm))?;
    Ok(Decoded {
        count: info.count,
        components: info.components,
        data,
    })
}

/// Decodes an index accessor (`accessors[index]`, u8/u16/u32 scalars) as u32.
pub fn read_indices(asset: &SourceAsset, index: usize) -> Result<Vec<u32>> {
    let info = info(asset, index)?;
    let err = |m: String| Error::invalid_at(&asset.path, info.pointer.as_str(), m);
    if info.type_name != "SCALAR" {
        return Err(err(format!(
            "index accessor must be SCALAR, is {}",
            info.type_name
        )));
    }
    if !matches!(
        info.component_type,
        ComponentType::U8 | ComponentType::U16 | ComponentType::U32
    ) || info.normalized
    {
        return Err(err(format!(
            "index accessor componentType {} must be an unnormalized 5121, 5123 or 5125",
            info.component_type.code()
        )));
    }
    let ct = info.component_type;
    decode(asset, &info, 0u32, |b| ct.to_u32(b))
}
