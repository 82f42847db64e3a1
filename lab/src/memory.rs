//! Peak resident memory of `shbake bake`, measured with `/usr/bin/time -v`.

use shbake::error::{Error, Result};
use std::fmt::Write as _;
use std::path::Path;

/// Peak resident memory of one `shbake bake` process, from `/usr/bin/time -v`.
#[derive(Debug, Clone)]
pub struct MemoryRow {
    pub mesh: String,
    pub triangles: usize,
    pub verts: usize,
    pub transfer: String,
    pub samples: usize,
    /// Maximum resident set size (bytes).
    pub peak_bytes: u64,
}

/// Runs `time -v EXE bake FILE --transfer KIND --samples K -o OUT` and parses "Maximum resident
/// set size (kbytes)".
pub fn peak_memory(
    time: &Path,
    exe: &Path,
    file: &Path,
    transfer: &str,
    samples: usize,
    out: &Path,
) -> Result<u64> {
    let o = std::process::Command::new(time)
        .arg("-v")
        .arg(exe)
        .arg("bake")
        .arg(file)
        .args([
            "--transfer",
            transfer,
            "--samples",
            &samples.to_string(),
            "-o",
        ])
        .arg(out)
        .output()
        .map_err(|e| Error::io(time, e))?;
    let _ = std::fs::remove_file(out);
    let err = String::from_utf8_lossy(&o.stderr);
    if !o.status.success() {
        let tail: String = err.lines().rev().take(5).collect::<Vec<_>>().join(" | ");
        return Err(Error::invalid(exe, format!("bake failed: {tail}")));
    }
    parse_max_rss(&err).ok_or_else(|| Error::invalid(time, "no \"Maximum resident set size\""))
}

/// The "Maximum resident set size (kbytes): N" line of GNU time's `-v` report, in bytes.
#[must_use]
pub fn parse_max_rss(report: &str) -> Option<u64> {
    report.lines().find_map(|l| {
        let (key, val) = l.trim().split_once(':')?;
        (key == "Maximum resident set size (kbytes)")
            .then(|| val.trim().parse::<u64>().ok())
            .flatten()
            .map(|kb| kb * 1024)
    })
}

/// A Markdown table of peak memory: per million triangles and vertices, both as peak ÷ size
/// and as the slope from the smallest mesh of the same transfer (which removes the fixed cost of
/// the process: code, thread stacks, the embedded default sky and its projection).
#[must_use]
pub fn memory_table(rows: &[MemoryRow]) -> String {
    let mut s = String::new();
    s.push_str(&crate::table::markdown_head(
        "| mesh | tris | verts | transfer | K | peak RSS MB | MB per M tris | MB per M verts | slope MB per M tris | slope MB per M verts |",
    ));
    for r in rows {
        let mb = |b: u64| b as f64 / (1 << 20) as f64;
        let per = |x: f64, n: usize| x / (n as f64 / 1e6).max(1e-9);
        let _ = write!(
            s,
            "| {} | {} | {} | {} | {} | {:.0} | {:.0} | {:.0} ",
            r.mesh,
            r.triangles,
            r.verts,
            r.transfer,
            r.samples,
            mb(r.peak_bytes),
            per(mb(r.peak_bytes), r.triangles),
            per(mb(r.peak_bytes), r.verts),
        );
        let first = rows
            .iter()
            .filter(|o| o.transfer == r.transfer)
            .min_by_key(|o| o.triangles);
        match first {
            Some(f) if f.triangles < r.triangles => {
                let d = mb(r.peak_bytes) - mb(f.peak_bytes);
                let _ = writeln!(
                    s,
                    "| {:.0} | {:.0} |",
                    per(d, r.triangles - f.triangles),
                    per(d, r.verts.saturating_sub(f.verts))
                );
            }
            _ => {
                let _ = writeln!(s, "| – | – |");
            }
        }
    }
    s
}
