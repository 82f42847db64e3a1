//! Command-line arguments → library calls. The only module that prints.

mod accuracy;
mod bake;
mod env;
mod render;
mod summary;

use clap::{Args, Parser, Subcommand};
use shbake::{Error, Result};
use std::path::{Path, PathBuf};

/// Bake spherical-harmonic precomputed radiance transfer into glTF 2.0 assets.
#[derive(Debug, Parser)]
#[command(name = "shbake", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Project an environment map onto SH and print the RGB coefficients.
    Env(EnvArgs),
    /// Bake PRT transfer into a glTF asset.
    Bake(BakeArgs),
    /// Combine `bake --shard K/N` partial results into the bytes a single-machine bake writes
    /// (give the same input and options as the shards).
    Merge(MergeArgs),
    /// Print a stable summary of a baked asset (usable as a git textconv driver).
    Inspect {
        /// A .gltf or .glb file.
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Render a CPU preview of a baked asset with the shader snippet's math.
    Render(RenderArgs),
    /// Measure error against speed of every sampling strategy (and against band count), write
    /// DIR/accuracy.json and charts (PNG + SVG), print a table.
    Accuracy(AccuracyArgs),
    /// Regenerate the project's own sample files (default environment as .hdr/.exr, sample scene).
    Samples {
        /// Output folder.
        #[arg(default_value = "samples")]
        dir: PathBuf,
    },
}

/// How environment maps are read and oriented; shared by `env`, `bake` and `render`.
#[derive(Debug, Args)]
struct EnvSource {
    /// Rotate the environment about +Y before projecting, degrees (counter-clockwise seen from
    /// above); a shorthand for --env-rotate 0,DEGREES,0.
    #[arg(long = "rotate-y", allow_negative_numbers = true, conflicts_with_all = ["env_rotate", "env_rotate_quat"])]
    rotate_y: Option<f64>,
    /// Rotate the environment by RX,RY,RZ degrees about glTF's X, Y, Z axes (right-handed,
    /// applied X then Y then Z).
    #[arg(
        long = "env-rotate",
        value_name = "RX,RY,RZ",
        allow_hyphen_values = true,
        conflicts_with = "env_rotate_quat"
    )]
    env_rotate: Option<String>,
    /// Rotate the environment by the unit quaternion X,Y,Z,W (glTF axes).
    #[arg(
        long = "env-rotate-quat",
        value_name = "X,Y,Z,W",
        allow_hyphen_values = true
    )]
    env_rotate_quat: Option<String>,
    /// Map layout: auto (from the aspect ratio and OpenEXR's envmap attribute), equirect,
    /// angular, cross (horizontal or vertical by aspect ratio), faces (a six-face strip).
    #[arg(long = "env-layout", default_value = "auto")]
    env_layout: String,
    /// OpenEXR layer to read (default: the first with R, G, B channels).
    #[arg(long = "env-layer")]
    env_layer: Option<String>,
    /// Linear radiance scale.
    #[arg(long = "env-intensity", default_value_t = 1.0)]
    env_intensity: f64,
    /// Exposure in stops (radiance × 2^EV).
    #[arg(
        long = "env-exposure",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    env_exposure: f64,
    /// Deringing window (Sloan 2017): none, hann, lanczos, gauss or sloan; the weakest window of
    /// that kind that makes the reconstruction non-negative is applied and recorded.
    #[arg(long, default_value = "none")]
    window: String,
}

/// Parses `N` comma-separated finite numbers of option `flag`.
fn numbers<const N: usize>(flag: &str, text: &str) -> Result<[f64; N]> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let bad = || {
        Error::Usage(format!(
            "{flag} {text}: expected {N} comma-separated numbers"
        ))
    };
    if parts.len() != N {
        return Err(bad());
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(bad)?;
    }
    Ok(out)
}

impl EnvSource {
    /// The first option given that changes how a map is read or lit (`None`: all defaults).
    fn first_given(&self) -> Option<&'static str> {
        [
            (self.rotate_y.is_some(), "--rotate-y"),
            (self.env_rotate.is_some(), "--env-rotate"),
            (self.env_rotate_quat.is_some(), "--env-rotate-quat"),
            (self.env_layout != "auto", "--env-layout"),
            (self.env_layer.is_some(), "--env-layer"),
            (self.env_intensity != 1.0, "--env-intensity"),
            (self.env_exposure != 0.0, "--env-exposure"),
            (self.window != "none", "--window"),
        ]
        .into_iter()
        .find_map(|(given, flag)| given.then_some(flag))
    }

    /// The rotation the options ask for (identity when none).
    fn rotation(&self) -> Result<glam::DQuat> {
        if let Some(deg) = self.rotate_y {
            if !deg.is_finite() {
                return Err(Error::Usage("--rotate-y must be a finite number".into()));
            }
            return Ok(shbake::bake::EnvInput::rotation_y(deg));
        }
        if let Some(t) = &self.env_rotate {
            let [x, y, z] = numbers::<3>("--env-rotate", t)?;
            return Ok(shbake::math::rotate::quat_from_euler_xyz_deg(x, y, z));
        }
        if let Some(t) = &self.env_rotate_quat {
            let [x, y, z, w] = numbers::<4>("--env-rotate-quat", t)?;
            let q = glam::DQuat::from_xyzw(x, y, z, w);
            if q.length() < 1e-9 {
                return Err(Error::Usage(format!(
                    "--env-rotate-quat {t}: zero quaternion"
                )));
            }
            return Ok(q.normalize());
        }
        Ok(glam::DQuat::IDENTITY)
    }

    /// The environment at `file` (the embedded default when `None`) as the library's input.
    fn input(&self, file: Option<&Path>) -> Result<shbake::bake::EnvInput> {
        let rotation = self.rotation()?;
        let window =
            shbake::math::window::WindowKind::from_name(&self.window).ok_or_else(|| {
                Error::Usage(format!(
                    "--window {}: expected none, hann, lanczos, gauss or sloan",
                    self.window
                ))
            })?;
        let scale = shbake::env::intensity_scale(self.env_intensity, self.env_exposure);
        if !scale.is_finite() || scale < 0.0 {
            return Err(Error::Usage(
                "--env-intensity and --env-exposure must give a finite, non-negative scale".into(),
            ));
        }
        let mut input = match file {
            None => shbake::bake::EnvInput::default_env(DEFAULT_ENV_SIZE.0, DEFAULT_ENV_SIZE.1),
            Some(path) => {
                let layout =
                    shbake::env::LayoutChoice::from_name(&self.env_layout).ok_or_else(|| {
                        Error::Usage(format!(
                            "--env-layout {}: expected auto, equirect, angular, cross or faces",
                            self.env_layout
                        ))
                    })?;
                let options = shbake::env::LoadOptions {
                    layout,
                    layer: self.env_layer.clone(),
                };
                let (map, report) = shbake::env::load_env(path, &options)?;
                for note in &report.notes {
                    eprintln!("shbake: {}: {note}", path.display());
                }
                let text = |s: Option<&std::ffi::OsStr>| {
                    s.map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default()
                };
                shbake::bake::EnvInput {
                    name: text(path.file_stem()),
                    source: text(path.file_name()),
                    map,
                    rotation: glam::DQuat::IDENTITY,
                    scale: 1.0,
                    window: shbake::math::window::WindowKind::None,
                    lights: Vec::new(),
                }
            }
        };
        input.rotation = rotation;
        input.scale = scale;
        input.window = window;
        Ok(input)
    }
}

#[derive(Debug, Args)]
struct EnvArgs {
    /// Equirectangular .hdr or .exr map; the embedded default environment when absent.
    file: Option<PathBuf>,
    /// Number of SH bands n (n² coefficients).
    #[arg(long, default_value_t = 3)]
    bands: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Also list the map's dominant small sources (a sun, lamps), which SH holds poorly:
    /// `auto` (up to 4), a count N, or `off`.
    /// The coefficients printed are then those of the residual sky.
    #[arg(long, default_value = "off", value_parser = parse_lights)]
    lights: shbake::bake::LightChoice,
    #[command(flatten)]
    source: EnvSource,
}

/// `--lights auto|off|N`.
fn parse_lights(s: &str) -> std::result::Result<shbake::bake::LightChoice, String> {
    use shbake::bake::LightChoice;
    match s {
        "off" | "0" => Ok(LightChoice::Off),
        "auto" => Ok(LightChoice::Auto),
        n => n
            .parse()
            .map(LightChoice::Count)
            .map_err(|_| format!("expected auto, off or a light count, got {n:?}")),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum LightsModeArg {
    /// A KHR_lights_punctual directional light per light: the engine shades and shadows it
    /// (correct when the environment is rotated at run time).
    Light,
    /// One shadowed transfer value per vertex and light, with soft penumbrae (a static sun,
    /// engines without shadow maps).
    Baked,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum TransferArg {
    /// (1/π)·max(n·ω, 0), exact (no rays).
    Unshadowed,
    /// Times ray-traced visibility: every object shadows every other.
    Shadowed,
    /// Shadowed plus light bounced off the scene, coloured by its albedo.
    Interreflected,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PackArg {
    /// VEC2 float TEXCOORD_k sets (Khronos-valid, most widely loaded).
    Texcoord,
    /// VEC4 float _SH_TRANSFER_k attributes (fewer attribute slots).
    Custom,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum EngineArg {
    /// three.js with spec/…/three: texcoord, every set.
    Three,
    /// Babylon.js with spec/…/babylon: texcoord, every set.
    Babylon,
    /// Bevy's stock GltfPlugin: custom (register each _SH_TRANSFER_k).
    Bevy,
    /// Godot 4: texcoord within TEXCOORD_0..7, own sets included.
    Godot,
    /// Unity glTFast: texcoord within TEXCOORD_0..7, own sets included.
    Gltfast,
    /// No engine in particular: texcoord, warnings for every stock loader's limit.
    Any,
}

impl EngineArg {
    fn engine(self) -> shbake::pack::Engine {
        use shbake::pack::Engine;
        match self {
            EngineArg::Three => Engine::Three,
            EngineArg::Babylon => Engine::Babylon,
            EngineArg::Bevy => Engine::Bevy,
            EngineArg::Godot => Engine::Godot,
            EngineArg::Gltfast => Engine::Gltfast,
            EngineArg::Any => Engine::Any,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum QuantizeArg {
    /// FLOAT accessors (exact; the default).
    F32,
    /// Normalized UNSIGNED_SHORT with a per-coefficient scale and offset.
    U16,
    /// Normalized UNSIGNED_BYTE with a per-coefficient scale and offset.
    U8,
    /// The smallest storage whose shaded-result error stays within --tolerance.
    Auto,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum SamplerArg {
    /// Independent uniform points.
    Uniform,
    /// One jittered point per cell of an equal-area grid.
    Stratified,
    /// A randomly shifted Fibonacci lattice.
    Fibonacci,
    /// Owen-scrambled Sobol' (0,2)-sequence.
    Sobol,
}

impl SamplerArg {
    fn point_set(self) -> shbake::math::sequence::PointSet {
        use shbake::math::sequence::PointSet;
        match self {
            SamplerArg::Uniform => PointSet::Uniform,
            SamplerArg::Stratified => PointSet::Stratified,
            SamplerArg::Fibonacci => PointSet::Fibonacci,
            SamplerArg::Sobol => PointSet::Sobol,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ImportanceArg {
    /// Directions with pdf cos θ/π.
    Cosine,
    /// Directions with pdf 1/(2π), weighted by 2·cos θ (shadowed only).
    Uniform,
}

#[derive(Debug, Args)]
struct BakeArgs {
    /// Input .gltf or .glb.
    input: PathBuf,
    /// Environment map (.hdr, .exr, .png, .jpg); repeat to store several (the first is the
    /// default). The embedded default environment when absent.
    #[arg(long = "env")]
    env: Vec<PathBuf>,
    /// Output .gltf (writes a .bin beside it) or .glb; default: INPUT's stem + ".baked.glb"
    /// (INPUT itself with --in-place).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Bake only shard K of N (vertices with index ≡ K mod N) and write a partial result
    /// (`-o PART.shpart`) for `shbake merge`. Not for interreflected transfer.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Allow the output to replace the input file and its buffers (images are never replaced).
    /// The write is atomic: a failure leaves the input as it was.
    #[arg(long = "in-place")]
    in_place: bool,
    /// Refuse to read any buffer or image outside DIR (after `..`, percent-escapes and
    /// symbolic links): for untrusted input. Without it, relative URIs may use `..`.
    #[arg(long, value_name = "DIR")]
    root: Option<PathBuf>,
    /// Transfer kind.
    #[arg(long, value_enum, default_value_t = TransferArg::Shadowed)]
    transfer: TransferArg,
    /// Number of SH bands n (n² coefficients per vertex), or `auto`: bake --max-bands and
    /// store the fewest whose truncation error of the shaded result is below --tolerance.
    #[arg(long, default_value = "3", value_parser = parse_auto)]
    bands: Auto,
    /// Visibility rays per vertex (shadowed transfer), or `auto`: per vertex, until the
    /// estimated standard error of the shaded result is below --tolerance.
    #[arg(long, default_value = "512", value_parser = parse_auto)]
    samples: Auto,
    /// `--samples auto`: rays per vertex of the first round.
    #[arg(long = "min-samples", default_value_t = shbake::transfer::adaptive::DEFAULT_MIN_SAMPLES)]
    min_samples: usize,
    /// `--samples auto`: most rays per vertex.
    #[arg(long = "max-samples", default_value_t = shbake::transfer::adaptive::DEFAULT_MAX_SAMPLES)]
    max_samples: usize,
    /// `--bands auto`: most bands considered.
    #[arg(long = "max-bands", default_value_t = shbake::bake::DEFAULT_MAX_BANDS)]
    max_bands: usize,
    /// Write everything chosen and measured as stable JSON to this file.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Add wall times to --report (under "timing"; makes the report differ between runs).
    #[arg(long = "report-timing")]
    report_timing: bool,
    /// Points each vertex warps to its hemisphere of rays [default: fibonacci, the measured
    /// best, see shbake::transfer::DEFAULT_SAMPLER]. `--samples auto` always draws progressive
    /// sobol points, so it refuses any other --sampler.
    #[arg(long, value_enum)]
    sampler: Option<SamplerArg>,
    /// Hemisphere warp of the rays (interreflected bakes always use cosine).
    #[arg(long, value_enum, default_value_t = ImportanceArg::Cosine)]
    importance: ImportanceArg,
    /// Interreflected: maximum bounces.
    #[arg(long, default_value_t = 3)]
    bounces: usize,
    /// Interreflected: stop early when a bounce adds less than this (per vertex and channel,
    /// under a unit white sky).
    #[arg(long = "bounce-tolerance", default_value_t = 1.0 / 1024.0)]
    bounce_tolerance: f64,
    /// Seed of the per-vertex sample streams.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads (0: one per core). Output is identical for any value.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// glTF scene to bake (default: the asset's default scene).
    #[arg(long)]
    scene: Option<usize>,
    /// The engine that will load the asset: picks the packing and the limits warned about.
    #[arg(long, value_enum, default_value_t = EngineArg::Any)]
    engine: EngineArg,
    /// How coefficients are stored [default: the packing of --engine]. One the engine does not
    /// load is baked as asked, with a warning.
    #[arg(long, value_enum)]
    pack: Option<PackArg>,
    /// Refuse a bake whose estimated peak memory is above this (e.g. 8G, 512M; "none": no
    /// limit). Default: 3/4 of the machine's RAM.
    #[arg(long = "max-memory")]
    max_memory: Option<String>,
    /// Component type of the coefficient accessors (spec eq. 15).
    #[arg(long, value_enum, default_value_t = QuantizeArg::F32)]
    quantize: QuantizeArg,
    /// Error budget of the `auto` choices: relative RMS of the shaded radiance Σ L_i g_i over
    /// the asset's vertices, worst over the environments (0.01 = 1 %).
    #[arg(long, default_value_t = shbake::bake::DEFAULT_TOLERANCE)]
    tolerance: f64,
    /// Also write the first environment as an EXT_lights_image_based light (irradiance
    /// coefficients in its convention, GGX-prefiltered RGBD PNG cube mips) for engines that
    /// only know that extension.
    #[arg(long = "ibl-compat")]
    ibl_compat: bool,
    /// Largest specular cube face size of --ibl-compat (a power of two, 16–1024).
    #[arg(long = "ibl-size", default_value_t = 128, requires = "ibl_compat")]
    ibl_size: usize,
    /// Take each environment's dominant small sources (a sun, lamps), which SH holds poorly,
    /// out of it as directional lights: `auto` (up to 4, by the rule of docs/lights.md), a
    /// count N, or `off` (everything stays in SH).
    #[arg(long, default_value = "auto", value_parser = parse_lights)]
    lights: shbake::bake::LightChoice,
    /// How the lights are rendered.
    #[arg(long = "lights-mode", value_enum, default_value_t = LightsModeArg::Baked)]
    lights_mode: LightsModeArg,
    /// Baked lights: rays per vertex and light over the light's disc.
    #[arg(long = "light-samples", default_value_t = shbake::bake::DEFAULT_LIGHT_SAMPLES)]
    light_samples: usize,
    #[command(flatten)]
    source: EnvSource,
}

/// A count or `auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Auto {
    Auto,
    Fixed(usize),
}

fn parse_auto(text: &str) -> std::result::Result<Auto, String> {
    if text == "auto" {
        return Ok(Auto::Auto);
    }
    text.parse::<usize>()
        .map(Auto::Fixed)
        .map_err(|_| format!("expected a non-negative integer or `auto`, got `{text}`"))
}

#[derive(Debug, Args)]
struct MergeArgs {
    /// Partial results of every shard, in any order.
    #[arg(long = "part", required = true, num_args = 1..)]
    parts: Vec<PathBuf>,
    /// The bake options the shards were made with (input, transfer, bands, samples, seed,
    /// environment, packing, output).
    #[command(flatten)]
    bake: BakeArgs,
}

#[derive(Debug, Args)]
struct RenderArgs {
    /// A baked .gltf or .glb.
    file: PathBuf,
    /// Light with this map instead of the environment stored in the asset.
    #[arg(long = "env")]
    env: Option<PathBuf>,
    /// Output PNG.
    #[arg(short, long, default_value = "preview.png")]
    output: PathBuf,
    #[arg(long, default_value_t = 640)]
    width: u32,
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Exposure multiplier before ACES tone mapping.
    #[arg(long, default_value_t = 1.0)]
    exposure: f32,
    #[command(flatten)]
    source: EnvSource,
}

#[derive(Debug, Args)]
struct AccuracyArgs {
    /// Input .gltf or .glb (with --redraw: an accuracy.json of an earlier run).
    input: PathBuf,
    /// Measure nothing: draw the charts of the accuracy.json given as INPUT into --out (with
    /// --chart-prefix) and print its table.
    #[arg(long)]
    redraw: bool,
    /// Equirectangular environment map (.hdr, .exr, .png, .jpg); the embedded default when absent.
    #[arg(long)]
    env: Option<PathBuf>,
    /// SH bands of the strategy sweep.
    #[arg(long, default_value_t = 3)]
    bands: usize,
    /// Rays per vertex to measure, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = shbake::accuracy::DEFAULT_SAMPLES)]
    samples: Vec<usize>,
    /// Rays per vertex of each of the two reference bakes (0: 4 × the largest --samples).
    #[arg(long = "reference-samples", default_value_t = 0)]
    reference_samples: usize,
    /// Strategies SAMPLER+IMPORTANCE, comma-separated (default: every combination).
    #[arg(long, value_delimiter = ',')]
    strategies: Vec<String>,
    /// Output folder for accuracy.json and the charts.
    #[arg(long, default_value = "accuracy")]
    out: PathBuf,
    /// Prefix of the chart file names.
    #[arg(long = "chart-prefix", default_value = "")]
    chart_prefix: String,
    /// Band sweep up to this many bands (0: skip it).
    #[arg(long = "max-bands", default_value_t = 8)]
    max_bands: usize,
    /// Vertices of the band sweep's brute-force reference.
    #[arg(long = "band-vertices", default_value_t = 96)]
    band_vertices: usize,
    /// Directions per technique and vertex of the band sweep's ground truth (the lighting
    /// itself over the full map, by multiple importance sampling; 0: skip it).
    #[arg(long = "truth-samples", default_value_t = shbake::transfer::truth::DEFAULT_TRUTH_SAMPLES)]
    truth_samples: usize,
    /// The band sweep's second curve against the ground truth: the map's small bright sources
    /// taken out as `bake --lights` takes them (`auto`, a count N, or `off` to skip the curve),
    /// the residual in SH and the lights' shadowed disc transfer added.
    #[arg(long, default_value = "auto", value_parser = parse_lights)]
    lights: shbake::bake::LightChoice,
    /// Rays per vertex and light over the light's disc (as `bake --light-samples`).
    #[arg(long = "light-samples", default_value_t = shbake::bake::DEFAULT_LIGHT_SAMPLES)]
    light_samples: usize,
    /// Measure at most this many vertices (every k-th; 0: all). The whole scene still occludes.
    #[arg(long = "vertices", default_value_t = 0)]
    max_vertices: usize,
    /// Seed of the measured bakes.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// glTF scene (default: the asset's default scene).
    #[arg(long)]
    scene: Option<usize>,
}

/// Resolution of the embedded default environment when it is projected.
const DEFAULT_ENV_SIZE: (usize, usize) = (1024, 512);

pub fn run() -> Result<()> {
    let cli = Cli::parse();
    // An unusable SHBAKE_SIMD is refused before any work, not silently replaced.
    shbake::accel::Simd::from_env()?;
    match cli.command {
        Command::Env(args) => env::run_env(&args),
        Command::Bake(args) => bake::run_bake(&args, None),
        Command::Merge(args) => bake::run_bake(&args.bake, Some(&args.parts)),
        Command::Inspect { file, json } => {
            let summary = shbake::preview::inspect(&file)?;
            if json {
                let text = serde_json::to_string_pretty(&summary.to_json())
                    .map_err(|e| Error::Internal(e.to_string()))?;
                println!("{text}");
            } else {
                print!("{}", summary.to_text());
            }
            if summary.orphans.is_empty() {
                return Ok(());
            }
            // After the full report: coefficient sets nobody can interpret are an input fault.
            let list: Vec<String> = summary.orphans.iter().map(|o| o.describe()).collect();
            Err(Error::invalid(
                &file,
                format!(
                    "coefficient sets without their {} object ({}): a tool dropped the extension; bake again to replace them",
                    shbake::extension::NAME,
                    list.join("; ")
                ),
            ))
        }
        Command::Render(args) => render::run_render(&args),
        Command::Accuracy(args) => accuracy::run_accuracy(&args),
        Command::Samples { dir } => {
            shbake::env::default::write_default_samples(&dir)?;
            shbake::samples::write_sample_scene(&dir, "scene")?;
            eprintln!(
                "wrote default_env.hdr, default_env.exr, scene.gltf, scene.bin into {}",
                dir.display()
            );
            Ok(())
        }
    }
}

fn set_threads(threads: usize) -> Result<()> {
    if threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
            .map_err(|e| Error::Internal(format!("thread pool: {e}")))?;
    }
    Ok(())
}

/// Creates the folder an output file goes into, so `-o out/x.glb` works on a fresh checkout.
fn create_parent(path: &Path) -> Result<()> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).map_err(|e| Error::output(dir, e.to_string()))
        }
        _ => Ok(()),
    }
}

/// The value in KiB of the line starting with `key` in a /proc file ("VmHWM:   1234 kB").
fn proc_kib(file: &str, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(file).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    line[key.len()..].split_whitespace().next()?.parse().ok()
}
