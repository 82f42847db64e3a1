//! The report's plain-text table and JSON, and what they read off the records: the
//! convergence slope and the samples needed to reach an error.

use super::{Record, Report};
use crate::error::{Error, Result};
use serde::Serialize;
use std::path::Path;

/// Least-squares slope of ln(radiance RMS error) against ln(samples) over the records of
/// `strategy` (`None` with fewer than two usable points).
#[must_use]
pub fn fit_slope(records: &[Record], strategy: &str) -> Option<f64> {
    let pts: Vec<(f64, f64)> = records
        .iter()
        .filter(|r| r.strategy == strategy && r.radiance_rms > 0.0 && r.samples > 0)
        .map(|r| ((r.samples as f64).ln(), r.radiance_rms.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// Samples and time a strategy needs to reach a radiance RMS error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reach {
    pub samples: f64,
    pub seconds: f64,
    /// False when the smallest measured count already met the target (the values are that
    /// count's, an upper bound).
    pub interpolated: bool,
}

/// Where `strategy`'s radiance RMS error first falls to `target`, interpolated linearly in
/// log-log between the two measured counts around it (in both samples and seconds); `None`
/// when no measured count reaches it.
#[must_use]
pub fn samples_to_reach(records: &[Record], strategy: &str, target: f64) -> Option<Reach> {
    let mut rs: Vec<&Record> = records.iter().filter(|r| r.strategy == strategy).collect();
    rs.sort_by_key(|r| r.samples);
    let first = rs.first()?;
    if first.radiance_rms <= target {
        return Some(Reach {
            samples: first.samples as f64,
            seconds: first.seconds,
            interpolated: false,
        });
    }
    rs.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        (a.radiance_rms > target && b.radiance_rms <= target).then(|| {
            let t =
                (target.ln() - a.radiance_rms.ln()) / (b.radiance_rms.ln() - a.radiance_rms.ln());
            let lerp =
                |x: f64, y: f64| (x.max(1e-12).ln() * (1.0 - t) + y.max(1e-12).ln() * t).exp();
            Reach {
                samples: lerp(a.samples as f64, b.samples as f64),
                seconds: lerp(a.seconds, b.seconds),
                interpolated: true,
            }
        })
    })
}

/// Strategy names of `records`, in first-appearance order.
#[must_use]
pub fn strategies(records: &[Record]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in records {
        if !out.contains(&r.strategy) {
            out.push(r.strategy.clone());
        }
    }
    out
}

/// A plain-text table of the report (one row per record, then the reference, the band sweep
/// and the 1% radiance-error crossing of each strategy).
#[must_use]
pub fn table(report: &Report) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} under {}: {} vertices ({} measured), {} triangles, {} bands, {} threads",
        report.asset,
        report.environment,
        report.vertices,
        report.measured_vertices,
        report.triangles,
        report.bands,
        report.threads
    );
    let _ = writeln!(
        s,
        "{:<20} {:>7} {:>10} {:>12} {:>11} {:>12} {:>11}",
        "strategy", "samples", "seconds", "Mrays/s", "coeff RMS", "radiance RMS", "max vertex"
    );
    for r in &report.records {
        let mrays = if r.seconds > 0.0 {
            r.rays as f64 / r.seconds / 1e6
        } else {
            0.0
        };
        let _ = writeln!(
            s,
            "{:<20} {:>7} {:>10.4} {:>12.1} {:>11.3e} {:>12.3e} {:>11.3e}",
            r.strategy, r.samples, r.seconds, mrays, r.coeff_rms, r.radiance_rms, r.max_vertex
        );
    }
    let e = &report.reference.error;
    let _ = writeln!(
        s,
        "reference: {} at {} samples (mean of seeds {} and {}, {:.2} s); its estimated error: \
         coeff RMS {:.3e}, radiance RMS {:.3e}, max vertex {:.3e}",
        report.reference.strategy,
        report.reference.samples,
        report.reference.seeds[0],
        report.reference.seeds[1],
        report.reference.seconds,
        e.coeff_rms,
        e.radiance_rms,
        e.max_vertex
    );
    if let Some(min) = report
        .records
        .iter()
        .map(|r| r.radiance_rms)
        .min_by(f64::total_cmp)
    {
        let _ = writeln!(
            s,
            "smallest measured radiance RMS error {min:.3e} = {:.1} × the reference's",
            min / e.radiance_rms.max(f64::MIN_POSITIVE)
        );
    }
    if let Some(b) = &report.band_sweep {
        let _ = writeln!(
            s,
            "band count vs brute force ({} vertices, {}x{} map, {:.0} rays/vertex, SH noise floor {:.2e}):",
            b.vertices, b.env_width, b.env_height, b.brute_rays_per_vertex, b.noise_radiance_rms
        );
        if let Some(t) = &b.truth {
            let _ = writeln!(
                s,
                "  and vs the ground truth (full {}x{} map, {} directions per technique, {:.0} rays/vertex, {:.2} s; its noise {:.2e}):",
                t.env_width,
                t.env_height,
                t.samples,
                t.rays as f64 / b.vertices.max(1) as f64,
                t.seconds,
                t.noise
            );
        }
        if let Some(l) = &b.lights {
            let _ = write!(
                s,
                "  with lights: {} taken out ({} rays per vertex and light, {:.2} s)",
                l.lights.len(),
                l.samples,
                l.seconds
            );
            for x in &l.lights {
                let d = glam::DVec3::from_array(x.direction);
                let _ = write!(
                    s,
                    "; elevation {:.2}°, radius {:.2}°, {:.1}% of the power",
                    d.y.clamp(-1.0, 1.0).asin().to_degrees(),
                    x.angular_radius.to_degrees(),
                    100.0 * x.share
                );
            }
            if let Some(e) = l.light_rms {
                let _ = write!(
                    s,
                    "; the lights' E·t alone vs the truth of their excess {e:.3e} (of the whole)"
                );
            }
            let _ = writeln!(s);
        }
        for r in &b.records {
            let truth = r
                .truth_rms
                .map_or(String::new(), |t| format!(", vs truth {t:.3e}"));
            let lit = r
                .lit_truth_rms
                .map_or(String::new(), |t| format!(", with lights {t:.3e}"));
            let residual = r
                .residual_rms
                .map_or(String::new(), |t| format!(" (residual alone {t:.3e})"));
            let _ = writeln!(
                s,
                "  n = {:>2}: radiance RMS {:.3e}, max vertex {:.3e}{truth}{lit}{residual}",
                r.bands, r.radiance_rms, r.max_vertex
            );
        }
        if let Some(d) = &b.bake {
            let lit = d
                .lit_truth_rms
                .map_or(String::new(), |t| format!(", with lights {t:.3e}"));
            let _ = writeln!(
                s,
                "  the default bake ({} bands, {} × {}): vs truth {:.3e}{lit}",
                d.bands, d.samples, d.strategy, d.truth_rms
            );
        }
    }
    let _ = writeln!(
        s,
        "to reach 1% radiance RMS error (log-log interpolation between measured counts):"
    );
    for name in strategies(&report.records) {
        let slope = fit_slope(&report.records, &name).unwrap_or(f64::NAN);
        match samples_to_reach(&report.records, &name, 0.01) {
            Some(r) => {
                let _ = writeln!(
                    s,
                    "  {name:<20} {}{:>8.0} samples {:>9.3} s   (slope {slope:.2})",
                    if r.interpolated { " " } else { "≤" },
                    r.samples,
                    r.seconds
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "  {name:<20}  not reached              (slope {slope:.2})"
                );
            }
        }
    }
    s
}

/// Writes the report as pretty JSON to `path` (atomically).
///
/// # Errors
/// [`Error::Output`](crate::Error) when the file cannot be written.
pub fn write_json(report: &Report, path: &Path) -> Result<()> {
    let text = serde_json::to_string_pretty(report).map_err(|e| Error::Internal(e.to_string()))?;
    crate::fsutil::write_bytes_atomically(path, text.as_bytes())
}

/// Reads a report [`write_json`] wrote (to redraw its charts without measuring again).
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, [`Error::Invalid`] when it is not such a report.
pub fn read_json(path: &Path) -> Result<Report> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_slice(&bytes)
        .map_err(|e| Error::invalid(path, format!("not an accuracy report: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(strategy: &str, samples: usize, seconds: f64, err: f64) -> Record {
        Record {
            strategy: strategy.into(),
            sampler: String::new(),
            importance: String::new(),
            samples,
            seconds,
            repetitions: 1,
            rays: 0,
            clear_vertices: 0,
            coeff_rms: err,
            radiance_rms: err,
            max_vertex: err,
        }
    }

    #[test]
    fn slope_and_crossing_of_an_exact_power_law() {
        // err = 0.5·N^-0.5, time = 1e-3·N: 1% at N = 2500, t = 2.5 s.
        let rs: Vec<Record> = [16, 64, 256, 1024, 4096]
            .into_iter()
            .map(|n| rec("a", n, 1e-3 * n as f64, 0.5 / (n as f64).sqrt()))
            .collect();
        let slope = fit_slope(&rs, "a").unwrap_or(0.0);
        assert!((slope + 0.5).abs() < 1e-12, "{slope}");
        let r = samples_to_reach(&rs, "a", 0.01).expect("reached");
        assert!(r.interpolated);
        assert!((r.samples - 2500.0).abs() < 1e-6, "{r:?}");
        assert!((r.seconds - 2.5).abs() < 1e-9, "{r:?}");
        assert!(samples_to_reach(&rs, "a", 1e-4).is_none());
        let first = samples_to_reach(&rs, "a", 0.5).expect("first");
        assert!(!first.interpolated && first.samples == 16.0);
        assert!(fit_slope(&rs, "missing").is_none());
    }
}
