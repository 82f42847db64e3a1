//! Buffers (step 3 of [`super::write`]): every original buffer is laid into one consolidated
//! buffer at a 16-byte aligned offset (minus the byte ranges cut by [`Doc::drop_views`]),
//! followed by the appended data; bufferViews are re-pointed. Images are embedded (`.glb`) or
//! listed for copying (`.gltf`), and the index-renumbering helpers live here.

use super::doc::{array_len, array_mut, items, Doc};
use super::output::Format;
use super::{BUFFER_ALIGN, VIEW_ALIGN};
use crate::error::{Error, Result};
use crate::scene::uri::{self, Data, Target};
use serde_json::Value;
use std::collections::{BTreeSet, HashMap};
use std::fs;
use std::path::{Path, PathBuf};

impl Doc<'_> {
    /// Removes the bufferViews marked in `remove` (all within the original buffers), records
    /// their byte ranges as [`Doc::cuts`] and renumbers every `bufferView` key; returns how many
    /// were removed.
    pub(super) fn drop_views(&mut self, remove: &[bool]) -> Result<usize> {
        let path = self.asset.path.clone();
        let range = |bv: &Value| -> Option<(usize, usize, usize)> {
            let b = bv.get("buffer")?.as_u64()? as usize;
            let o = bv.get("byteOffset").map_or(Some(0), Value::as_u64)? as usize;
            let l = bv.get("byteLength")?.as_u64()? as usize;
            Some((b, o, o.checked_add(l)?))
        };
        let all: Vec<Value> = items(&self.json, "bufferViews").cloned().collect();
        let mut dropped: Vec<Vec<(usize, usize)>> = vec![Vec::new(); self.buffers.len()];
        let mut kept: Vec<Vec<(usize, usize)>> = vec![Vec::new(); self.buffers.len()];
        for (k, bv) in all.iter().enumerate() {
            let (b, s, e) = range(bv).ok_or_else(|| {
                Error::invalid_at(&path, format!("/bufferViews/{k}"), "invalid buffer range")
            })?;
            let list = if remove.get(k).copied().unwrap_or(false) {
                &mut dropped
            } else {
                &mut kept
            };
            list.get_mut(b)
                .ok_or_else(|| {
                    Error::invalid_at(&path, format!("/bufferViews/{k}"), "no such buffer")
                })?
                .push((s, e));
        }
        for (b, mut ranges) in dropped.into_iter().enumerate() {
            ranges.sort_unstable();
            // Merge ranges separated by view alignment padding only.
            let mut merged: Vec<(usize, usize)> = Vec::new();
            for (s, e) in ranges {
                match merged.last_mut() {
                    Some(last) if s <= last.1 + VIEW_ALIGN => last.1 = last.1.max(e),
                    _ => merged.push((s, e)),
                }
            }
            let len = self.buffers[b].len();
            let mut cuts = Vec::new();
            for (s, e) in merged {
                let e = e.min(len);
                let (s, e) = if e == len {
                    // Nothing follows: also drop the padding after the last view kept before.
                    let before = kept[b].iter().map(|k| k.1).filter(|&ke| ke <= s).max();
                    (before.unwrap_or(0), e)
                } else {
                    // Later views move by a multiple of 16 bytes and keep their alignment.
                    (s, s + (e.saturating_sub(s)) / BUFFER_ALIGN * BUFFER_ALIGN)
                };
                if e > s && !kept[b].iter().any(|&(ks, ke)| ks < e && s < ke) {
                    cuts.push((s, e));
                }
            }
            self.cuts[b] = cuts;
        }
        let keep: Vec<bool> = remove.iter().map(|r| !r).collect();
        let map = renumber(&keep);
        if let Some(views) = self
            .json
            .get_mut("bufferViews")
            .and_then(Value::as_array_mut)
        {
            let mut k = 0;
            views.retain(|_| {
                k += 1;
                keep.get(k - 1).copied().unwrap_or(true)
            });
        }
        remap_all(&mut self.json, "bufferView", &map);
        self.first_new_view = array_len(&self.json, "bufferViews");
        Ok(remove.iter().filter(|&&r| r).count())
    }

    /// Images: `.glb` embeds every image file (and data URI) as a bufferView; `.gltf` keeps URIs
    /// and returns the (source, destination) copies needed when the output is in another folder,
    /// whose URIs then name the copies. URIs are resolved by [`uri::classify`] and files found by [`uri::locate`] (the asset's
    /// `root` rule); references elsewhere (schemes, absolute paths) are kept as they are. A `..`
    /// URI names a file outside the asset's folder, shared with other assets: a `.gltf` written
    /// elsewhere refers to that same file by a new relative URI instead of copying it.
    pub(super) fn images(
        &mut self,
        format: Format,
        out_dir: &Path,
        same_folder: bool,
    ) -> Result<Vec<(PathBuf, PathBuf)>> {
        let mut copies = Vec::new();
        let mut seen = BTreeSet::new();
        for i in 0..array_len(&self.json, "images") {
            let ptr = format!("/images/{i}");
            let Some(uri) = self.json["images"][i]
                .get("uri")
                .and_then(Value::as_str)
                .map(str::to_string)
            else {
                continue;
            };
            match format {
                Format::Glb => self.embed(&ptr, i, &uri)?,
                Format::Gltf => {
                    let Some(rel) = self.image_file(&ptr, &uri)? else {
                        continue;
                    };
                    // Checked even when nothing is copied: the root rule covers every file.
                    let src = self.locate(&ptr, &uri)?;
                    if same_folder {
                        continue;
                    }
                    if rel.starts_with("..") {
                        let uri = self.uri_from(out_dir, &ptr, &src)?;
                        self.json["images"][i]["uri"] = Value::from(uri);
                    } else {
                        // The copy's own name: a query or fragment named no file of its own.
                        self.json["images"][i]["uri"] = Value::from(uri::encode_path(&rel));
                        if seen.insert(rel.clone()) {
                            copies.push((src, out_dir.join(&rel)));
                        }
                    }
                }
            }
        }
        Ok(copies)
    }

    /// The file of image `ptr`'s relative URI `uri`, by the asset's root rule.
    fn locate(&self, ptr: &str, uri: &str) -> Result<PathBuf> {
        uri::locate(&self.asset.path, self.asset.root.as_deref(), ptr, uri)
    }

    /// A relative URI from the folder `out_dir` to the canonical file `src`.
    fn uri_from(&self, out_dir: &Path, ptr: &str, src: &Path) -> Result<String> {
        let out = fs::canonicalize(out_dir).map_err(|e| Error::io(out_dir, e))?;
        let rel = uri::relative_path(&out, src).ok_or_else(|| {
            Error::unsupported(
                self.path(),
                format!(
                    "{ptr}: no relative URI leads from {} to {}; write the output beside the input",
                    out.display(),
                    src.display()
                ),
            )
        })?;
        Ok(uri::encode_path(&rel))
    }

    /// The relative path of image `ptr`'s URI (`None` for a data URI or a reference elsewhere).
    fn image_file(&self, ptr: &str, uri: &str) -> Result<Option<PathBuf>> {
        match uri::classify(uri) {
            Ok(Target::Relative(rel)) => uri::file_path(uri, rel)
                .map(Some)
                .map_err(|m| Error::invalid_at(self.path(), format!("{ptr}/uri"), m)),
            Ok(Target::Data(_) | Target::Elsewhere(_)) => Ok(None),
            Err(m) => Err(Error::invalid_at(self.path(), format!("{ptr}/uri"), m)),
        }
    }

    /// Embeds image `i` (at `ptr`, URI `uri`) as a new bufferView, with its MIME type when the
    /// image declares none; a reference elsewhere is kept.
    fn embed(&mut self, ptr: &str, i: usize, uri: &str) -> Result<()> {
        let path = self.asset.path.clone();
        let (bytes, mime) = if let Ok(Target::Data(rest)) = uri::classify(uri) {
            let data = Data::parse(rest)
                .map_err(|_| Error::invalid_at(&path, ptr, "malformed data URI"))?;
            if !data.base64 {
                return Err(Error::unsupported(
                    &path,
                    format!("{ptr}: data URI is not base64"),
                ));
            }
            let bytes = data
                .decode()
                .map_err(|m| Error::invalid_at(&path, ptr, m))?;
            (bytes, Some(data.mime.to_string()).filter(|m| !m.is_empty()))
        } else {
            let Some(rel) = self.image_file(ptr, uri)? else {
                return Ok(()); // A URL: a .glb may reference it as it is.
            };
            let file = self.locate(ptr, uri)?;
            let bytes = fs::read(&file).map_err(|e| Error::io(&file, e))?;
            (bytes, mime_from_name(&rel).map(str::to_string))
        };
        let view = self.push_view(&bytes, None, None)?;
        let img = self.json["images"][i]
            .as_object_mut()
            .ok_or_else(|| Error::invalid_at(&path, ptr, "not an object"))?;
        img.shift_remove("uri");
        img.insert("bufferView".into(), Value::from(view as u64));
        if !img.contains_key("mimeType") {
            let mime = mime.ok_or_else(|| {
                Error::unsupported(&path, format!("{ptr}: unknown image type of {uri:?}"))
            })?;
            img.insert("mimeType".into(), Value::from(mime));
        }
        Ok(())
    }

    /// Lays the original buffers (16-aligned) and the appended data into one buffer, re-points
    /// every bufferView and replaces `buffers` by a single buffer (`uri` for .gltf).
    pub(super) fn consolidate(&mut self, bin_uri: Option<&str>) -> Result<Vec<u8>> {
        let mut out = Vec::new();
        let mut offsets = Vec::with_capacity(self.buffers.len());
        for (b, cuts) in self.buffers.iter().zip(&self.cuts) {
            out.resize(out.len().div_ceil(BUFFER_ALIGN) * BUFFER_ALIGN, 0);
            offsets.push(out.len());
            let mut pos = 0;
            for &(start, end) in cuts {
                out.extend_from_slice(b.get(pos..start).unwrap_or_default());
                pos = end;
            }
            out.extend_from_slice(b.get(pos..).unwrap_or_default());
        }
        if !self.appended.is_empty() {
            out.resize(out.len().div_ceil(BUFFER_ALIGN) * BUFFER_ALIGN, 0);
        }
        let appended_at = out.len();
        out.extend_from_slice(&self.appended);
        let first_new = self.first_new_view;
        let path = self.asset.path.clone();
        for (k, bv) in array_mut(&mut self.json, "bufferViews")?
            .iter_mut()
            .enumerate()
        {
            let ptr = format!("/bufferViews/{k}");
            let bv = bv
                .as_object_mut()
                .ok_or_else(|| Error::invalid_at(&path, &ptr, "not an object"))?;
            let old = bv.get("byteOffset").map_or(Some(0), Value::as_u64);
            let old =
                old.ok_or_else(|| Error::invalid_at(&path, &ptr, "invalid byteOffset"))? as usize;
            let (base, old) = if k >= first_new {
                (appended_at, old)
            } else {
                let b = bv
                    .get("buffer")
                    .and_then(Value::as_u64)
                    .map(|b| b as usize)
                    .filter(|&b| b < offsets.len())
                    .ok_or_else(|| Error::invalid_at(&path, &ptr, "invalid buffer"))?;
                // Bytes cut out before this view (no view lies inside a cut).
                let cut: usize = self.cuts[b]
                    .iter()
                    .filter(|c| c.1 <= old)
                    .map(|c| c.1 - c.0)
                    .sum();
                (offsets[b], old - cut)
            };
            if bv.get("buffer").and_then(Value::as_u64) != Some(0) {
                bv.insert("buffer".into(), Value::from(0u64));
            }
            if base != 0 {
                bv.insert("byteOffset".into(), Value::from((base + old) as u64));
            }
        }
        let root = self
            .json
            .as_object_mut()
            .ok_or_else(|| Error::Internal("root".into()))?;
        if out.is_empty() && self.buffers.is_empty() {
            return Ok(out);
        }
        let mut buffer = root
            .get("buffers")
            .and_then(|b| b.get(0))
            .and_then(Value::as_object)
            .cloned()
            .unwrap_or_default();
        match bin_uri {
            Some(uri) => {
                buffer.insert("uri".into(), Value::from(uri));
            }
            None => {
                buffer.shift_remove("uri");
            }
        }
        buffer.insert("byteLength".into(), Value::from(out.len() as u64));
        root.insert("buffers".into(), Value::Array(vec![Value::Object(buffer)]));
        Ok(out)
    }
}

/// Old index → new index after removing the elements whose `keep` is false.
pub(super) fn renumber(keep: &[bool]) -> Vec<Option<usize>> {
    let mut next = 0;
    keep.iter()
        .map(|&k| {
            k.then(|| {
                next += 1;
                next - 1
            })
        })
        .collect()
}

/// Renumbers the index `v[key]` by `map` (an index that maps to nothing or beyond is kept).
pub(super) fn remap_key(v: &mut Value, key: &str, map: &[Option<usize>]) {
    let Some(obj) = v.as_object_mut() else { return };
    let Some(i) = obj.get(key).and_then(Value::as_u64).map(|i| i as usize) else {
        return;
    };
    if let Some(Some(n)) = map.get(i) {
        if *n != i {
            obj.insert(key.into(), Value::from(*n as u64));
        }
    }
}

/// Renumbers every integer `key` member of every object in `v`.
pub(super) fn remap_all(v: &mut Value, key: &str, map: &[Option<usize>]) {
    match v {
        Value::Object(o) => {
            for (k, x) in o.iter_mut() {
                if k == key && x.is_u64() {
                    if let Some(Some(n)) = x.as_u64().and_then(|i| map.get(i as usize)) {
                        if x.as_u64() != Some(*n as u64) {
                            *x = Value::from(*n as u64);
                        }
                    }
                } else {
                    remap_all(x, key, map);
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(|x| remap_all(x, key, map)),
        _ => {}
    }
}

/// Counts every integer `key` member of every object in `v`.
pub(super) fn count_key(v: &Value, key: &str, counts: &mut HashMap<usize, usize>) {
    match v {
        Value::Object(o) => {
            for (k, x) in o {
                if k == key {
                    if let Some(i) = x.as_u64() {
                        *counts.entry(i as usize).or_default() += 1;
                    }
                } else {
                    count_key(x, key, counts);
                }
            }
        }
        Value::Array(a) => a.iter().for_each(|x| count_key(x, key, counts)),
        _ => {}
    }
}

/// MIME type of an image file name, for embedding.
fn mime_from_name(rel: &Path) -> Option<&'static str> {
    let ext = rel.extension()?.to_str()?.to_ascii_lowercase();
    Some(match ext.as_str() {
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "webp" => "image/webp",
        "ktx2" => "image/ktx2",
        "dds" => "image/vnd-ms.dds",
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renumbering() {
        assert_eq!(renumber(&[true, false, true]), [Some(0), None, Some(1)]);
        let mut v = serde_json::json!({"a": [{"bufferView": 2}, {"x": {"bufferView": 0}}], "bufferView": 1});
        remap_all(&mut v, "bufferView", &[Some(0), None, Some(1)]);
        assert_eq!(
            v,
            serde_json::json!({"a": [{"bufferView": 1}, {"x": {"bufferView": 0}}], "bufferView": 1})
        );
        let mut counts = HashMap::new();
        count_key(&v, "bufferView", &mut counts);
        assert_eq!((counts[&0], counts[&1]), (1, 2));
    }
}
