//! Decoding of glTF accessors from raw JSON + buffer bytes: every component type, normalized
//! integers (KHR_mesh_quantization), interleaved buffer views and sparse accessors, with every
//! offset and length checked against the buffer before it is read.
//!
//! Layout rules follow glTF 2.0 §3.6.2 (buffer views, strides, alignment, matrix column padding)
//! and §3.6.2.4 (normalized integers): i8 → max(c/127, −1), u8 → c/255, i16 → max(c/32767, −1),
//! u16 → c/65535. Sparse accessors (§3.6.2.3) start from the buffer view data (or zeros without
//! one) and substitute `values[k]` at element `indices[k]`.
//!
//! One reader serves both uses: [`read_f32`] / [`read_indices`] decode components, and
//! [`Source::read_bytes`] copies elements as they are stored (export), through the same view,
//! bounds and sparse checks.

use super::asset::SourceAsset;
use super::json::{element, Obj};
use crate::error::{Error, Result};
use serde_json::Value;
use std::path::Path;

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

    /// One component from exactly `self.size()` little-endian bytes, as its exact value (never
    /// normalized).
    #[must_use]
    pub fn to_f64(self, b: &[u8]) -> f64 {
        match (self, b) {
            (Self::I8, &[x]) => f64::from(x as i8),
            (Self::U8, &[x]) => f64::from(x),
            (Self::I16, &[x, y]) => f64::from(i16::from_le_bytes([x, y])),
            (Self::U16, &[x, y]) => f64::from(u16::from_le_bytes([x, y])),
            (Self::U32, &[a, b2, c, d]) => f64::from(u32::from_le_bytes([a, b2, c, d])),
            (Self::F32, &[a, b2, c, d]) => f64::from(f32::from_le_bytes([a, b2, c, d])),
            _ => f64::NAN, // unreachable: slices are always cut to `size()`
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

    /// Byte offset of each component inside an element, in glTF order (column-major).
    pub fn component_offsets(&self) -> impl Iterator<Item = usize> + '_ {
        let (size, col) = (self.component_type.size(), self.column_stride());
        (0..self.columns).flat_map(move |c| (0..self.rows).map(move |r| c * col + r * size))
    }
}

/// Where accessors are read from: the file (named in errors), its JSON and its buffers' bytes.
/// Export reads through this from its working copy; import from the [`SourceAsset`].
#[derive(Debug, Clone, Copy)]
pub struct Source<'a> {
    pub path: &'a Path,
    pub json: &'a Value,
    pub buffers: &'a [Vec<u8>],
}

impl<'a> From<&'a SourceAsset> for Source<'a> {
    fn from(asset: &'a SourceAsset) -> Self {
        Source {
            path: &asset.path,
            json: &asset.json,
            buffers: &asset.buffers,
        }
    }
}

/// An accessor's elements as stored: `info.count` elements of `info.element_size()` bytes each
/// (matrix columns keep their padding), sparse substitution applied.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Elements {
    pub info: Info,
    pub bytes: Vec<u8>,
}

impl<'a> Source<'a> {
    /// Reads and checks the declaration of `accessors[index]` (no buffer access).
    pub fn info(self, index: usize) -> Result<Info> {
        let path = self.path;
        let (pointer, v) = element(path, self.json, "accessors", index, "/accessors")?;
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

    /// The elements of `accessors[index]` as stored ([`Elements`]), every offset and length
    /// checked as for [`read_f32`].
    pub fn read_bytes(self, index: usize) -> Result<Elements> {
        let info = self.info(index)?;
        let acc = self.accessor(&info)?;
        let dense = self.dense(&info, &acc)?;
        limit(&info, &acc)?;
        let elem = info.element_size();
        let mut bytes = match dense {
            Some(d) => {
                let mut bytes = Vec::with_capacity(info.count * elem);
                for i in 0..info.count {
                    let at = d.offset + i * d.stride;
                    // In bounds by `dense`; `get` keeps this panic-free anyway.
                    match d.bytes.get(at..at + elem) {
                        Some(e) => bytes.extend_from_slice(e),
                        None => bytes.resize(bytes.len() + elem, 0),
                    }
                }
                bytes
            }
            None => vec![0; info.count * elem],
        };
        for (target, value) in self.sparse(&info, &acc)? {
            if let Some(dst) = bytes.get_mut(target * elem..(target + 1) * elem) {
                dst.copy_from_slice(value);
            }
        }
        Ok(Elements { info, bytes })
    }

    /// The accessor object `info` was read from.
    fn accessor<'i>(self, info: &'i Info) -> Result<Obj<'i>>
    where
        'a: 'i,
    {
        let ptr = info.pointer.as_str();
        // info() already validated that this pointer names an accessor object.
        let v = self
            .json
            .pointer(ptr)
            .ok_or_else(|| Error::invalid_at(self.path, ptr, "no such accessor"))?;
        Obj::new(self.path, ptr, v)
    }

    /// A buffer view's bytes and declared stride, checked against its buffer (glTF §3.6.2).
    fn view(self, index: usize, referrer: &str) -> Result<View<'a>> {
        let path = self.path;
        let (pointer, v) = element(path, self.json, "bufferViews", index, referrer)?;
        let bv = Obj::new(path, &pointer, v)?;
        let buffer = bv.req_usize("buffer")?;
        let data = self.buffers.get(buffer).ok_or_else(|| {
            bv.err_key(
                "buffer",
                format!(
                    "references buffers[{buffer}], but the asset has {} buffers",
                    self.buffers.len()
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

    /// The dense part of an accessor (`None` without a bufferView), with its offset, stride
    /// and extent checked against the view.
    fn dense(self, info: &Info, acc: &Obj) -> Result<Option<Dense<'a>>> {
        let Some(view_index) = acc.opt_usize("bufferView")? else {
            return Ok(None);
        };
        let bv = self.view(view_index, &format!("{}/bufferView", info.pointer))?;
        let csize = info.component_type.size();
        let elem = info.element_size();
        let count = info.count;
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
            Some(n) if n <= bv.bytes.len() => Ok(Some(Dense {
                bytes: bv.bytes,
                offset,
                stride,
            })),
            _ => Err(acc.err(format!(
                "count {count} exceeds buffer view length: {count} elements of {elem} bytes at stride {stride} from byteOffset {offset} do not fit in the {} bytes of {}",
                bv.bytes.len(),
                bv.pointer
            ))),
        }
    }

    /// The sparse substitutions of an accessor (glTF §3.6.2.3): (element index, element bytes)
    /// in order, indices checked to strictly increase below `count`. Empty when not sparse.
    fn sparse(self, info: &Info, acc: &Obj) -> Result<Vec<(usize, &'a [u8])>> {
        let Some((sptr, s)) = acc.opt_obj("sparse")? else {
            return Ok(Vec::new());
        };
        let path = self.path;
        let sp = Obj::new(path, &sptr, s)?;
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
        let isz = itype.size();
        let ibytes = self.sparse_slice(&io, n, isz, isz)?;
        let elem = info.element_size();
        let vbytes = self.sparse_slice(&vo, n, elem, info.component_type.size())?;

        let mut out = Vec::with_capacity(n);
        let mut prev: Option<u32> = None;
        for k in 0..n {
            let idx = ibytes
                .get(k * isz..(k + 1) * isz)
                .map_or(u32::MAX, |b| itype.to_u32(b));
            if idx as usize >= info.count {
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
            out.push((
                idx as usize,
                vbytes.get(k * elem..(k + 1) * elem).unwrap_or_default(),
            ));
        }
        Ok(out)
    }

    /// The bytes of a sparse `indices`/`values` block: `n` tightly packed items of `item` bytes.
    fn sparse_slice(self, o: &Obj, n: usize, item: usize, align: usize) -> Result<&'a [u8]> {
        let vi = o.req_usize("bufferView")?;
        let bv = self.view(vi, &format!("{}/bufferView", o.pointer))?;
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

    /// Decodes every component of the accessor `info` describes with `conv` (bytes → T).
    fn decode<T: Copy>(self, info: &Info, zero: T, conv: impl Fn(&[u8]) -> T) -> Result<Vec<T>> {
        let acc = self.accessor(info)?;
        let dense = self.dense(info, &acc)?;
        let total = limit(info, &acc)?;
        let csize = info.component_type.size();
        let offsets: Vec<usize> = info.component_offsets().collect();
        let component = |bytes: &[u8], at: usize| bytes.get(at..at + csize).map_or(zero, &conv);
        let mut out = match dense {
            Some(d) => {
                let mut out = Vec::with_capacity(total);
                for i in 0..info.count {
                    let base = d.offset + i * d.stride;
                    // In bounds by `dense`; `get` keeps this panic-free anyway.
                    out.extend(offsets.iter().map(|&o| component(d.bytes, base + o)));
                }
                out
            }
            None => vec![zero; total],
        };
        for (target, value) in self.sparse(info, &acc)? {
            let first = target * info.components;
            for (slot, &o) in out.iter_mut().skip(first).zip(&offsets) {
                if value.get(o..o + csize).is_some() {
                    *slot = component(value, o);
                }
            }
        }
        Ok(out)
    }
}

/// A buffer view's bytes and declared stride, checked against its buffer.
struct View<'a> {
    pointer: String,
    bytes: &'a [u8],
    stride: Option<usize>,
    /// The view's byteOffset into its buffer (for alignment checks).
    buffer_offset: usize,
}

/// Where the dense elements of an accessor lie in its view's bytes.
struct Dense<'a> {
    bytes: &'a [u8],
    offset: usize,
    stride: usize,
}

/// count × components, refused above [`MAX_COMPONENTS`] before anything is allocated.
fn limit(info: &Info, acc: &Obj) -> Result<usize> {
    let count = info.count;
    count
        .checked_mul(info.components)
        .filter(|&t| t <= MAX_COMPONENTS)
        .ok_or_else(|| {
            acc.err(format!(
                "count {count} × {} components exceeds the limit of {MAX_COMPONENTS} components",
                info.components
            ))
        })
}

/// Reads and checks the declaration of `accessors[index]` of `asset` (no buffer access).
pub fn info(asset: &SourceAsset, index: usize) -> Result<Info> {
    Source::from(asset).info(index)
}

/// Decodes `accessors[index]` of `asset` as f32.
pub fn read_f32(asset: &SourceAsset, index: usize) -> Result<Decoded> {
    let info = info(asset, index)?;
    let (ct, norm) = (info.component_type, info.normalized);
    let data = Source::from(asset).decode(&info, 0.0f32, |b| ct.to_f32(b, norm))?;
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
    Source::from(asset).decode(&info, 0u32, |b| ct.to_u32(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn read(accessor: Value, views: Value, buffer: Vec<u8>) -> Result<Elements> {
        let json = json!({"accessors": [accessor], "bufferViews": views,
            "buffers": [{"byteLength": buffer.len()}]});
        let buffers = vec![buffer];
        Source {
            path: Path::new("t.gltf"),
            json: &json,
            buffers: &buffers,
        }
        .read_bytes(0)
    }

    #[test]
    fn reads_strided_elements() {
        // Two VEC3 u8 elements, interleaved with stride 4 starting at byte 1 of the view.
        let el = read(
            json!({"bufferView": 0, "byteOffset": 1, "componentType": 5121, "count": 2, "type": "VEC3"}),
            json!([{"buffer": 0, "byteLength": 9, "byteStride": 4}]),
            vec![9, 1, 2, 3, 9, 4, 5, 6, 9, 9],
        )
        .unwrap();
        assert_eq!(el.info.element_size(), 3);
        assert_eq!(el.bytes, [1, 2, 3, 4, 5, 6]);
    }

    #[test]
    fn reads_sparse_without_buffer_view_and_pads_matrices() {
        // 3 SCALAR u16 zeros, sparse: index 2 ← 7 (u8 indices at 0, values at 2).
        let el = read(
            json!({"componentType": 5123, "count": 3, "type": "SCALAR",
                "sparse": {"count": 1, "indices": {"bufferView": 0, "componentType": 5121},
                           "values": {"bufferView": 0, "byteOffset": 2}}}),
            json!([{"buffer": 0, "byteLength": 4}]),
            vec![2, 0, 7, 0],
        )
        .unwrap();
        assert_eq!(el.bytes, [0, 0, 0, 0, 7, 0]);
        // MAT2 of bytes: each column padded to 4 bytes → 8-byte elements.
        let el = read(
            json!({"bufferView": 0, "componentType": 5120, "count": 1, "type": "MAT2"}),
            json!([{"buffer": 0, "byteLength": 8}]),
            vec![1, 2, 0, 0, 3, 4, 0, 0],
        )
        .unwrap();
        assert_eq!(el.info.element_size(), 8);
        assert_eq!(
            el.info.component_offsets().collect::<Vec<_>>(),
            [0, 1, 4, 5]
        );
    }

    #[test]
    fn rejects_out_of_range_reads() {
        let cases = [
            // Accessor runs past its view.
            (
                json!({"bufferView": 0, "componentType": 5126, "count": 2, "type": "VEC2"}),
                json!([{"buffer": 0, "byteLength": 8}]),
            ),
            // View runs past its buffer.
            (
                json!({"bufferView": 0, "componentType": 5126, "count": 1, "type": "VEC2"}),
                json!([{"buffer": 0, "byteOffset": 4, "byteLength": 8}]),
            ),
            // Sparse index beyond count.
            (
                json!({"componentType": 5121, "count": 1, "type": "SCALAR",
                "sparse": {"count": 1, "indices": {"bufferView": 0, "componentType": 5121},
                           "values": {"bufferView": 0, "byteOffset": 1}}}),
                json!([{"buffer": 0, "byteLength": 8}]),
            ),
            // Unknown component type, missing view.
            (
                json!({"bufferView": 0, "componentType": 5124, "count": 1, "type": "SCALAR"}),
                json!([{"buffer": 0, "byteLength": 8}]),
            ),
            (
                json!({"bufferView": 3, "componentType": 5126, "count": 1, "type": "SCALAR"}),
                json!([]),
            ),
        ];
        for (acc, views) in cases {
            let r = read(acc.clone(), views, vec![5u8; 8]);
            assert!(matches!(r, Err(Error::Invalid { .. })), "{acc}: {r:?}");
        }
    }

    #[test]
    fn bytes_and_floats_agree() {
        // Interleaved normalized u8 VEC2 with a sparse substitution: both reads see the same.
        let json = json!({"accessors": [{"bufferView": 0, "componentType": 5121, "normalized": true,
                "count": 2, "type": "VEC2",
                "sparse": {"count": 1, "indices": {"bufferView": 1, "componentType": 5121},
                           "values": {"bufferView": 1, "byteOffset": 2}}}],
            "bufferViews": [{"buffer": 0, "byteLength": 8, "byteStride": 4},
                            {"buffer": 0, "byteOffset": 8, "byteLength": 4}],
            "buffers": [{"byteLength": 12}]});
        let asset = SourceAsset {
            path: "t.gltf".into(),
            json,
            buffers: vec![vec![255, 0, 9, 9, 51, 102, 9, 9, 1, 0, 0, 255]],
            is_glb: false,
            root: None,
        };
        let el = Source::from(&asset).read_bytes(0).unwrap();
        assert_eq!(el.bytes, [255, 0, 0, 255]);
        let f = read_f32(&asset, 0).unwrap();
        assert_eq!(f.data, [1.0, 0.0, 0.0, 1.0]);
    }
}
