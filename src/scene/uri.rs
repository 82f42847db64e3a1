//! glTF URIs (glTF 2.0 §2.8 "URIs", RFC 3986), resolved the same way by import and export:
//! a `data:` URI, a reference that is not a local relative file (a scheme, or an absolute
//! path), or a relative path, which is percent-decoded, stripped of query and fragment and
//! normalised. Whether a file may be read is decided by one rule, [`locate`] (`..` is followed;
//! a root folder, when given, confines every read).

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

/// The rule for a relative path `rel` of `uri` (from [`classify`]): it must name a file, and
/// only `..` (at the front, where [`classify`] leaves it) and plain names may remain. Whether
/// the file may be read is decided by [`locate`].
pub fn file_path(uri: &str, rel: PathBuf) -> Result<PathBuf, String> {
    if rel.as_os_str().is_empty() || rel.components().next_back() == Some(Component::ParentDir) {
        return Err(format!("URI {uri:?} names no file"));
    }
    // Belt and braces: only `..` and plain components may remain.
    if rel
        .components()
        .all(|c| matches!(c, Component::Normal(_) | Component::ParentDir))
    {
        Ok(rel)
    } else {
        Err(format!("URI {uri:?} is not a plain relative path"))
    }
}

/// The file a URI names relative to the asset's folder, per [`classify`] and [`file_path`]
/// (`..` may lead out of the folder): data URIs, schemes and absolute paths are refused.
pub fn resolve_relative(uri: &str) -> Result<PathBuf, String> {
    match classify(uri)? {
        Target::Relative(rel) => file_path(uri, rel),
        Target::Elsewhere(m) => Err(m),
        Target::Data(_) => Err(format!(
            "URI {uri:?} has a scheme (only data: URIs and relative paths are supported)"
        )),
    }
}

/// The file that the relative URI `uri` of the asset at `path` names (`ptr` names the referring
/// object in errors), after [`resolve_relative`]. With `root`, the file's canonical path (every
/// `..`, percent-escape and symbolic link resolved) must lie inside `root`'s: the rule for
/// untrusted input. Without it, any relative reference is followed, `..` included. The file
/// must exist.
pub fn locate(path: &Path, root: Option<&Path>, ptr: &str, uri: &str) -> crate::Result<PathBuf> {
    let at = |m: String| crate::Error::invalid_at(path, format!("{ptr}/uri"), m);
    let rel = resolve_relative(uri).map_err(at)?;
    let file = folder(path).join(&rel);
    let canon = |f: &Path| {
        std::fs::canonicalize(f).map_err(|e| at(format!("cannot read {}: {e}", f.display())))
    };
    let canon_file = canon(&file)?;
    if let Some(root) = root {
        let canon_root = canon(root)?;
        if !canon_file.starts_with(&canon_root) {
            return Err(at(format!(
                "URI {uri:?} resolves to {}, outside the root folder {} (--root)",
                canon_file.display(),
                canon_root.display()
            )));
        }
    }
    Ok(canon_file)
}

/// Bytes of a buffer or image URI of the asset at `path` (`ptr` names the referring object in
/// errors): a `data:` URI, or a relative reference read by the rule of [`locate`]. Absolute
/// paths and other schemes are refused.
pub fn read(path: &Path, root: Option<&Path>, ptr: &str, uri: &str) -> crate::Result<Vec<u8>> {
    let at = |m: String| crate::Error::invalid_at(path, format!("{ptr}/uri"), m);
    if let Target::Data(rest) = classify(uri).map_err(at)? {
        return Data::parse(rest).and_then(|d| d.decode()).map_err(at);
    }
    let file = locate(path, root, ptr, uri)?;
    std::fs::read(&file).map_err(|e| at(format!("cannot read {}: {e}", file.display())))
}

/// The folder relative URIs of the asset at `path` start from (`.` for a bare file name).
pub fn folder(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The relative path from folder `from` to `file`, both canonical (absolute, no `..`); `None`
/// when they share no prefix (another drive).
pub fn relative_path(from: &Path, file: &Path) -> Option<PathBuf> {
    let (a, b): (Vec<_>, Vec<_>) = (from.components().collect(), file.components().collect());
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    if common == 0 {
        return None;
    }
    let mut out = PathBuf::new();
    for _ in common..a.len() {
        out.push("..");
    }
    for c in &b[common..] {
        out.push(c);
    }
    Some(out)
}

/// A relative path as a URI: each segment percent-encoded by [`encode`], joined by `/`.
pub fn encode_path(rel: &Path) -> String {
    rel.components()
        .map(|c| match c {
            Component::ParentDir => "..".to_string(),
            c => encode(&c.as_os_str().to_string_lossy()),
        })
        .collect::<Vec<_>>()
        .join("/")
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
        // `..` may leave the folder; `--root` is checked on the canonical path by `locate`.
        for (up, want) in [
            ("../a.bin", "../a.bin"),
            ("x/../../a.bin", "../a.bin"),
            ("%2e%2e/a.bin", "../a.bin"),
            ("..%2fa.bin", "../a.bin"),
            ("..\\a.bin", "../a.bin"),
            ("../../t/w.png?v=1", "../../t/w.png"),
        ] {
            assert_eq!(resolve_relative(up).unwrap(), PathBuf::from(want), "{up}");
        }
        for bad in [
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
        assert!(file_path("x/..", PathBuf::from("..")).is_err());
        assert!(file_path("..", PathBuf::from("..")).is_err());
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
        assert_eq!(encode_path(Path::new("../a b/c.png")), "../a%20b/c.png");
    }

    #[test]
    fn relative_paths() {
        let rel = |a: &str, b: &str| relative_path(Path::new(a), Path::new(b));
        assert_eq!(rel("/a/b", "/a/c/x.png"), Some(PathBuf::from("../c/x.png")));
        assert_eq!(rel("/a", "/a/x.png"), Some(PathBuf::from("x.png")));
        assert_eq!(
            rel("/a/b/c", "/x.png"),
            Some(PathBuf::from("../../../x.png"))
        );
    }
}
