//! The bake recipe: the stages of shbake as one function, data in → data out, I/O only at the ends.
//!
//! read asset → import scene → transfer (BVH + sampling) ─┐
//! environment maps → project to SH ──────────────────────┴→ export (edit JSON, write atomically)

use crate::env::{self, Layout, LayoutMap};
use crate::error::{Error, Result};
use crate::export::{self, Baked, WriteSummary};
use crate::extension::{self, Environment};
use crate::math::window::{self, WindowKind};
use crate::memory;
use crate::pack::{self, Engine, Packing, QuantizeChoice, QuantizeReport};
use crate::scene::asset::SourceAsset;
use crate::scene::{self, Scene, Skipped};
use crate::transfer::adaptive::{self, AdaptiveOptions, SampleStats};
use crate::transfer::{self, Transfer, TransferOptions};
use glam::DQuat;
use std::path::Path;
use std::time::{Duration, Instant};

/// A lighting environment to project and store in the extension.
#[derive(Debug, Clone)]
pub struct EnvInput {
    /// Name stored in the extension (file stem or "default").
    pub name: String,
    /// Source file name (no directories) or "default".
    pub source: String,
    /// The map and its layout.
    pub map: LayoutMap,
    /// Rotation applied before projection, glTF axes: L'(ω) = L(R⁻¹ω).
    pub rotation: DQuat,
    /// Radiance scale (`--env-intensity X --env-exposure EV`: X·2^EV).
    pub scale: f64,
    /// Deringing window family; its parameter is chosen per environment and band count
    /// (Sloan 2017: the weakest window that makes the reconstruction non-negative).
    pub window: WindowKind,
    /// Lights taken out of `map` ([`EnvInput::take_lights`]; map axes, unscaled): `map` then
    /// holds the residual, and the lights plus the residual are the input map.
    pub lights: Vec<env::lights::Light>,
}

impl EnvInput {
    /// The embedded default environment at `width`×`height`, unrotated and unwindowed.
    #[must_use]
    pub fn default_env(width: usize, height: usize) -> Self {
        EnvInput {
            name: "default".into(),
            source: "default".into(),
            map: LayoutMap {
                layout: Layout::Equirect,
                image: env::default::default_env(width, height),
            },
            rotation: DQuat::IDENTITY,
            scale: 1.0,
            window: WindowKind::None,
            lights: Vec::new(),
        }
    }

    /// The rotation of `--rotate-y DEGREES` (counter-clockwise seen from above).
    #[must_use]
    pub fn rotation_y(degrees: f64) -> DQuat {
        DQuat::from_rotation_y(degrees.to_radians())
    }

    /// Projects the map onto `bands` bands (rotated, scaled, windowed) as an extension
    /// environment object. The window actually applied is recorded in it.
    pub fn project(&self, bands: usize) -> Result<Environment> {
        Ok(self.windowed(self.project_raw(bands)?))
    }

    /// Takes the map's dominant small sources out of it ([`env::lights::extract`], at most
    /// `max`; 0 takes none): they are kept in [`EnvInput::lights`] and the map becomes the
    /// residual, which every projection then uses. Lights already taken stay taken.
    ///
    /// # Errors
    /// [`Error::Unsupported`] for a map that is not equirectangular (when `max` > 0).
    pub fn take_lights(&mut self, max: usize) -> Result<()> {
        if max == 0 || !self.lights.is_empty() {
            return Ok(());
        }
        if self.map.layout != Layout::Equirect {
            return Err(Error::unsupported(
                &self.source,
                format!(
                    "finding lights needs an equirectangular map, this one is {} (use --lights off)",
                    self.map.layout.name()
                ),
            ));
        }
        let x = env::lights::extract(&self.map.image, max);
        if !x.lights.is_empty() {
            self.map.image = x.residual;
            self.lights = x.lights;
        }
        Ok(())
    }

    /// The map as it was given: the residual with the lights' pixels restored.
    #[must_use]
    pub fn full_map(&self) -> LayoutMap {
        if self.lights.is_empty() {
            return self.map.clone();
        }
        LayoutMap {
            layout: self.map.layout,
            image: env::lights::restore(&self.map.image, &self.lights),
        }
    }

    /// The lights taken out of the map, rotated and scaled as its projection is: directions
    /// in glTF axes, irradiance in the units of the coefficients.
    #[must_use]
    pub fn lights(&self) -> Vec<env::lights::Light> {
        let mut lights = self.lights.clone();
        for l in &mut lights {
            l.direction = self.rotation * l.direction;
            l.irradiance = l.irradiance.map(|e| e * self.scale);
        }
        lights
    }

    /// The map projected onto `bands` bands, rotated and scaled, before windowing.
    fn project_raw(&self, bands: usize) -> Result<env::ShRgb> {
        let mut sh = self
            .map
            .project(bands, self.rotation)
            .map_err(|m| Error::invalid(&self.source, m))?;
        sh.scale(self.scale);
        Ok(sh)
    }

    /// `sh` (from [`EnvInput::project_raw`]) deringed by this input's window family, as an
    /// extension environment that records the window applied.
    fn windowed(&self, mut sh: env::ShRgb) -> Environment {
        let window = window::dering(self.window, &sh.coeffs);
        window.apply(&mut sh.coeffs);
        let q = self.rotation;
        Environment {
            name: self.name.clone(),
            source: self.source.clone(),
            basis: extension::BASIS.into(),
            bands: sh.bands,
            coefficients: sh.coeffs,
            rotation: [q.x, q.y, q.z, q.w],
            window: (window.kind != WindowKind::None).then_some(extension::Window {
                kind: window.kind,
                parameter: window.parameter,
            }),
            lights: Vec::new(),
        }
    }
}

/// Options of one bake.
#[derive(Debug, Clone)]
pub struct BakeOptions {
    pub transfer: TransferOptions,
    /// `--pack`; [`Engine::packing`] of `engine` unless given. A packing the engine drops
    /// is baked as asked, with a warning ([`pack::packing_warning`]).
    pub packing: Packing,
    /// `--engine`: whose limits the bake warns about (default [`Engine::Any`]: the
    /// `"texcoord"` packing and the stock-loader warnings of before the option existed).
    /// Recorded in `--report` and the summary, not in the asset.
    pub engine: Engine,
    /// `--quantize`: component type of the SH accessors (default f32).
    pub quantize: QuantizeChoice,
    /// `--tolerance`: relative RMS error of the shaded result Σ L_i g_i over the vertices, worst
    /// over the environments, that `auto` choices may cost (default [`DEFAULT_TOLERANCE`]).
    pub tolerance: f64,
    /// glTF scene index; the asset's default scene when `None`.
    pub scene: Option<usize>,
    /// Allow the output to replace the input file (and its buffers); still atomic.
    pub in_place: bool,
    /// `--root`: refuse to read any buffer or image outside this folder, after `..`,
    /// percent-escapes and symbolic links (untrusted input; [`scene::uri::locate`]). `None`
    /// follows any relative URI.
    pub root: Option<std::path::PathBuf>,
    /// Refuse, before the large allocations, a bake whose estimated peak memory
    /// ([`crate::memory::estimate`]) is above this many bytes. `None`: no limit.
    pub max_memory: Option<u64>,
    /// Also write the first environment as an `EXT_lights_image_based` light
    /// (`--ibl-compat`; [`env::ibl`]).
    pub ibl: Option<env::ibl::IblOptions>,
    /// `--samples auto`, `--bands auto`.
    pub auto: AutoOptions,
    /// `--lights`, `--lights-mode`, `--light-samples`: the small bright sources taken out of
    /// each environment and how they are rendered.
    pub lights: LightOptions,
}

/// `--lights auto|off|N`: which small bright sources are taken out of each environment
/// ([`env::lights`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LightChoice {
    /// Every environment keeps all its energy in SH.
    Off,
    /// Up to [`env::lights::AUTO_MAX`] by the rule of [`env::lights`]; none from a map that is
    /// not equirectangular (the rule is written for that layout).
    #[default]
    Auto,
    /// Up to N; a map that is not equirectangular is refused.
    Count(usize),
}

/// The lights of a bake and how they reach the screen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightOptions {
    pub choice: LightChoice,
    /// `--lights-mode light|baked` (default baked).
    pub mode: extension::LightsMode,
    /// `--light-samples`: rays per vertex and light of the baked disc transfer
    /// ([`transfer::sun`]); unused in light mode.
    pub samples: usize,
}

/// Default [`LightOptions::samples`]: a Fibonacci lattice over the disc, so the penumbra of a
/// sharp edge is resolved in steps of 1/32 of the light.
pub const DEFAULT_LIGHT_SAMPLES: usize = 32;

impl Default for LightOptions {
    fn default() -> Self {
        LightOptions {
            choice: LightChoice::Auto,
            mode: extension::LightsMode::Baked,
            samples: DEFAULT_LIGHT_SAMPLES,
        }
    }
}

/// `environments` with their lights taken out as `opts.choice` says ([`EnvInput::take_lights`]).
///
/// # Errors
/// [`Error::Unsupported`] for `--lights N` on a map that is not equirectangular.
pub fn take_lights(environments: &[EnvInput], opts: &LightOptions) -> Result<Vec<EnvInput>> {
    environments
        .iter()
        .map(|e| {
            let mut e = e.clone();
            match opts.choice {
                LightChoice::Off => {}
                LightChoice::Auto if e.map.layout != Layout::Equirect => {}
                LightChoice::Auto => e.take_lights(env::lights::AUTO_MAX)?,
                LightChoice::Count(n) => e.take_lights(n)?,
            }
            Ok(e)
        })
        .collect()
}

impl BakeOptions {
    /// Checks every option before any file is read: band and sample counts within range
    /// ([`transfer::check_bands`], 1…[`transfer::MAX_SAMPLES`]), a finite tolerance ≥ 0 that is
    /// positive when a choice is automatic, a power-of-two IBL size of 16…1024, and the
    /// transfer's own options ([`TransferOptions::validate`]). [`bake`] and the shard functions
    /// call it; the messages name each option by its command-line spelling.
    ///
    /// # Errors
    /// [`Error::Usage`] naming the option and its value.
    pub fn validate(&self) -> Result<()> {
        let check_samples = |flag: &str, n: usize| {
            if n == 0 || n > transfer::MAX_SAMPLES {
                return Err(Error::Usage(format!(
                    "{flag} {n}: must be between 1 and {}",
                    transfer::MAX_SAMPLES
                )));
            }
            Ok(())
        };
        let bands = self.auto.max_bands.unwrap_or(self.transfer.bands);
        transfer::check_bands(bands)?;
        // The exact unshadowed transfer traces no rays and ignores its sample count.
        match &self.auto.samples {
            Some(a) => {
                check_samples("--min-samples", a.min_samples)?;
                check_samples("--samples", a.max_samples)?;
            }
            None if self.transfer.kind == transfer::TransferKind::Unshadowed => {}
            None => check_samples("--samples", self.transfer.samples)?,
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(Error::Usage(format!(
                "--tolerance {}: must be a finite number ≥ 0 (a relative RMS error, 0.01 = 1 %)",
                self.tolerance
            )));
        }
        if (self.auto.samples.is_some() || self.auto.max_bands.is_some()) && self.tolerance <= 0.0 {
            return Err(Error::Usage(format!(
                "--tolerance {}: --samples auto and --bands auto need a positive tolerance",
                self.tolerance
            )));
        }
        if let Some(ibl) = &self.ibl {
            if !(16..=1024).contains(&ibl.size) || !ibl.size.is_power_of_two() {
                return Err(Error::Usage(format!(
                    "--ibl-size {}: must be a power of two between 16 and 1024",
                    ibl.size
                )));
            }
        }
        if self.lights.mode == extension::LightsMode::Baked
            && self.lights.choice != LightChoice::Off
        {
            check_samples("--light-samples", self.lights.samples)?;
        }
        TransferOptions {
            bands,
            ..self.transfer.clone()
        }
        .validate()
    }
}

/// Refuses an asset with nothing to bake: no scene, or a scene that places no triangle
/// primitive (points and lines are skipped). An output would only copy the input.
///
/// # Errors
/// [`Error::Invalid`] at `/scenes` or `/scenes/i`, naming what the scene holds instead.
pub fn check_something_to_bake(
    asset: &SourceAsset,
    scene: &Scene,
    chosen: Option<usize>,
) -> Result<()> {
    if !scene.placements.is_empty() {
        return Ok(());
    }
    let scenes = asset
        .json
        .get("scenes")
        .and_then(serde_json::Value::as_array)
        .map_or(0, Vec::len);
    if scenes == 0 {
        return Err(Error::invalid_at(
            &asset.path,
            "/scenes",
            "nothing to bake: the asset has no scene",
        ));
    }
    let i = chosen
        .or_else(|| {
            let s = asset.json.get("scene")?.as_u64()?;
            usize::try_from(s).ok()
        })
        .unwrap_or(0);
    let skipped = match scene.skipped.first() {
        Some(s) => format!(
            " ({} primitive(s) skipped, e.g. mesh {} primitive {}: mode {})",
            scene.skipped.len(),
            s.mesh,
            s.primitive,
            s.mode
        ),
        None => String::new(),
    };
    Err(Error::invalid_at(
        &asset.path,
        format!("/scenes/{i}"),
        format!("nothing to bake: scene {i} places no triangle primitive{skipped}"),
    ))
}

/// Default of [`BakeOptions::tolerance`]: 1 % relative RMS of the shaded radiance.
pub const DEFAULT_TOLERANCE: f64 = 0.01;

impl Default for BakeOptions {
    /// The command line's defaults, without a memory limit.
    fn default() -> Self {
        BakeOptions {
            transfer: TransferOptions::default(),
            packing: Engine::Any.packing(),
            engine: Engine::Any,
            quantize: QuantizeChoice::default(),
            tolerance: DEFAULT_TOLERANCE,
            scene: None,
            in_place: false,
            root: None,
            max_memory: None,
            ibl: None,
            auto: AutoOptions::default(),
            lights: LightOptions::default(),
        }
    }
}

/// Automatic sample and band counts (model no more than a scene needs), both held to
/// [`BakeOptions::tolerance`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AutoOptions {
    /// `--samples auto`: per-vertex adaptive sampling of the shadowed transfer
    /// ([`adaptive::bake_adaptive`]); `None` uses `transfer.samples` rays everywhere.
    pub samples: Option<AdaptiveOptions>,
    /// `--bands auto --max-bands N`: bake N bands, store the fewest whose truncation error
    /// ([`choose_bands`]) is below [`BakeOptions::tolerance`]; `None` stores `transfer.bands`.
    pub max_bands: Option<usize>,
}

/// Default `--max-bands`.
pub const DEFAULT_MAX_BANDS: usize = 6;

/// Share of the tolerance `--quantize auto` gets when other choices are automatic too: u16
/// costs ~1e-5 relative (docs/automatic.md), so this only decides whether u8 (~4e-3)
/// fits; a small share leaves the rest to the bands and samples, which cost rays and bytes.
pub const QUANTIZE_SHARE: f64 = 0.2;

/// How the tolerance T is shared among the automatic choices so that the stored result meets T as a
/// whole (spec/EXT_sh_radiance_transfer/README.md, "Tolerance", eq. 22). Band truncation (a bias of
/// the environment's missing bands against the transfer's), sampling noise and quantization
/// rounding are independent, so their squared relative errors add: each automatic choice `k` is
/// held to `s_k·T` with Σ s_k² = 1 over the automatic ones (quantization [`QUANTIZE_SHARE`], bands
/// and samples equal shares of the rest). A fixed choice gets no share: its error is the user's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// The whole tolerance T.
    pub tolerance: f64,
    /// Error allowed to `--bands auto`'s truncation, `--samples auto`'s standard error and
    /// `--quantize auto`'s rounding (each T when it is the only automatic choice).
    pub bands: f64,
    pub samples: f64,
    pub quantize: f64,
}

impl Budget {
    /// The shares of `opts.tolerance` for the choices `opts` makes automatically.
    #[must_use]
    pub fn of(opts: &BakeOptions) -> Self {
        let bands = opts.auto.max_bands.is_some();
        let samples =
            opts.auto.samples.is_some() && opts.transfer.kind == transfer::TransferKind::Shadowed;
        let quantize = opts.quantize == QuantizeChoice::Auto;
        Self::shares(opts.tolerance, bands, samples, quantize)
    }

    /// Shares of `tolerance` for the given automatic choices (see [`Budget`]).
    #[must_use]
    pub fn shares(tolerance: f64, bands: bool, samples: bool, quantize: bool) -> Self {
        let others = usize::from(bands) + usize::from(samples);
        let q = match (quantize, others) {
            (false, _) => 0.0,
            (true, 0) => 1.0,
            (true, _) => QUANTIZE_SHARE,
        };
        let rest = if others == 0 {
            0.0
        } else {
            ((1.0 - q * q) / others as f64).sqrt()
        };
        let share = |on: bool, s: f64| if on { s } else { tolerance };
        Budget {
            tolerance,
            bands: share(bands, rest * tolerance),
            samples: share(samples, rest * tolerance),
            quantize: share(quantize, q * tolerance),
        }
    }
}

/// The band count stored and, for `--bands auto`, every candidate's truncation error.
#[derive(Debug, Clone, PartialEq)]
pub struct BandChoice {
    pub bands: usize,
    /// True for `--bands auto`.
    pub auto: bool,
    /// Bands baked (the reference of the errors).
    pub max_bands: usize,
    /// (bands n, error of n against `max_bands`), n = 1..=max_bands.
    pub candidates: Vec<(usize, f64)>,
    /// The error the choice was held to (its [`Budget`] share; 0 for fixed bands).
    pub tolerance: f64,
    /// Automatic choices: (bands n, error against the lighting itself) for n = 1..=`max_bands`
    /// ([`truth_check`]); `None` when not measured.
    pub truth: Option<Vec<(usize, transfer::truth::TruthError)>>,
}

impl BandChoice {
    /// True when the chosen count is at least two below `max_bands`, so at least two more
    /// bands, one of them even, were measured to change the result by less than the tolerance.
    /// One is not enough: above l = 1 the clamped cosine's odd bands vanish (Â_3 = Â_5 = 0), so
    /// for unshadowed-like transfer n and n + 1 bands can agree exactly while band n + 1 (l even)
    /// still matters. False for `--bands auto` otherwise: the stored bands are then the best on
    /// offer, not a result shown to be within the tolerance of more bands.
    #[must_use]
    pub fn converged(&self) -> bool {
        !self.auto || self.bands + 2 <= self.max_bands
    }
}

/// What the automatic choices chose and measured (also filled for fixed counts).
#[derive(Debug, Clone, PartialEq)]
pub struct Choices {
    pub bands: BandChoice,
    /// Rays per vertex.
    pub samples: SampleStats,
    /// True for `--samples auto`.
    pub samples_auto: bool,
    /// Vertices that took the clear-hemisphere shortcut (exact unshadowed transfer, no rays).
    pub clear_vertices: u64,
    /// `--samples auto`: vertices that stopped at `max_samples` before reaching the tolerance.
    pub unconverged_vertices: u64,
}

impl Choices {
    /// The choices of a bake with fixed counts (`opts.transfer.bands`, `.samples`).
    #[must_use]
    pub fn fixed(opts: &BakeOptions, vertices: u64, transfer: &Transfer) -> Self {
        let samples = match opts.transfer.kind {
            transfer::TransferKind::Unshadowed => 0,
            _ => opts.transfer.samples as u64,
        };
        let traced = transfer.rays.checked_div(samples).unwrap_or(0);
        Choices {
            bands: BandChoice {
                bands: opts.transfer.bands,
                auto: false,
                max_bands: opts.transfer.bands,
                candidates: Vec::new(),
                tolerance: 0.0,
                truth: None,
            },
            samples: SampleStats::fixed(vertices, traced, samples),
            samples_auto: false,
            clear_vertices: transfer.clear_vertices,
            unconverged_vertices: 0,
        }
    }
}

/// What a bake did and measured.
#[derive(Debug, Clone)]
pub struct BakeReport {
    /// Triangle primitive placements baked.
    pub placements: usize,
    pub vertices: usize,
    pub triangles: usize,
    /// Non-triangle primitives passed through untouched.
    pub skipped: Vec<Skipped>,
    pub rays: u64,
    /// Per-bounce statistics of an interreflected bake.
    pub interreflection: Option<transfer::Interreflection>,
    /// 1, or 3 when the transfer is RGB (coloured interreflection).
    pub channels: usize,
    /// Time spent reading + importing, tracing transfer, projecting environments, writing.
    pub import_time: Duration,
    pub transfer_time: Duration,
    pub project_time: Duration,
    /// Time spent on the baked lights' transfer.
    pub lights_time: Duration,
    /// Rays traced for the baked lights (not in `rays`).
    pub light_rays: u64,
    pub write_time: Duration,
    pub write: WriteSummary,
    /// Per environment, the lights taken out of it, as written (`node` in
    /// [`WriteSummary::light_nodes`]).
    pub lights: Vec<Vec<extension::Light>>,
    /// The peak-memory estimate checked against [`BakeOptions::max_memory`].
    pub memory: memory::Estimate,
    /// The storage type written and the error of each candidate measured.
    pub quantization: QuantizeReport,
    /// Band and sample counts chosen and measured.
    pub choices: Choices,
}

/// Estimates the peak memory of baking `scene` (imported from `asset`) with `environments` and
/// `opts`, and fails with an input error naming the asset when it is above `opts.max_memory`.
pub fn check_memory(
    asset: &SourceAsset,
    scene: &Scene,
    environments: &[EnvInput],
    opts: &BakeOptions,
) -> Result<memory::Estimate> {
    let json_bytes = serde_json::to_vec(&asset.json).map_or(0, |v| v.len());
    let (texture_pixels, largest_texture_pixels) =
        if opts.transfer.kind == transfer::TransferKind::Interreflected {
            scene::albedo::texture_pixels(asset, scene)
        } else {
            (0, 0)
        };
    let fp = memory::Footprint {
        texture_pixels,
        largest_texture_pixels,
        vertices: scene
            .placements
            .iter()
            .map(|p| p.positions.len() as u64)
            .sum(),
        triangles: scene
            .placements
            .iter()
            .map(|p| p.triangles.len() as u64)
            .sum(),
        input_bytes: json_bytes as u64 + asset.buffers.iter().map(|b| b.len() as u64).sum::<u64>(),
        env_pixels: environments
            .iter()
            .map(|e| (e.map.image.width * e.map.image.height) as u64)
            .sum(),
        environments: environments.len() as u64,
    };
    // A baked light traces its disc through a BVH, whatever the transfer kind.
    let baked_lights = opts.lights.mode == extension::LightsMode::Baked
        && environments.iter().any(|e| !e.lights.is_empty());
    let kind = match opts.transfer.kind {
        transfer::TransferKind::Unshadowed if baked_lights => transfer::TransferKind::Shadowed,
        k => k,
    };
    let estimate = memory::estimate(
        &fp,
        &TransferOptions {
            kind,
            ..opts.transfer.clone()
        },
    );
    memory::check(&estimate, opts.max_memory, &asset.path)?;
    Ok(estimate)
}

/// The environment of an extension object as SH coefficients.
/// `--bands auto`: for n = 1..=max, the truncation error of the shaded result
///
///   e(n) = max over environments √( Σ_v Σ_c (S_n(v)_c − S_max(v)_c)² / Σ_v Σ_c S_max(v)_c² ),
///
/// S_n(v) = Σ_{i<n²} L^(n)_i·g_i(v) with the environment projected (and windowed) at n bands
/// and the transfer truncated to its first n² coefficients (a lower-band transfer is the prefix
/// of a higher-band one for every estimator of [`transfer`]), over every vertex of the asset.
/// Returns the smallest n with e(n) ≤ `tolerance` and every candidate. `transfer` holds
/// `max_bands` bands; an all-black result has error 0.
pub fn choose_bands(
    transfer: &Transfer,
    environments: &[EnvInput],
    lights: &BakedLights,
    tolerance: f64,
) -> Result<BandChoice> {
    let max = transfer.bands;
    let ch = transfer.channels.max(1);
    let stride = ch * max * max;
    // One pass over each map: an n-band projection is the first n² coefficients of the
    // max-band one to rounding (`tests/adaptive.rs` checks 1e-12); only the window depends on
    // n. The stored environment is projected afresh at the chosen n.
    let raw: Vec<env::ShRgb> = environments
        .iter()
        .map(|e| e.project_raw(max))
        .collect::<Result<_>>()?;
    let at = |e: &EnvInput, raw: &env::ShRgb, n: usize| {
        e.windowed(env::ShRgb {
            bands: n,
            coeffs: raw.coeffs[..n * n].to_vec(),
        })
        .sh()
    };
    let reference: Vec<env::ShRgb> = environments
        .iter()
        .zip(&raw)
        .map(|(e, r)| at(e, r, max))
        .collect();
    let vertices = || transfer.coeffs.iter().flat_map(|c| c.chunks_exact(stride));
    // Baked lights add the same E·t at every band count (spec eq. 25).
    let light_terms: Vec<Option<Vec<[f64; 3]>>> = (0..environments.len())
        .map(|e| {
            lights.radiance(|k| {
                let (se, j) = lights.slots[k];
                if se == e {
                    environments[e].lights()[j].irradiance
                } else {
                    [0.0; 3]
                }
            })
        })
        .collect();
    let lit = |r: [f32; 3], e: usize, v: usize| match &light_terms[e] {
        Some(t) => [0, 1, 2].map(|c| (f64::from(r[c]) + t[v][c]) as f32),
        None => r,
    };
    // The max-band radiance of every vertex, once per environment (not once per candidate).
    let shaded: Vec<Vec<[f32; 3]>> = reference
        .iter()
        .enumerate()
        .map(|(e, full)| {
            vertices()
                .enumerate()
                .map(|(v, g)| lit(transfer::radiance_channels(g, ch, full), e, v))
                .collect()
        })
        .collect();
    let mut candidates = Vec::with_capacity(max);
    for n in 1..=max {
        let mut worst = 0.0_f64;
        for (k, ((e, full), r)) in environments.iter().zip(&shaded).zip(&raw).enumerate() {
            let trunc = at(e, r, n);
            let mut sum = crate::shading::ErrorSum::default();
            for (v, (g, a)) in vertices().zip(full).enumerate() {
                sum.push(
                    *a,
                    lit(
                        transfer::radiance_channels(&g[..ch * n * n], ch, &trunc),
                        k,
                        v,
                    ),
                );
            }
            worst = worst.max(sum.relative_rms());
        }
        candidates.push((n, worst));
    }
    let bands = candidates
        .iter()
        .find(|(_, e)| *e <= tolerance)
        .map_or(max, |(n, _)| *n);
    Ok(BandChoice {
        bands,
        auto: true,
        max_bands: max,
        candidates,
        tolerance,
        truth: None,
    })
}

/// Vertices and directions of [`truth_check`]: every k-th vertex up to this many, and the
/// directions per technique and vertex of the ground truth ([`transfer::truth`]).
pub const TRUTH_VERTICES: usize = 256;
pub const TRUTH_SAMPLES: usize = 4096;

/// Against the lighting itself: for n = 1..=`transfer.bands`, the relative RMS error of the
/// stored result (the first environment's residual at n bands, Σ_{i<n²} L_i g_i, plus its baked
/// lights' E·t: spec eq. 25) against the ground truth ∫ L·V·max(n·ω, 0)/π dω over its whole map
/// ([`transfer::truth`]), on every k-th vertex up to [`TRUTH_VERTICES`], the truth's own noise
/// taken out in quadrature ([`transfer::truth::TruthError::corrected`]). `None` when the first
/// environment is rotated or not equirectangular (the truth reads the map as given), or
/// without environments.
///
/// # Errors
/// Projection errors of the environment.
pub fn truth_check(
    scene: &Scene,
    transfer: &Transfer,
    environments: &[EnvInput],
    lights: &BakedLights,
    seed: u64,
) -> Result<Option<Vec<(usize, transfer::truth::TruthError)>>> {
    let Some(env) = environments.first() else {
        return Ok(None);
    };
    if env.map.layout != Layout::Equirect || env.rotation.angle_between(DQuat::IDENTITY) > 1e-12 {
        return Ok(None);
    }
    let mut map = env.full_map().image;
    if env.scale != 1.0 {
        for px in &mut map.data {
            *px = px.map(|c| (f64::from(c) * env.scale) as f32);
        }
    }
    let total: usize = scene.placements.iter().map(|p| p.positions.len()).sum();
    let step = total.div_ceil(TRUTH_VERTICES).max(1);
    let vertices: Vec<usize> = (0..total).step_by(step).collect();
    let truth = transfer::truth::ground_truth(
        scene,
        &map,
        &vertices,
        &transfer::truth::TruthOptions {
            samples: TRUTH_SAMPLES,
            seed,
            ..Default::default()
        },
    )?;
    let ch = transfer.channels.max(1);
    let per = ch * transfer.bands * transfer.bands;
    let flat: Vec<&[f32]> = transfer
        .coeffs
        .iter()
        .flat_map(|c| c.chunks_exact(per))
        .collect();
    let own: Vec<[f64; 3]> = env.lights().iter().map(|l| l.irradiance).collect();
    let light_term = lights.radiance(|k| {
        let (e, j) = lights.slots[k];
        if e == 0 {
            own[j]
        } else {
            [0.0; 3]
        }
    });
    let mut out = Vec::with_capacity(transfer.bands);
    for n in 1..=transfer.bands {
        let sh = env.project(n)?.sh();
        let shaded: Vec<[f64; 3]> = vertices
            .iter()
            .map(|&v| {
                let mut r = crate::shading::shade(&flat[v][..ch * n * n], ch, &sh.coeffs);
                if let Some(t) = &light_term {
                    for c in 0..3 {
                        r[c] += t[v][c];
                    }
                }
                r
            })
            .collect();
        out.push((n, truth.error_of(&shaded)?));
    }
    Ok(Some(out))
}

/// `transfer` cut to its first `bands` bands (per vertex, the first channels·bands² values).
#[must_use]
pub fn truncate(transfer: &Transfer, bands: usize) -> Transfer {
    let ch = transfer.channels.max(1);
    let (from, to) = (ch * transfer.bands * transfer.bands, ch * bands * bands);
    if to >= from {
        return transfer.clone();
    }
    Transfer {
        bands,
        coeffs: transfer
            .coeffs
            .iter()
            .map(|c| {
                c.chunks_exact(from)
                    .flat_map(|v| &v[..to])
                    .copied()
                    .collect()
            })
            .collect(),
        ..transfer.clone()
    }
}

/// Bakes `input` into `output`. `progress(done, total)` is called from any thread as vertices
/// finish.
pub fn bake(
    input: &Path,
    output: &Path,
    environments: &[EnvInput],
    opts: &BakeOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BakeReport> {
    opts.validate()?;
    let t0 = Instant::now();
    let environments = &take_lights(environments, &opts.lights)?;
    let asset = scene::asset::read_within(input, opts.root.as_deref())?;
    let scene = scene::import::import(&asset, opts.scene)?;
    check_something_to_bake(&asset, &scene, opts.scene)?;
    let import_time = t0.elapsed();
    let memory = check_memory(&asset, &scene, environments, opts)?;

    let total: usize = scene.placements.iter().map(|p| p.positions.len()).sum();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let t1 = Instant::now();
    let report_progress = |n: usize| {
        let d = done.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n;
        progress(d, total);
    };
    // --bands auto bakes the most bands once; every lower band count is a prefix of it.
    let mut opts = opts.clone();
    if let Some(max) = opts.auto.max_bands {
        opts.transfer.bands = max;
    }
    let budget = Budget::of(&opts);
    let mut adaptive_counts = None;
    let transfer = match (opts.transfer.kind, &opts.auto.samples) {
        (transfer::TransferKind::Shadowed, Some(a)) => {
            let a = &AdaptiveOptions {
                tolerance: budget.samples,
                ..*a
            };
            let envs: Vec<env::ShRgb> = environments
                .iter()
                .map(|e| e.project(opts.transfer.bands).map(|x| x.sh()))
                .collect::<Result<_>>()?;
            let baked = adaptive::bake_adaptive(&scene, &opts.transfer, a, &envs, &report_progress);
            adaptive_counts = Some((baked.samples, baked.unconverged));
            baked.transfer
        }
        // Interreflected bounces weight every stored hit by 1/N: one N for all vertices.
        (transfer::TransferKind::Interreflected, Some(_)) => {
            return Err(Error::unsupported(
                input,
                "--samples auto needs --transfer shadowed (interreflected bakes use one sample \
                 count for every vertex)",
            ))
        }
        // Bounced light carries the albedo of the surfaces it bounced from (spec eq. 11–14).
        (transfer::TransferKind::Interreflected, None) => {
            let albedo = scene::albedo::scene_albedo(&asset, &scene)?;
            transfer::bake_interreflected(
                &scene,
                Some((&albedo).into()),
                &opts.transfer,
                &report_progress,
            )
        }
        // Unshadowed transfer is exact and traces no rays, auto or not.
        _ => transfer::bake(&scene, &opts.transfer, &report_progress),
    };
    let transfer_time = t1.elapsed();

    let mut choices = Choices::fixed(&opts, total as u64, &transfer);
    if let Some((counts, unconverged)) = adaptive_counts {
        choices.samples = SampleStats::from_counts(&counts);
        choices.samples_auto = true;
        choices.unconverged_vertices = unconverged;
        // The extension's `samples`: the most rays behind any vertex's value.
        opts.transfer.samples = choices.samples.max as usize;
    }
    let lights = bake_lights(&scene, environments, &opts);
    // What the automatic choices cost against the lighting itself, beside what they measure.
    let truth = if opts.auto.max_bands.is_some() || opts.auto.samples.is_some() {
        truth_check(&scene, &transfer, environments, &lights, opts.transfer.seed)?
    } else {
        None
    };
    choices.bands.truth.clone_from(&truth);
    let transfer = if opts.auto.max_bands.is_some() {
        choices.bands = choose_bands(&transfer, environments, &lights, budget.bands)?;
        choices.bands.truth = truth;
        opts.transfer.bands = choices.bands.bands;
        truncate(&transfer, choices.bands.bands)
    } else {
        transfer
    };

    let finished = finish(
        &asset,
        &scene,
        &transfer,
        &lights,
        environments,
        &opts,
        output,
    )?;
    Ok(BakeReport {
        placements: scene.placements.len(),
        vertices: total,
        triangles: scene.placements.iter().map(|p| p.triangles.len()).sum(),
        skipped: scene.skipped,
        rays: transfer.rays,
        light_rays: finished.light_rays,
        interreflection: transfer.interreflection.clone(),
        channels: transfer.channels,
        import_time,
        transfer_time,
        project_time: finished.project_time,
        lights_time: finished.lights_time,
        write_time: finished.write_time,
        write: finished.write,
        memory,
        quantization: finished.quantization,
        choices,
        lights: finished.lights,
    })
}

/// What [`finish`] measured and wrote.
#[derive(Debug, Clone)]
pub struct Finished {
    pub project_time: Duration,
    /// Time spent on the baked lights' transfer ([`transfer::sun`]).
    pub lights_time: Duration,
    pub write_time: Duration,
    pub write: WriteSummary,
    pub quantization: QuantizeReport,
    /// Rays traced for the baked lights.
    pub light_rays: u64,
    /// Per environment, the lights taken out of it.
    pub lights: Vec<Vec<extension::Light>>,
}

/// The lights of a bake in "baked" mode: which (environment, light) each value stored after
/// the coefficients is, and its transfer t per placement and vertex ([`transfer::sun::bake`];
/// spec eq. 24). Empty in "light" mode or without lights.
#[derive(Debug, Clone, Default)]
pub struct BakedLights {
    /// (environment, light) of each stored value, environments in order.
    pub slots: Vec<(usize, usize)>,
    /// `values[k][p][v]`: t of slot k at vertex v of placement p.
    pub values: Vec<Vec<Vec<f32>>>,
    /// Rays traced for them, and the time it took.
    pub rays: u64,
    pub time: Duration,
}

impl BakedLights {
    /// Per vertex (placements in order, flattened), the light term Σ_k E_k·t_k of `env`'s own
    /// lights (spec eq. 25), E_k from `irradiance(k)`, or `None` without baked lights.
    fn radiance(&self, irradiance: impl Fn(usize) -> [f64; 3]) -> Option<Vec<[f64; 3]>> {
        let first = self.values.first()?;
        let total: usize = first.iter().map(Vec::len).sum();
        let mut out = vec![[0.0; 3]; total];
        for (k, per_placement) in self.values.iter().enumerate() {
            let e = irradiance(k);
            for (o, &t) in out.iter_mut().zip(per_placement.iter().flatten()) {
                for c in 0..3 {
                    o[c] += e[c] * f64::from(t);
                }
            }
        }
        Some(out)
    }
}

/// Bakes the transfer of every light taken out of `environments` when `opts.lights.mode` is
/// "baked", for `scene`. Visibility follows the transfer kind: an unshadowed bake has
/// unshadowed lights.
#[must_use]
pub fn bake_lights(scene: &Scene, environments: &[EnvInput], opts: &BakeOptions) -> BakedLights {
    let t0 = Instant::now();
    if opts.lights.mode != extension::LightsMode::Baked {
        return BakedLights::default();
    }
    let lights: Vec<(usize, usize, env::lights::Light)> = environments
        .iter()
        .enumerate()
        .flat_map(|(e, input)| {
            input
                .lights()
                .into_iter()
                .enumerate()
                .map(move |(j, l)| (e, j, l))
        })
        .collect();
    let shadowed = opts.transfer.kind != transfer::TransferKind::Unshadowed;
    let values = lights
        .iter()
        .enumerate()
        .map(|(k, (_, _, l))| {
            // Each light its own lattice shifts: the seed and the light's place in the list.
            let seed = opts.transfer.seed.wrapping_add(k as u64);
            transfer::sun::bake(
                scene,
                l.direction,
                l.angular_radius,
                opts.lights.samples,
                seed,
                shadowed,
            )
        })
        .collect();
    let vertices: u64 = scene
        .placements
        .iter()
        .map(|p| p.positions.len() as u64)
        .sum();
    BakedLights {
        slots: lights.iter().map(|&(e, j, _)| (e, j)).collect(),
        values,
        rays: if shadowed {
            vertices * lights.len() as u64 * opts.lights.samples as u64
        } else {
            0
        },
        time: t0.elapsed(),
    }
}

/// The stored values of every vertex: `transfer`'s channels·n² coefficients, then one value
/// per slot of `lights`.
fn with_light_values(transfer: &Transfer, lights: &BakedLights) -> Transfer {
    if lights.slots.is_empty() {
        return transfer.clone();
    }
    let per = transfer.channels.max(1) * transfer.bands * transfer.bands;
    let coeffs = transfer
        .coeffs
        .iter()
        .enumerate()
        .map(|(p, c)| {
            let mut out = Vec::with_capacity(c.len() / per.max(1) * (per + lights.slots.len()));
            for (v, g) in c.chunks_exact(per).enumerate() {
                out.extend_from_slice(g);
                out.extend(lights.values.iter().map(|t| t[p][v]));
            }
            out
        })
        .collect();
    Transfer {
        coeffs,
        ..transfer.clone()
    }
}

/// The last stages of [`bake`]: projects `environments` (their lights already taken out,
/// [`take_lights`]) to `opts.transfer.bands` bands and writes `asset` with `transfer` and the
/// baked `lights` (computed for `scene`, imported from `asset`) to `output`. Shared with
/// [`crate::shard::merge_bake`], which assembles `transfer` from shards.
pub fn finish(
    asset: &SourceAsset,
    scene: &Scene,
    transfer: &Transfer,
    lights: &BakedLights,
    environments: &[EnvInput],
    opts: &BakeOptions,
    output: &Path,
) -> Result<Finished> {
    let t2 = Instant::now();
    let mut envs: Vec<Environment> = environments
        .iter()
        .map(|e| e.project(opts.transfer.bands))
        .collect::<Result<_>>()?;
    for (env, input) in envs.iter_mut().zip(environments) {
        env.lights = input
            .lights()
            .iter()
            .map(|l| extension::Light {
                direction: l.direction.to_array(),
                irradiance: l.irradiance,
                angular_radius: l.angular_radius,
                mode: opts.lights.mode,
                node: None,
            })
            .collect();
    }
    // EXT_lights_image_based has no lights of this kind: its light is the whole map.
    let ibl = match (&opts.ibl, environments.first()) {
        (Some(o), Some(input)) => {
            let full = EnvInput {
                map: input.full_map(),
                lights: Vec::new(),
                ..input.clone()
            };
            let sh = full.project(opts.transfer.bands)?.sh();
            Some(
                env::ibl::build(&full.name, &full.map, full.scale, &sh, full.rotation, o)
                    .map_err(|m| Error::invalid(&full.source, m))?,
            )
        }
        _ => None,
    };
    let project_time = t2.elapsed();

    // Baked lights: one stored value per light of every environment, in environment order.
    let slots = lights.slots.clone();
    let stored = with_light_values(transfer, lights);
    let (lights_time, light_rays) = (lights.time, lights.rays);
    let lights: Vec<Vec<extension::Light>> = envs.iter().map(|e| e.lights.clone()).collect();

    // --quantize: the error each storage costs the shaded result under the baked environments.
    let primitives: Vec<&[f32]> = stored.coeffs.iter().map(Vec::as_slice).collect();
    let irradiances = export::slot_irradiances(&envs, &slots);
    let lighting: Vec<crate::shading::Lighting> = envs
        .iter()
        .zip(&irradiances)
        .map(|(e, l)| crate::shading::Lighting {
            sh: &e.coefficients,
            lights: l,
        })
        .collect();
    let quantization = pack::decide(
        opts.quantize,
        Budget::of(opts).quantize,
        &primitives,
        transfer.bands * transfer.bands * transfer.channels + slots.len(),
        transfer.channels,
        opts.packing,
        &lighting,
    )?;

    let t3 = Instant::now();
    let baked = Baked {
        placements: &scene.placements,
        transfer: &stored,
        kind: opts.transfer.kind,
        samples: match opts.transfer.kind {
            transfer::TransferKind::Unshadowed => 0,
            _ => opts.transfer.samples,
        },
        sampler: (opts.transfer.kind != transfer::TransferKind::Unshadowed)
            .then_some(opts.transfer.sampler),
        importance: match opts.transfer.kind {
            transfer::TransferKind::Unshadowed => None,
            // The bounce pass needs equal-weight hits, so interreflection always uses cosine.
            transfer::TransferKind::Interreflected => Some(transfer::Importance::Cosine),
            transfer::TransferKind::Shadowed => Some(opts.transfer.importance),
        },
        seed: (opts.transfer.kind != transfer::TransferKind::Unshadowed)
            .then_some(opts.transfer.seed),
        environments: envs,
        default_environment: 0,
        light_slots: slots,
        packing: opts.packing,
        engine: opts.engine,
        storage: quantization.chosen,
        in_place: opts.in_place,
        tolerance: opts.tolerance,
    };
    let write = export::write_with_ibl(
        asset,
        &baked,
        ibl.as_ref().map(|l| (l, opts.scene)),
        opts.scene,
        output,
    )?;
    Ok(Finished {
        project_time,
        lights_time,
        write_time: t3.elapsed(),
        write,
        quantization,
        light_rays,
        lights,
    })
}
