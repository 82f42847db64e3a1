//! Charts of an accuracy [`Report`](crate::accuracy::Report) and of the benchmark's scaling
//! sweeps, drawn with `plotters` into PNG (bitmap backend, encoded with the `png` crate) and SVG:
//!
//! * `error_time`: radiance RMS error against bake time, log-log, one line per strategy;
//! * `error_samples`: the same against rays per vertex, with the Monte Carlo slope N^-1/2 and
//!   the QMC slope N^-1 drawn for reference (Owen-scrambled nets reach N^-3/4 on smooth
//!   integrands, visibility edges pull every method toward N^-1/2… N^-3/4);
//! * `error_bands`: SH truncation error against band count n (vs the brute-force reference,
//!   and vs the ground truth when the report has it, with and without the map's lights taken
//!   out of SH), with the Monte Carlo noise floors of the SH side and of the truth;
//! * `scaling` ([`write_scaling_chart`], from the benchmark's sweeps): whole-bake time against
//!   vertices × samples, log-log, with a slope-1 line.
//!
//! Text uses DejaVu Sans embedded by the `dejavu` crate (licence: Bitstream Vera / public
//! domain, see that crate), registered with plotters' `ab_glyph` backend: no system font
//! lookup.

use crate::accuracy::{strategies, Report};
use crate::error::{Error, Result};
use plotters::coord::combinators::WithKeyPoints;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Pixel size of every chart.
pub const SIZE: (u32, u32) = (900, 600);

/// One colour per point set (by position in the report's strategy order).
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Registers the embedded font as plotters' "sans-serif" (once per process).
fn register_font() -> Result<()> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(Error::Internal(
            "the embedded chart font did not load".into(),
        ))
    }
}

/// Which chart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    ErrorTime,
    ErrorSamples,
    ErrorBands,
}

impl Kind {
    /// Every chart, in a fixed order.
    pub const ALL: [Kind; 3] = [Kind::ErrorTime, Kind::ErrorSamples, Kind::ErrorBands];

    /// File stem of the chart.
    #[must_use]
    pub fn stem(self) -> &'static str {
        match self {
            Kind::ErrorTime => "error_time",
            Kind::ErrorSamples => "error_samples",
            Kind::ErrorBands => "error_bands",
        }
    }
}

/// Writes every chart of `report` that has data as `DIR/PREFIX<stem>.png` and `.svg`
/// (the band chart only when the report has a band sweep); returns the paths written.
///
/// # Errors
/// [`Error::Output`] when a file cannot be written.
pub fn write_charts(report: &Report, dir: &Path, prefix: &str) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for kind in Kind::ALL {
        if kind == Kind::ErrorBands && report.band_sweep.is_none() {
            continue;
        }
        let png = dir.join(format!("{prefix}{}.png", kind.stem()));
        crate::fsutil::write_bytes_atomically(&png, &png_bytes(report, kind)?)?;
        let svg = dir.join(format!("{prefix}{}.svg", kind.stem()));
        crate::fsutil::write_bytes_atomically(&svg, svg_string(report, kind)?.as_bytes())?;
        written.push(png);
        written.push(svg);
    }
    Ok(written)
}

/// The chart as a PNG file's bytes (RGB, 8 bits).
///
/// # Errors
/// When drawing or encoding fails.
pub fn png_bytes(report: &Report, kind: Kind) -> Result<Vec<u8>> {
    png_with(|root| draw(root, report, kind))
}

/// The chart as an SVG document.
///
/// # Errors
/// When drawing fails.
pub fn svg_string(report: &Report, kind: Kind) -> Result<String> {
    svg_with(|root| draw(root, report, kind))
}

/// Writes the scaling chart of `sweeps` as `DIR/scaling.png` and `.svg`:
/// whole-bake wall time against vertices × samples, log-log, one line per sweep (samples on one
/// mesh, vertices across meshes at one K) and thread count, with a line of slope 1 (time
/// proportional to the work) for reference. Returns the paths written.
///
/// # Errors
/// [`Error::Output`] when a file cannot be written; [`Error::Internal`] when drawing fails.
pub fn write_scaling_chart(sweeps: &[Sweep], dir: &Path) -> Result<Vec<PathBuf>> {
    let png = dir.join("scaling.png");
    crate::fsutil::write_bytes_atomically(&png, &png_with(|root| draw_scaling(root, sweeps))?)?;
    let svg = dir.join("scaling.svg");
    crate::fsutil::write_bytes_atomically(
        &svg,
        svg_with(|root| draw_scaling(root, sweeps))?.as_bytes(),
    )?;
    Ok(vec![png, svg])
}

/// Draws with `draw` into an RGB bitmap of [`SIZE`] and encodes it as PNG.
fn png_with(
    draw: impl for<'b> Fn(&DrawingArea<BitMapBackend<'b>, Shift>) -> Result<()>,
) -> Result<Vec<u8>> {
    register_font()?;
    let (w, h) = SIZE;
    let mut rgb = vec![0_u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        draw(&root)?;
        root.present().map_err(|e| draw_error(&e))?;
    }
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc
        .write_header()
        .map_err(|e| Error::Internal(format!("png: {e}")))?;
    writer
        .write_image_data(&rgb)
        .map_err(|e| Error::Internal(format!("png: {e}")))?;
    writer
        .finish()
        .map_err(|e| Error::Internal(format!("png: {e}")))?;
    Ok(out)
}

/// Draws with `draw` into an SVG document of [`SIZE`].
fn svg_with(
    draw: impl for<'b> Fn(&DrawingArea<SVGBackend<'b>, Shift>) -> Result<()>,
) -> Result<String> {
    register_font()?;
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, SIZE).into_drawing_area();
        draw(&root)?;
        root.present().map_err(|e| draw_error(&e))?;
    }
    Ok(s)
}

/// One line of the scaling chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub label: String,
    pub threads: usize,
    /// True for the vertex sweep (drawn dashed), false for the samples sweep.
    pub across_meshes: bool,
    /// (vertices × K, seconds), by increasing work.
    pub points: Vec<(f64, f64)>,
}

/// Most labels per axis. plotters' own log key points include every integer multiple of a
/// power of ten in a narrow range (0.6, 0.7, 0.8, 0.9), and their labels run together; the
/// charts choose theirs with [`log_ticks`].
const AXIS_LABELS: usize = 6;

/// m·10^e for every e whose value lies in [lo, hi], m from `mantissas`, increasing.
fn decade_points(lo: f64, hi: f64, mantissas: &[u32]) -> Vec<f64> {
    let (e0, e1) = (lo.log10().floor() as i32 - 1, hi.log10().ceil() as i32 + 1);
    (e0..=e1)
        .flat_map(|e| mantissas.iter().map(move |&m| format!("{m}e{e}")))
        .filter_map(|s| s.parse::<f64>().ok())
        .filter(|&v| v >= lo && v <= hi)
        .collect()
}

/// Log-axis ticks over [lo, hi]: the densest of 1…9, 1-2-5 and 1 × 10^e with at most
/// [`AXIS_LABELS`] ticks, or every k-th power of ten over many decades.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    for mantissas in [&[1, 2, 3, 4, 5, 6, 7, 8, 9][..], &[1, 2, 5], &[1]] {
        let t = decade_points(lo, hi, mantissas);
        if t.len() <= AXIS_LABELS {
            return t;
        }
    }
    let t = decade_points(lo, hi, &[1]);
    let step = t.len().div_ceil(AXIS_LABELS);
    t.into_iter().step_by(step).collect()
}

/// A log axis over [lo, hi] with [`log_ticks`] labels and a light line at every 1…9 × 10^e.
fn log_axis(lo: f64, hi: f64) -> WithKeyPoints<LogCoord<f64>> {
    (lo..hi)
        .log_scale()
        .with_key_points(log_ticks(lo, hi))
        .with_light_points(decade_points(lo, hi, &[1, 2, 3, 4, 5, 6, 7, 8, 9]))
}

/// A tick label with at most three significant digits and no trailing zeros ("0.7", "0.02",
/// "1250"), in exponent form outside 10^-3…10^5 ("2e-4", "1.5e6").
fn tick_label(x: f64) -> String {
    if !(x.is_finite() && x > 0.0) {
        return String::new();
    }
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    let e = x.log10().floor() as i32;
    if (-3..=4).contains(&e) {
        trim(format!("{x:.*}", (2 - e).max(0) as usize))
    } else {
        let m = trim(format!("{:.2}", x / 10_f64.powi(e)));
        format!("{m}e{e}")
    }
}

fn draw_scaling<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, sweeps: &[Sweep]) -> Result<()> {
    root.fill(&WHITE).map_err(|e| draw_error(&e))?;
    let all = || sweeps.iter().flat_map(|s| s.points.iter().copied());
    let (x0, x1) = log_bounds(all().map(|p| p.0));
    let (y0, y1) = log_bounds(all().map(|p| p.1));
    let mut chart = log_log(
        root,
        "Whole shadowed bake: wall time vs vertices × samples",
        (x0, x1),
        (y0, y1),
    )?;
    chart
        .configure_mesh()
        .x_desc("vertices × samples per vertex (rays)")
        .y_desc("bake wall time, s (median)")
        .x_label_formatter(&|x| tick_label(*x))
        .y_label_formatter(&|y| tick_label(*y))
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| draw_error(&e))?;
    let mut threads: Vec<usize> = sweeps.iter().map(|s| s.threads).collect();
    threads.dedup();
    for sw in sweeps {
        let (label, t, dashed, pts) = (&sw.label, &sw.threads, &sw.across_meshes, &sw.points);
        let colour = PALETTE[threads.iter().position(|x| x == t).unwrap_or(0) % PALETTE.len()];
        line(&mut chart, pts, colour, *dashed, label)?;
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 4, colour.filled())))
            .map_err(|e| draw_error(&e))?;
    }
    // Slope 1 through the smallest single-thread point: time proportional to the work.
    if let Some(&(px, py)) = sweeps
        .iter()
        .filter(|s| s.threads == threads.first().copied().unwrap_or(1))
        .flat_map(|s| s.points.iter())
        .min_by(|a, b| a.0.total_cmp(&b.0))
    {
        let style = RGBColor(90, 90, 90).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(px, py), (x1, py * x1 / px)],
                3,
                4,
                style,
            ))
            .map_err(|e| draw_error(&e))?
            .label("slope 1: time ∝ vertices × samples")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

/// The coordinates of a log-log chart.
type LogLog = Cartesian2d<WithKeyPoints<LogCoord<f64>>, WithKeyPoints<LogCoord<f64>>>;

/// A log-log chart over `x` × `y` with the caption and margins every chart uses.
fn log_log<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Result<ChartContext<'a, DB, LogLog>> {
    ChartBuilder::on(root)
        .caption(title, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(log_axis(x0, x1), log_axis(y0, y1))
        .map_err(|e| draw_error(&e))
}

/// A 2-px line through `pts` (dashed or solid) with its legend entry `label`.
fn line<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, LogLog>,
    pts: &[(f64, f64)],
    colour: RGBColor,
    dashed: bool,
    label: &str,
) -> Result<()> {
    let style = colour.stroke_width(2);
    let series = if dashed {
        chart.draw_series(DashedLineSeries::new(pts.to_vec(), 8, 5, style))
    } else {
        chart.draw_series(LineSeries::new(pts.to_vec(), style))
    };
    series
        .map_err(|e| draw_error(&e))?
        .label(label)
        .legend(move |(x, y)| {
            let gap = if dashed { 6 } else { 0 };
            EmptyElement::at((x, y))
                + PathElement::new(vec![(0, 0), (8, 0)], style)
                + PathElement::new(vec![(8 + gap, 0), (22, 0)], style)
        });
    Ok(())
}

/// The series legend every chart draws, at `position`.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<()> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()
        .map_err(|e| draw_error(&e))
}

fn draw_error(e: &impl std::fmt::Display) -> Error {
    Error::Internal(format!("chart: {e}"))
}

/// Log-axis bounds around the positive finite values of `v` (a decade when there are none).
fn log_bounds(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite() && *x > 0.0)
        .fold((f64::INFINITY, 0.0_f64), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
    if lo.is_finite() && hi > 0.0 {
        (lo / 1.5, hi * 1.5)
    } else {
        (0.1, 1.0)
    }
}

/// (colour, dashed) of strategy `name`: colour by point set, dashed for non-cosine importance.
fn style_of(report: &Report, name: &str) -> (RGBColor, bool) {
    let mut samplers: Vec<&str> = Vec::new();
    for r in &report.records {
        if !samplers.contains(&r.sampler.as_str()) {
            samplers.push(&r.sampler);
        }
    }
    let rec = report.records.iter().find(|r| r.strategy == name);
    let sampler = rec.map_or("", |r| r.sampler.as_str());
    let k = samplers.iter().position(|s| *s == sampler).unwrap_or(0);
    let dashed = rec.is_some_and(|r| r.importance != "cosine");
    (PALETTE[k % PALETTE.len()], dashed)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    report: &Report,
    kind: Kind,
) -> Result<()> {
    root.fill(&WHITE).map_err(|e| draw_error(&e))?;
    match kind {
        Kind::ErrorTime | Kind::ErrorSamples => draw_sweep(root, report, kind),
        Kind::ErrorBands => draw_bands(root, report),
    }
}

fn draw_sweep<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    report: &Report,
    kind: Kind,
) -> Result<()> {
    let x_of = |r: &crate::accuracy::Record| match kind {
        Kind::ErrorTime => r.seconds,
        _ => r.samples as f64,
    };
    let ref_err = report.reference.error.radiance_rms;
    let (x0, x1) = log_bounds(report.records.iter().map(x_of));
    let (y0, y1) = log_bounds(
        report
            .records
            .iter()
            .map(|r| r.radiance_rms)
            .chain(std::iter::once(ref_err)),
    );
    let title = match kind {
        Kind::ErrorTime => format!("{}: radiance RMS error vs bake time", report.asset),
        _ => format!("{}: radiance RMS error vs rays per vertex", report.asset),
    };
    let x_desc = match kind {
        Kind::ErrorTime => format!(
            "wall time of the bake, s ({} vertices, {} threads)",
            report.measured_vertices, report.threads
        ),
        _ => "rays per vertex N".to_string(),
    };
    let mut chart = log_log(root, &title, (x0, x1), (y0, y1))?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(format!(
            "radiance RMS error / RMS radiance ({} bands)",
            report.bands
        ))
        .y_label_formatter(&|y| tick_label(*y))
        .x_label_formatter(&|x| tick_label(*x))
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| draw_error(&e))?;

    for name in strategies(&report.records) {
        let (colour, dashed) = style_of(report, &name);
        let mut pts: Vec<(f64, f64)> = report
            .records
            .iter()
            .filter(|r| r.strategy == name && r.radiance_rms > 0.0)
            .map(|r| (x_of(r), r.radiance_rms))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        line(&mut chart, &pts, colour, dashed, &name)?;
        if dashed {
            chart
                .draw_series(
                    pts.iter()
                        .map(|&p| TriangleMarker::new(p, 5, colour.stroke_width(1))),
                )
                .map_err(|e| draw_error(&e))?;
        } else {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                .map_err(|e| draw_error(&e))?;
        }
    }

    let grey = RGBColor(90, 90, 90);
    if kind == Kind::ErrorSamples {
        // Reference slopes through the geometric mean of the errors at the smallest count.
        let n0 = report.records.iter().map(|r| r.samples).min().unwrap_or(1) as f64;
        let at0: Vec<f64> = report
            .records
            .iter()
            .filter(|r| r.samples as f64 == n0 && r.radiance_rms > 0.0)
            .map(|r| r.radiance_rms.ln())
            .collect();
        let e0 = (at0.iter().sum::<f64>() / at0.len().max(1) as f64).exp();
        for (p, label) in [(0.5, "N^-1/2 (Monte Carlo)"), (1.0, "N^-1 (QMC, smooth)")] {
            let line: Vec<(f64, f64)> = (0..=32)
                .map(|k| {
                    let n = n0 * (x1 / n0).powf(f64::from(k) / 32.0);
                    (n, e0 * (n / n0).powf(-p))
                })
                .filter(|&(_, y)| y >= y0)
                .collect();
            let style = if p < 0.75 {
                grey
            } else {
                RGBColor(160, 160, 160)
            };
            chart
                .draw_series(DashedLineSeries::new(line, 3, 4, style.stroke_width(1)))
                .map_err(|e| draw_error(&e))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], style.stroke_width(1))
                });
        }
    }
    if ref_err > 0.0 && ref_err.is_finite() {
        let style = RGBColor(0, 0, 0).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x0, ref_err), (x1, ref_err)],
                2,
                6,
                style,
            ))
            .map_err(|e| draw_error(&e))?
            .label(format!(
                "reference's own error ({} × {})",
                report.reference.strategy, report.reference.samples
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
    }
    legend(&mut chart, SeriesLabelPosition::LowerLeft)
}

fn draw_bands<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, report: &Report) -> Result<()> {
    let Some(b) = &report.band_sweep else {
        return Ok(());
    };
    let nmax = b.records.iter().map(|r| r.bands).max().unwrap_or(1);
    let (y0, y1) = log_bounds(
        b.records
            .iter()
            .flat_map(|r| {
                [
                    r.radiance_rms,
                    r.max_vertex,
                    r.truth_rms.unwrap_or(0.0),
                    r.lit_truth_rms.unwrap_or(0.0),
                    r.residual_rms.unwrap_or(0.0),
                ]
            })
            .chain(std::iter::once(b.noise_radiance_rms))
            .chain(b.truth.map(|t| t.noise))
            .chain(b.bake.iter().map(|d| d.truth_rms))
            .chain(b.lights.iter().filter_map(|l| l.light_rms)),
    );
    // Headroom above the curves for the legend (about a third of the plot).
    let y1 = y1 * (y1 / y0).powf(0.45);
    let caption = if report.environment.is_empty() {
        format!("{}: error vs SH band count", report.asset)
    } else {
        format!(
            "{} under {}: error vs SH band count",
            report.asset, report.environment
        )
    };
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 20))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(0.5_f64..nmax as f64 + 0.5, log_axis(y0, y1))
        .map_err(|e| draw_error(&e))?;
    chart
        .configure_mesh()
        .x_desc(format!(
            "SH bands n ({} vertices vs brute-force ∫L·V·cos/π over a {}×{} map)",
            b.vertices, b.env_width, b.env_height
        ))
        .y_desc("radiance error / RMS radiance")
        .x_labels(nmax)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| tick_label(*y))
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| draw_error(&e))?;
    type Value = fn(&crate::accuracy::BandRecord) -> f64;
    let lit_label = b
        .lights
        .as_ref()
        .map_or(String::new(), |l| match l.lights.len() {
            0 => "… with --lights auto (no light found: the same)".to_string(),
            1 => "… with 1 light out of SH (residual + E·t)".to_string(),
            n => format!("… with {n} lights out of SH (residual + Σ E·t)"),
        });
    let series: [(&str, RGBColor, Value); 4] = [
        ("RMS over vertices", PALETTE[0], |r| r.radiance_rms),
        ("largest vertex error", PALETTE[3], |r| r.max_vertex),
        ("RMS vs the ground truth (full map)", PALETTE[2], |r| {
            r.truth_rms.unwrap_or(0.0)
        }),
        (&lit_label, PALETTE[4], |r| r.lit_truth_rms.unwrap_or(0.0)),
    ];
    for (label, colour, value) in series {
        let pts: Vec<(f64, f64)> = b
            .records
            .iter()
            .map(|r| (r.bands as f64, value(r)))
            .filter(|p| p.1 > 0.0)
            .collect();
        if pts.is_empty() {
            continue;
        }
        chart
            .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
            .map_err(|e| draw_error(&e))?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 22, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 4, colour.filled())))
            .map_err(|e| draw_error(&e))?;
    }
    // The two terms of the curve with lights, each against its part of the truth.
    let purple = PALETTE[4].stroke_width(1);
    let residual: Vec<(f64, f64)> = b
        .records
        .iter()
        .filter_map(|r| r.residual_rms.map(|e| (r.bands as f64, e)))
        .filter(|p| p.1 > 0.0)
        .collect();
    if !residual.is_empty() {
        chart
            .draw_series(DashedLineSeries::new(residual, 6, 4, purple))
            .map_err(|e| draw_error(&e))?
            .label("   of which the residual's SH term")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], purple));
    }
    if let Some(e) = b
        .lights
        .as_ref()
        .and_then(|l| l.light_rms)
        .filter(|&e| e > 0.0)
    {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.5, e), (nmax as f64 + 0.5, e)],
                1,
                4,
                purple,
            ))
            .map_err(|e| draw_error(&e))?
            .label("   of which the lights' E·t")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], purple));
    }
    if let Some(d) = &b.bake {
        // The default bake (its own rays, one seed) at its band count: a cross per curve.
        let points = [
            (d.truth_rms, PALETTE[2], "SH alone"),
            (d.lit_truth_rms.unwrap_or(0.0), PALETTE[4], "with lights"),
        ];
        for (value, colour, what) in points {
            if !(value > 0.0 && value.is_finite()) {
                continue;
            }
            let style = colour.stroke_width(2);
            chart
                .draw_series(std::iter::once(Cross::new(
                    (d.bands as f64, value),
                    7,
                    style,
                )))
                .map_err(|e| draw_error(&e))?
                .label(format!(
                    "the default bake ({} × {}), {what}",
                    d.samples, d.strategy
                ))
                .legend(move |(x, y)| Cross::new((x + 11, y), 5, style));
        }
    }
    if b.noise_radiance_rms > 0.0 {
        let style = RGBColor(0, 0, 0).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                vec![
                    (0.5, b.noise_radiance_rms),
                    (nmax as f64 + 0.5, b.noise_radiance_rms),
                ],
                2,
                6,
                style,
            ))
            .map_err(|e| draw_error(&e))?
            .label(format!(
                "Monte Carlo noise of the SH transfer ({} rays)",
                b.transfer_samples
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
    }
    if let Some(t) = b.truth.filter(|t| t.noise > 0.0) {
        let style = PALETTE[2].stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.5, t.noise), (nmax as f64 + 0.5, t.noise)],
                2,
                6,
                style,
            ))
            .map_err(|e| draw_error(&e))?
            .label(format!(
                "noise of the ground truth ({} + {} rays)",
                t.samples, t.samples
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accuracy::{Errors, Record, ReferenceInfo};

    #[test]
    fn log_ticks_are_few_and_round() {
        assert_eq!(log_ticks(0.41, 1.43), [0.5, 0.6, 0.7, 0.8, 0.9, 1.0]);
        assert_eq!(log_ticks(0.3, 2.2), [0.5, 1.0, 2.0]);
        assert_eq!(log_ticks(0.15, 0.65), [0.2, 0.3, 0.4, 0.5, 0.6]);
        assert_eq!(log_ticks(3e-3, 40.0), [0.01, 0.1, 1.0, 10.0]);
        assert_eq!(log_ticks(1e-9, 1e3).len(), 5);
        assert!(log_ticks(1e-9, 1e3).len() <= AXIS_LABELS);
    }

    #[test]
    fn tick_labels_are_short() {
        let cases = [
            (1.0, "1"),
            (0.7, "0.7"),
            (0.30000000000000004, "0.3"),
            (0.02, "0.02"),
            (0.001, "0.001"),
            (1250.0, "1250"),
            (2e-4, "2e-4"),
            (1.5e6, "1.5e6"),
            (0.0, ""),
            (f64::NAN, ""),
        ];
        for (x, want) in cases {
            assert_eq!(tick_label(x), want, "label of {x}");
        }
    }

    fn report(seconds: &[f64], errors: &[f64]) -> Report {
        let zero = Errors {
            coeff_rms: 0.0,
            radiance_rms: 0.0,
            max_vertex: 0.0,
        };
        Report {
            asset: "t".into(),
            environment: "e".into(),
            vertices: 10,
            measured_vertices: 10,
            triangles: 10,
            bands: 3,
            threads: 1,
            reference_radiance_rms: 1.0,
            reference: ReferenceInfo {
                strategy: "sobol".into(),
                samples: 4096,
                seeds: [1, 2],
                seconds: 1.0,
                error: zero,
            },
            records: seconds
                .iter()
                .zip(errors)
                .enumerate()
                .map(|(i, (&s, &e))| Record {
                    strategy: "sobol".into(),
                    sampler: "sobol".into(),
                    importance: "cosine".into(),
                    samples: 64 << i,
                    seconds: s,
                    repetitions: 1,
                    rays: 1,
                    clear_vertices: 0,
                    coeff_rms: e,
                    radiance_rms: e,
                    max_vertex: e,
                })
                .collect(),
            band_sweep: None,
            seconds: 1.0,
        }
    }

    /// (x, y, text) of every `<text>` element of an SVG.
    fn texts(svg: &str) -> Vec<(f64, f64, String)> {
        let attr = |tag: &str, name: &str| -> Option<f64> {
            let i = tag.find(&format!(" {name}=\""))? + name.len() + 3;
            tag[i..].split('"').next()?.parse().ok()
        };
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                let (tag, rest) = t.split_once('>')?;
                let text = rest.split("</text>").next()?.trim().to_string();
                Some((attr(tag, "x")?, attr(tag, "y")?, text))
            })
            .collect()
    }

    /// Tick labels never overlap: on the x axis (one row, same y) neighbours' centres are at
    /// least half their summed widths apart at 0.6 em per character, on the y axis (one column)
    /// at least a line apart; each axis has at least two labels.
    #[test]
    fn axis_labels_do_not_overlap() {
        let narrow = report(&[0.62, 0.71, 0.83, 0.95], &[0.031, 0.024, 0.021, 0.019]);
        let wide = report(&[0.002, 0.03, 0.9, 14.0], &[0.3, 0.02, 0.003, 2e-4]);
        let tiny = report(&[1.1e-4, 1.3e-4, 1.7e-4], &[7e-6, 6e-6, 5.5e-6]);
        for r in [narrow, wide, tiny] {
            for kind in [Kind::ErrorTime, Kind::ErrorSamples] {
                let svg = svg_string(&r, kind).expect("svg");
                let ticks: Vec<_> = texts(&svg)
                    .into_iter()
                    .filter(|(_, _, t)| {
                        !t.is_empty() && t.chars().all(|c| c.is_ascii_digit() || ".e-".contains(c))
                    })
                    .collect();
                let mut rows: std::collections::BTreeMap<i64, Vec<(f64, String)>> =
                    Default::default();
                let mut cols: std::collections::BTreeMap<i64, Vec<(f64, String)>> =
                    Default::default();
                for (x, y, t) in ticks {
                    rows.entry(y.round() as i64)
                        .or_default()
                        .push((x, t.clone()));
                    cols.entry(x.round() as i64).or_default().push((y, t));
                }
                for (axis, lines, width) in [("x", rows, true), ("y", cols, false)] {
                    let mut line = lines.into_values().max_by_key(Vec::len).unwrap_or_default();
                    assert!(line.len() >= 2, "{kind:?}: {axis} axis labels {line:?}");
                    line.sort_by(|a, b| a.0.total_cmp(&b.0));
                    for w in line.windows(2) {
                        let need = if width {
                            0.6 * 14.0 * (w[0].1.len() + w[1].1.len()) as f64 / 2.0
                        } else {
                            12.0
                        };
                        assert!(
                            w[1].0 - w[0].0 >= need,
                            "{kind:?}: {axis} labels {:?} and {:?} overlap",
                            w[0],
                            w[1]
                        );
                    }
                }
            }
        }
    }
}
