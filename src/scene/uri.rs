//! glTF URIs (glTF 2.0 §2.8 "URIs", RFC 3986), resolved the same way by import and export:
//! a `data:` URI, a reference that is not a local relative file (a scheme, or an absolute
//! path), or a relative path, which is percent-decoded, stripped of query and fragment and
//! normalised. Whether a relative path may be used is decided by one rule, [`inside`].

use std::path::{Component, Path, PathBuf};

/// What a URI refers to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target<'a> {
    /// A `data:` URI: the text after `data:`.
    Data(&'a str),
    /// Not a local relative file: a URI with a scheme (`http:`, `file:`, a drive letter `C:`)
    /// or an absolute path. The message says which.
    Elsewhere(String),
    /// A relative path, normalised: empty and `.` segments dropped, `name/..` removed. `..`
    /// segments that climb above the base folder are kept at the front.
    Relative(PathBuf),
}

/// Classifies `uri`. Errors: an empty URI, a malformed percent-escape, a path that is not
/// UTF-8 once decoded, a NUL byte.
pub fn classify(uri: &str) -> Result<Target<'_>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        return Ok(Target::Data(rest));
    }
    if uri.is_empty() {
        return Err("empty URI".into());
    }
    // A scheme is `ALPHA *( ALPHA / DIGIT / "+" / "-" / "." ) ":"` before any '/', '?' or '#'.
    if let Some(colon) = uri.find(':') {
        if !uri[..colon].contains(['/', '?', '#']) {
            return Ok(Target::Elsewhere(format!(
                "URI {uri:?} has a scheme (only data: URIs and relative paths are supported)"
            )));
        }
    }
    // Query and fragment are not part of the path.
    let path_part = uri.split(['?', '#']).next().unwrap_or("");
    let decoded =
        percent_decode(path_part).ok_or_else(|| format!("invalid percent-encoding in {uri:?}"))?;
    let decoded =
        String::from_utf8(decoded).map_err(|_| format!("URI {uri:?} is not UTF-8 once decoded"))?;
    if decoded.contains('\0') {
        return Err(format!("URI {uri:?} contains a NUL byte"));
    }
    if decoded.starts_with(['/', '\\']) || decoded.contains(':') {
        return Ok(Target::Elsewhere(format!(
            "URI {uri:?} is an absolute path"
        )));
    }
    let mut parts: Vec<&str> = Vec::new();
    for seg in decoded.split(['/', '\\']) {
        match seg {
            "" | "." => {}
            ".." if parts.last().is_some_and(|p| *p != "..") => {
                parts.pop();
            }
            s => parts.push(s),
        }
    }
    Ok(Target::Relative(parts.iter().collect()))
}

/// The rule for a relative path `rel` of `uri` (from [`classify`]): it must name a file inside
/// the asset's folder (no `..` above it).
pub fn inside(uri: &str, rel: PathBuf) -> Result<PathBuf, String> {
    if rel.components().next() == Some(Component::ParentDir) {
        return Err(format!("URI {uri:?} escapes the asset's folder"));
    }
    if rel.as_os_str().is_empty() {
        return Err(format!("URI {uri:?} names no file"));
    }
    // Belt and braces: only plain components may remain.
    if rel.components().all(|c| matches!(c, Component::Normal(_))) {
        Ok(rel)
    } else {
        Err(format!("URI {uri:?} is not a plain relative path"))
    }
}

/// The file a URI names relative to the asset's folder, per [`classify`] and [`inside`]:
/// data URIs, schemes, absolute paths and escapes are refused.
pub fn resolve_relative(uri: &str) -> Result<PathBuf, String> {
    match classify(uri)? {
        Target::Relative(rel) => inside(uri, rel),
        Target::Elsewhere(m) => Err(m),
        Target::Data(_) => Err(format!(
            "URI {uri:?} has a scheme (only data: URIs and relative paths are supported)"
        )),
    }
}

/// Bytes of a buffer or image URI of the asset at `path` (`ptr` names the referring object in
/// errors): a `data:` URI, or a relative reference to a file inside the asset's folder
/// ([`resolve_relative`]; symbolic links are followed and must stay inside too). Absolute
/// paths, other schemes and `..` escapes are refused.
pub fn read(path: &Path, ptr: &str, uri: &str) -> crate::Result<Vec<u8>> {
    let at = |m: String| crate::Error::invalid_at(path, format!("{ptr}/uri"), m);
    if let Target::Data(rest) = classify(uri).map_err(at)? {
        return Data::parse(rest).and_then(|d| d.decode()).map_err(at);
    }
    let rel = resolve_relative(uri).map_err(at)?;
    let base = path.parent().unwrap_or(Path::new(""));
    let file = base.join(&rel);
    // Symbolic links could still lead outside the folder: compare canonical paths.
    let cannot = |f: &Path, e: std::io::Error| at(format!("cannot read {}: {e}", f.display()));
    let canon_base = std::fs::canonicalize(if base.as_os_str().is_empty() {
        Path::new(".")
    } else {
        base
    })
    .map_err(|e| cannot(base, e))?;
    let canon_file = std::fs::canonicalize(&file).map_err(|e| cannot(&file, e))?;
    if !canon_file.starts_with(&canon_base) {
        return Err(at(format!(
            "URI {uri:?} resolves outside the asset's folder (through a symbolic link)"
        )));
    }
    std::fs::read(&canon_file).map_err(|e| cannot(&file, e))
}

/// A `data:` URI split into its parts (RFC 2397): `data:[<mime>][;…][;base64],<payload>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Data<'a> {
    /// The media type, empty when absent.
    pub mime: &'a str,
    pub base64: bool,
    pub payload: &'a str,
}

impl<'a> Data<'a> {
    /// Splits the text after `data:` ([`Target::Data`]).
    pub fn parse(rest: &'a str) -> Result<Self, String> {
        let (header, payload) = rest
            .split_once(',')
            .ok_or_else(|| "data URI without a ',' separator".to_string())?;
        Ok(Data {
            mime: header.split(';').next().unwrap_or(""),
            base64: header.ends_with(";base64"),
            payload,
        })
    }

    /// The bytes: base64 (whitespace ignored) or percent-decoded.
    pub fn decode(&self) -> Result<Vec<u8>, String> {
        use base64::Engine as _;
        if self.base64 {
            let cleaned: String = self
                .payload
                .chars()
                .filter(|c| !c.is_whitespace())
                .collect();
            base64::engine::general_purpose::STANDARD
                .decode(cleaned.as_bytes())
                .map_err(|e| format!("invalid base64 in data URI: {e}"))
        } else {
            percent_decode(self.payload)
                .ok_or_else(|| "invalid percent-encoding in data URI".into())
        }
    }
}

/// RFC 3986 percent-decoding; `None` on a malformed escape.
pub fn percent_decode(s: &str) -> Option<Vec<u8>> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b.get(i + 1..i + 3)?;
            let hex = std::str::from_utf8(hex).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    Some(out)
}

/// Percent-encodes a file name for a relative URI (RFC 3986 unreserved characters kept).
pub fn encode(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'.' | b'_' | b'~') {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_uris() {
        assert_eq!(resolve_relative("a.bin").unwrap(), PathBuf::from("a.bin"));
        assert_eq!(
            resolve_relative("sub/../b%20c.bin").unwrap(),
            PathBuf::from("b c.bin")
        );
        assert_eq!(
            resolve_relative("./x/y.bin").unwrap(),
            ["x", "y.bin"].iter().collect::<PathBuf>()
        );
        assert_eq!(
            resolve_relative("a%20b/c.png?v=2#top").unwrap(),
            ["a b", "c.png"].iter().collect::<PathBuf>()
        );
        for bad in [
            "../a.bin",
            "../../etc/passwd",
            "x/../../a.bin",
            "%2e%2e/a.bin",
            "..%2fa.bin",
            "..\\a.bin",
            "/etc/passwd",
            "%2Fetc/passwd",
            "C:/x.bin",
            "file:///etc/passwd",
            "http://example.com/a.bin",
            "data:application/octet-stream;base64,AAAA",
            "a%00.bin",
            "a%zz.bin",
            "bad%2",
            "",
            ".",
        ] {
            assert!(resolve_relative(bad).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn classification() {
        assert_eq!(
            classify("data:image/png;base64,AAAA").unwrap(),
            Target::Data("image/png;base64,AAAA")
        );
        for elsewhere in [
            "https://x/y.png",
            "/etc/passwd",
            "\\x.png",
            "C:/x.png",
            "%2Fx",
        ] {
            assert!(
                matches!(classify(elsewhere), Ok(Target::Elsewhere(_))),
                "{elsewhere}"
            );
        }
        assert_eq!(
            classify("../x/./y/../z.png").unwrap(),
            Target::Relative(["..", "x", "z.png"].iter().collect())
        );
        assert!(inside("../z.png", PathBuf::from("../z.png")).is_err());
        assert!(classify("bad%2").is_err());
    }

    #[test]
    fn data_uris() {
        let d = Data::parse("image/png;base64,AQID\nBA==").unwrap();
        assert_eq!((d.mime, d.base64), ("image/png", true));
        assert_eq!(d.decode().unwrap(), [1, 2, 3, 4]);
        let d = Data::parse(",a%41").unwrap();
        assert_eq!((d.mime, d.base64), ("", false));
        assert_eq!(d.decode().unwrap(), b"aA");
        assert!(Data::parse("image/png;base64").is_err());
    }

    #[test]
    fn percent() {
        assert_eq!(percent_decode("a%41%2f").unwrap(), b"aA/");
        assert!(percent_decode("%4").is_none());
        assert_eq!(encode("my out.bin"), "my%20out.bin");
    }
}
