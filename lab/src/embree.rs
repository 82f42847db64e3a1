//! The Embree 3 comparison: runs `shared/tools/embree_rays/run.sh` on the meshes shbake traces
//! and reads its JSON lines; the per-round ratios that cancel a shared machine's slow minutes.

use shbake::error::{Error, Result};
use std::path::Path;
/// Median and best of a list of rates.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Rate {
    pub median: f64,
    pub best: f64,
}

impl Rate {
    pub(crate) fn of(mut xs: Vec<f64>) -> Self {
        xs.sort_by(f64::total_cmp);
        let median = xs.get(xs.len() / 2).copied().unwrap_or(0.0);
        Rate {
            median,
            best: xs.last().copied().unwrap_or(0.0),
        }
    }
}

/// Embree 3 figures of the same mesh and K from the harness (Mrays/s, median over its reps).
/// Modes include `single` (`rtcOccluded1`) and `stream` (`rtcOccluded1M`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EmbreeRates {
    /// Occluded fraction of the `single` 1-thread run.
    pub occluded_fraction: f64,
    pub verts: u64,
    pub build_ms: f64,
    /// Every mode the harness ran (name, Mrays/s at 1 and at T threads), in its order.
    pub modes: Vec<(String, [f64; 2])>,
}

impl EmbreeRates {
    /// The fastest mode at thread slot `slot` (name, Mrays/s; the first of equals; empty and 0
    /// without modes).
    #[must_use]
    pub fn best(&self, slot: usize) -> (String, f64) {
        let mut best = (String::new(), 0.0);
        for (name, rates) in &self.modes {
            if rates[slot] > best.1 {
                best = (name.clone(), rates[slot]);
            }
        }
        best
    }

    /// Mrays/s of `mode` at thread slot `slot` (0 when it did not run).
    #[must_use]
    pub fn mode(&self, mode: &str, slot: usize) -> f64 {
        self.modes
            .iter()
            .find(|(m, _)| m == mode)
            .map_or(0.0, |(_, r)| r[slot])
    }

    /// The per-mode medians of several runs of the harness (so [`EmbreeRates::best`] is the mode
    /// with the highest median); `None` when `runs` is empty.
    #[must_use]
    pub fn median(runs: &[EmbreeRates]) -> Option<EmbreeRates> {
        let first = runs.first()?;
        let med = |f: &dyn Fn(&EmbreeRates) -> f64| Rate::of(runs.iter().map(f).collect()).median;
        let mut r = EmbreeRates {
            occluded_fraction: first.occluded_fraction,
            verts: first.verts,
            build_ms: med(&|e| e.build_ms),
            ..EmbreeRates::default()
        };
        for (name, _) in &first.modes {
            let rates = [0, 1].map(|slot| med(&|e| e.mode(name, slot)));
            r.modes.push((name.clone(), rates));
        }
        Some(r)
    }
}

/// The Embree harness options that make Embree use the instruction set of shbake's `path`:
/// `isa=avx2` for the AVX2 path on a CPU that also has AVX-512 (Embree would pick AVX-512),
/// none otherwise (Embree's best on this CPU).
#[must_use]
pub fn embree_isa_args(path: shbake::accel::Simd) -> Vec<String> {
    use shbake::accel::Simd;
    if path == Simd::Avx2 && Simd::Avx512.is_available() {
        vec!["--device-config".into(), "isa=avx2".into()]
    } else {
        Vec::new()
    }
}

/// Runs the Embree harness on `file` and parses its JSON lines: every mode and the build
/// times when `modes` is empty, else only `modes` (`--modes`) and no build timing.
#[allow(clippy::too_many_arguments)]
pub fn embree(
    script: &Path,
    file: &Path,
    k: usize,
    threads: usize,
    reps: usize,
    modes: &[String],
    extra: &[String],
) -> Result<EmbreeRates> {
    let json = std::env::temp_dir().join(format!("shbake-embree-{}.jsonl", std::process::id()));
    let mut cmd = std::process::Command::new(script);
    cmd.arg(file).arg(k.to_string()).arg(threads.to_string());
    if !modes.is_empty() || !extra.is_empty() {
        cmd.arg("--").args(extra);
    }
    if !modes.is_empty() {
        cmd.args(["--modes", &modes.join(","), "--build-reps", "0"]);
    }
    let out = cmd
        .env("JSON_OUT", &json)
        .env("REPS", reps.max(1).to_string())
        .output()
        .map_err(|e| Error::io(script, e))?;
    if !out.status.success() {
        let tail = String::from_utf8_lossy(&out.stderr);
        let tail: String = tail.lines().rev().take(5).collect::<Vec<_>>().join(" | ");
        return Err(Error::invalid(
            script,
            format!("Embree harness failed: {tail}"),
        ));
    }
    let text = std::fs::read_to_string(&json).map_err(|e| Error::io(&json, e))?;
    let _ = std::fs::remove_file(&json);
    parse_embree(&text, threads).ok_or_else(|| Error::invalid(&json, "no Embree trace lines"))
}

/// Parses the harness' JSON lines (`kind` = `trace` with `mode`, `threads`, `mrays_median`;
/// `kind` = `build`).
#[must_use]
pub fn parse_embree(text: &str, threads: usize) -> Option<EmbreeRates> {
    let mut r = EmbreeRates::default();
    let mut any = false;
    for line in text.lines() {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else {
            continue;
        };
        let num = |k: &str| v.get(k).and_then(serde_json::Value::as_f64);
        match v.get("kind").and_then(|k| k.as_str()) {
            Some("trace") => {
                let (Some(t), Some(m)) = (num("threads"), num("mrays_median")) else {
                    continue;
                };
                let slot = if t as usize == 1 {
                    0
                } else if t as usize == threads {
                    1
                } else {
                    continue;
                };
                let mode = v.get("mode").and_then(|k| k.as_str()).unwrap_or("");
                any = true;
                match r.modes.iter_mut().find(|(m, _)| m == mode) {
                    Some((_, rates)) => rates[slot] = m,
                    None => {
                        let mut rates = [0.0; 2];
                        rates[slot] = m;
                        r.modes.push((mode.to_string(), rates));
                    }
                }
                if mode == "single" && slot == 0 {
                    r.occluded_fraction = num("occluded_fraction").unwrap_or(0.0);
                    r.verts = num("verts").unwrap_or(0.0) as u64;
                }
            }
            Some("build") => {
                let q = v.get("quality").and_then(|k| k.as_str()).unwrap_or("");
                if q.eq_ignore_ascii_case("high") || r.build_ms == 0.0 {
                    let ms = num("build_ms")
                        .or_else(|| num("build_s_median").map(|s| s * 1e3))
                        .or_else(|| num("build_s").map(|s| s * 1e3));
                    if let Some(ms) = ms {
                        r.build_ms = ms;
                    }
                }
            }
            _ => {}
        }
    }
    any.then_some(r)
}

/// Bracketed per-round ratios: Embree run i sat between shbake's runs i and i + 1, so round i
/// is the mean of those two shbake rates over run i's rate of `mode` at thread slot `slot`
/// (a drift of the machine's speed during a round then weighs on both sides alike).
/// `shbake` has one entry more than `runs`.
#[must_use]
pub fn round_ratios(shbake: &[f64], runs: &[EmbreeRates], mode: &str, slot: usize) -> Vec<f64> {
    shbake
        .windows(2)
        .zip(runs)
        .map(|(b, run)| 0.5 * (b[0] + b[1]) / run.mode(mode, slot))
        .collect()
}

/// The ratio of the peaks: shbake's fastest run over Embree's fastest run of `mode` (at thread
/// slot `slot`) in the same rounds. On a shared machine, interference only ever slows a run
/// down, so each side's fastest run is its least disturbed one (as the harness' own "best").
#[must_use]
pub fn peak_ratio(shbake: &[f64], runs: &[EmbreeRates], mode: &str, slot: usize) -> f64 {
    let embree = runs.iter().map(|r| r.mode(mode, slot)).collect();
    Rate::of(shbake.to_vec()).best / Rate::of(embree).best
}
