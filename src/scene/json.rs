//! Small checked accessors over the raw glTF JSON (`serde_json::Value`): every lookup either
//! yields a value of the expected JSON type or an [`Error::Invalid`] naming the file and the JSON
//! pointer of the offending member. Nothing here panics on any input.

use crate::error::{Error, Result};
use serde_json::Value;
use std::path::Path;

/// A JSON object under inspection, with the file and the JSON pointer it lives at (for errors).
#[derive(Clone, Copy)]
pub struct Obj<'a> {
    pub path: &'a Path,
    pub pointer: &'a str,
    pub value: &'a Value,
}

impl<'a> Obj<'a> {
    /// Wraps `value`, which must be a JSON object.
    pub fn new(path: &'a Path, pointer: &'a str, value: &'a Value) -> Result<Self> {
        if value.is_object() {
            Ok(Obj {
                path,
                pointer,
                value,
            })
        } else {
            Err(Error::invalid_at(path, pointer, "must be a JSON object"))
        }
    }

    /// Error at `self.pointer`.
    pub fn err(&self, message: impl Into<String>) -> Error {
        Error::invalid_at(self.path, pointer_or_root(self.pointer), message)
    }

    /// Error at `self.pointer/key`.
    pub fn err_key(&self, key: &str, message: impl Into<String>) -> Error {
        Error::invalid_at(self.path, format!("{}/{key}", self.pointer), message)
    }

    /// The member `key`, if present (JSON `null` counts as absent).
    pub fn get(&self, key: &str) -> Option<&'a Value> {
        self.value.get(key).filter(|v| !v.is_null())
    }

    /// Optional non-negative integer member.
    pub fn opt_usize(&self, key: &str) -> Result<Option<usize>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => v
                .as_u64()
                .and_then(|n| usize::try_from(n).ok())
                .map(Some)
                .ok_or_else(|| self.err_key(key, "must be a non-negative integer")),
        }
    }

    /// Required non-negative integer member.
    pub fn req_usize(&self, key: &str) -> Result<usize> {
        self.opt_usize(key)?
            .ok_or_else(|| self.err(format!("missing required member \"{key}\"")))
    }

    /// Optional boolean member.
    pub fn opt_bool(&self, key: &str) -> Result<Option<bool>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => v
                .as_bool()
                .map(Some)
                .ok_or_else(|| self.err_key(key, "must be a boolean")),
        }
    }

    /// Optional string member.
    pub fn opt_str(&self, key: &str) -> Result<Option<&'a str>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => v
                .as_str()
                .map(Some)
                .ok_or_else(|| self.err_key(key, "must be a string")),
        }
    }

    /// Optional array member.
    pub fn opt_array(&self, key: &str) -> Result<Option<&'a Vec<Value>>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => v
                .as_array()
                .map(Some)
                .ok_or_else(|| self.err_key(key, "must be an array")),
        }
    }

    /// Optional array of exactly `n` finite numbers.
    pub fn opt_numbers(&self, key: &str, n: usize) -> Result<Option<Vec<f64>>> {
        let Some(arr) = self.opt_array(key)? else {
            return Ok(None);
        };
        if arr.len() != n {
            return Err(self.err_key(key, format!("must have {n} numbers, has {}", arr.len())));
        }
        let mut out = Vec::with_capacity(n);
        for (i, v) in arr.iter().enumerate() {
            match v.as_f64() {
                Some(x) if x.is_finite() => out.push(x),
                _ => {
                    return Err(Error::invalid_at(
                        self.path,
                        format!("{}/{key}/{i}", self.pointer),
                        "must be a finite number",
                    ))
                }
            }
        }
        Ok(Some(out))
    }

    /// Optional object member, with its pointer.
    pub fn opt_obj(&self, key: &str) -> Result<Option<(String, &'a Value)>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) if v.is_object() => Ok(Some((format!("{}/{key}", self.pointer), v))),
            Some(_) => Err(self.err_key(key, "must be a JSON object")),
        }
    }
}

/// `""` is the JSON pointer of the document root; show it as `/` in messages.
fn pointer_or_root(p: &str) -> &str {
    if p.is_empty() {
        "/"
    } else {
        p
    }
}

/// `root[key][index]` as an object, with its pointer `/key/index`; a missing array or an index past
/// its end is an error at `referrer` (the member that referenced it).
pub fn element<'a>(
    path: &Path,
    root: &'a Value,
    key: &str,
    index: usize,
    referrer: &str,
) -> Result<(String, &'a Value)> {
    let arr = match root.get(key) {
        None | Some(Value::Null) => &[][..],
        Some(Value::Array(a)) => a.as_slice(),
        Some(_) => {
            return Err(Error::invalid_at(
                path,
                format!("/{key}"),
                "must be an array",
            ))
        }
    };
    match arr.get(index) {
        Some(v) if v.is_object() => Ok((format!("/{key}/{index}"), v)),
        Some(_) => Err(Error::invalid_at(
            path,
            format!("/{key}/{index}"),
            "must be a JSON object",
        )),
        None => Err(Error::invalid_at(
            path,
            pointer_or_root(referrer),
            format!(
                "references {key}[{index}], but the asset has {} {key}",
                arr.len()
            ),
        )),
    }
}

/// Length of the top-level array `key` (0 when absent).
pub fn array_len(root: &Value, key: &str) -> usize {
    root.get(key).and_then(Value::as_array).map_or(0, Vec::len)
}
