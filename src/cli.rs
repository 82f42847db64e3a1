//! Command-line arguments → library calls. The only module that prints.

use clap::{Args, Parser, Subcommand};
use shbake::env;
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
        let scale = env::intensity_scale(self.env_intensity, self.env_exposure);
        if !scale.is_finite() || scale < 0.0 {
            return Err(Error::Usage(
                "--env-intensity and --env-exposure must give a finite, non-negative scale".into(),
            ));
        }
        let mut input = match file {
            None => shbake::bake::EnvInput::default_env(DEFAULT_ENV_SIZE.0, DEFAULT_ENV_SIZE.1),
            Some(path) => {
                let layout = env::LayoutChoice::from_name(&self.env_layout).ok_or_else(|| {
                    Error::Usage(format!(
                        "--env-layout {}: expected auto, equirect, angular, cross or faces",
                        self.env_layout
                    ))
                })?;
                let options = env::LoadOptions {
                    layout,
                    layer: self.env_layer.clone(),
                };
                let (map, report) = env::load_env(path, &options)?;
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
    #[command(flatten)]
    source: EnvSource,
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
    /// How coefficients are stored.
    #[arg(long, value_enum, default_value_t = PackArg::Texcoord)]
    pack: PackArg,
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
    /// Input .gltf or .glb.
    input: PathBuf,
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
        Command::Env(args) => run_env(&args),
        Command::Bake(args) => run_bake(&args, None),
        Command::Merge(args) => run_bake(&args.bake, Some(&args.parts)),
        Command::Inspect { file, json } => {
            let summary = shbake::preview::inspect(&file)?;
            if json {
                let text = serde_json::to_string_pretty(&summary.to_json())
                    .map_err(|e| Error::Internal(e.to_string()))?;
                println!("{text}");
            } else {
                print!("{}", summary.to_text());
            }
            Ok(())
        }
        Command::Render(args) => run_render(&args),
        Command::Accuracy(args) => run_accuracy(&args),
        Command::Samples { dir } => {
            env::default::write_default_samples(&dir)?;
            shbake::samples::write_sample_scene(&dir, "scene")?;
            eprintln!(
                "wrote default_env.hdr, default_env.exr, scene.gltf, scene.bin into {}",
                dir.display()
            );
            Ok(())
        }
    }
}

fn run_env(args: &EnvArgs) -> Result<()> {
    shbake::transfer::check_bands(args.bands)?;
    let input = args.source.input(args.file.as_deref())?;
    let env = input.project(args.bands)?;
    if args.json {
        println!("{}", env_json(&input, &env));
    } else {
        print!("{}", env_table(&input, &env));
    }
    Ok(())
}

/// Stable JSON: keys in fixed order, shortest round-trip numbers.
fn env_json(input: &shbake::bake::EnvInput, env: &shbake::extension::Environment) -> String {
    let coeffs: Vec<serde_json::Value> = env
        .coefficients
        .iter()
        .map(|c| serde_json::json!([c[0], c[1], c[2]]))
        .collect();
    let mut obj = serde_json::Map::new();
    obj.insert("source".into(), env.source.clone().into());
    obj.insert("width".into(), input.map.image.width.into());
    obj.insert("height".into(), input.map.image.height.into());
    obj.insert("layout".into(), input.map.layout.name().into());
    obj.insert("rotation".into(), serde_json::json!(env.rotation));
    obj.insert("scale".into(), input.scale.into());
    obj.insert(
        "window".into(),
        serde_json::to_value(&env.window).unwrap_or_default(),
    );
    obj.insert("basis".into(), shbake::extension::BASIS.into());
    obj.insert("bands".into(), env.bands.into());
    obj.insert("coefficients".into(), coeffs.into());
    serde_json::to_string_pretty(&serde_json::Value::Object(obj)).unwrap_or_default()
}

fn env_table(input: &shbake::bake::EnvInput, env: &shbake::extension::Environment) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let q = env.rotation;
    let window = env.window.as_ref().map_or_else(
        || "no window".to_string(),
        |w| format!("{} window {:.6}", w.kind.name(), w.parameter),
    );
    let _ = writeln!(
        s,
        "{}: {}x{} {}, rotation (x y z w) {} {} {} {}, scale {}, {window}, {} bands",
        env.source,
        input.map.image.width,
        input.map.image.height,
        input.map.layout.name(),
        q[0],
        q[1],
        q[2],
        q[3],
        input.scale,
        env.bands
    );
    let _ = writeln!(
        s,
        "{:>4} {:>3} {:>4} {:>13} {:>13} {:>13}",
        "i", "l", "m", "R", "G", "B"
    );
    for (i, c) in env.coefficients.iter().enumerate() {
        let (l, m) = shbake::math::sh::band_order(i);
        let _ = writeln!(
            s,
            "{i:>4} {l:>3} {m:>4} {:>13.6e} {:>13.6e} {:>13.6e}",
            c[0], c[1], c[2]
        );
    }
    s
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

/// `bake` (whole, or one `--shard`), or `merge` of `parts` when given.
fn run_bake(args: &BakeArgs, parts: Option<&[PathBuf]>) -> Result<()> {
    use shbake::transfer::{TransferKind, TransferOptions};
    let bands = match args.bands {
        Auto::Fixed(n) => n,
        Auto::Auto => args.max_bands,
    };
    let samples = match args.samples {
        Auto::Fixed(n) => n,
        Auto::Auto => args.max_samples,
    };
    let auto = shbake::bake::AutoOptions {
        samples: (args.samples == Auto::Auto).then_some(
            shbake::transfer::adaptive::AdaptiveOptions {
                min_samples: args.min_samples,
                max_samples: args.max_samples,
                tolerance: args.tolerance,
                replicas: shbake::transfer::adaptive::DEFAULT_REPLICAS,
                per_vertex_relative: false,
            },
        ),
        max_bands: (args.bands == Auto::Auto).then_some(bands),
    };
    if let (Some(sampler), Some(_)) = (args.sampler, &auto.samples) {
        if sampler != SamplerArg::Sobol {
            return Err(Error::Usage(format!(
                "--sampler {}: --samples auto always draws progressive Owen-scrambled Sobol' points (it stops each vertex at its own count); drop --sampler or give --sampler sobol",
                sampler.point_set().name()
            )));
        }
    }
    set_threads(args.threads)?;
    let output = match &args.output {
        Some(o) => o.clone(),
        None if args.in_place => args.input.clone(),
        None => {
            let stem = args
                .input
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            args.input.with_file_name(format!("{stem}.baked.glb"))
        }
    };
    let opts = shbake::bake::BakeOptions {
        transfer: TransferOptions {
            kind: match args.transfer {
                TransferArg::Unshadowed => TransferKind::Unshadowed,
                TransferArg::Shadowed => TransferKind::Shadowed,
                TransferArg::Interreflected => TransferKind::Interreflected,
            },
            bands,
            samples,
            seed: args.seed,
            sampler: args.sampler.unwrap_or(SamplerArg::Fibonacci).point_set(),
            importance: match args.importance {
                ImportanceArg::Cosine => shbake::transfer::Importance::Cosine,
                ImportanceArg::Uniform => shbake::transfer::Importance::Uniform,
            },
            bounces: args.bounces,
            tolerance: args.bounce_tolerance,
            skip_clear: true,
        },
        packing: match args.pack {
            PackArg::Texcoord => shbake::pack::Packing::Texcoord,
            PackArg::Custom => shbake::pack::Packing::Custom,
        },
        quantize: {
            use shbake::pack::{QuantizeChoice, Storage};
            match args.quantize {
                QuantizeArg::F32 => QuantizeChoice::Fixed(Storage::F32),
                QuantizeArg::U16 => QuantizeChoice::Fixed(Storage::U16),
                QuantizeArg::U8 => QuantizeChoice::Fixed(Storage::U8),
                QuantizeArg::Auto => QuantizeChoice::Auto,
            }
        },
        tolerance: args.tolerance,
        scene: args.scene,
        in_place: args.in_place,
        max_memory: max_memory(args.max_memory.as_deref())?,
        ibl: args.ibl_compat.then_some(shbake::env::ibl::IblOptions {
            size: args.ibl_size,
        }),
        auto,
    };
    // Options first: a bad option fails before any file is read or folder created.
    opts.validate()?;
    let envs = if args.env.is_empty() {
        vec![args.source.input(None)?]
    } else {
        args.env
            .iter()
            .map(|p| args.source.input(Some(p)))
            .collect::<Result<Vec<_>>>()?
    };
    create_parent(&output)?;
    if let Some(parts) = parts {
        let started = std::time::Instant::now();
        let report = shbake::shard::merge_bake(&args.input, parts, &output, &envs, &opts)?;
        eprint!(
            "{}",
            summary(&args.input, &output, &report, started.elapsed())
        );
        return Ok(());
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} baking [{bar:40}] {pos}/{len} vertices ({eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let started = std::time::Instant::now();
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    if let Some(text) = &args.shard {
        if args.output.is_none() {
            return Err(Error::Usage("--shard needs -o PART.shpart".into()));
        }
        let shard = shbake::shard::Shard::parse(text)?;
        let partial = shbake::shard::bake_partial(&args.input, &opts, shard, &progress);
        bar.finish_and_clear();
        shbake::shard::write(&output, &partial?)?;
        eprintln!(
            "baked shard {text} of {} → {} in {:.2} s",
            args.input.display(),
            output.display(),
            started.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    let report = shbake::bake::bake(&args.input, &output, &envs, &opts, &progress);
    bar.finish_and_clear();
    let report = report?;
    eprint!(
        "{}",
        summary(&args.input, &output, &report, started.elapsed())
    );
    eprint!("{}", choices_summary(&report.choices));
    if let Some(path) = &args.report {
        create_parent(path)?;
        shbake::report::Report::new(&args.input, &opts, &report, args.report_timing).write(path)?;
    }
    Ok(())
}

/// The automatic choices: each band candidate's error and the choice, the sample histogram
/// and the clear-vertex count.
fn choices_summary(c: &shbake::bake::Choices) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    if c.bands.auto {
        let errs: Vec<String> = c
            .bands
            .candidates
            .iter()
            .map(|(n, e)| format!("{n}: {:.3}%", 100.0 * e))
            .collect();
        let _ = writeln!(
            s,
            "bands auto: truncation error of the shaded result per band count {}; held to {:.3}%, chose {} bands.",
            errs.join(", "),
            100.0 * c.bands.tolerance,
            c.bands.bands
        );
        if !c.bands.converged() {
            let _ = writeln!(
                s,
                "warning: bands auto did not converge: no count at least two below --max-bands {} is within {:.3}% of it, so the shaded result may have detail past {} bands and the {} stored are not shown to meet --tolerance; raise --max-bands or --tolerance.",
                c.bands.max_bands,
                100.0 * c.bands.tolerance,
                c.bands.max_bands,
                c.bands.bands,
            );
        }
    }
    let st = &c.samples;
    if c.samples_auto || c.clear_vertices > 0 {
        let hist: Vec<String> = st
            .histogram
            .iter()
            .map(|(b, k)| format!("≤{b}: {k}"))
            .collect();
        let _ = writeln!(
            s,
            "samples{}: {} vertices clear (exact unshadowed, no rays){}; rays per vertex min {} median {} mean {:.1} max {}; histogram {}.",
            if c.samples_auto { " auto" } else { "" },
            c.clear_vertices,
            if c.samples_auto { format!(", {} stopped at --max-samples", c.unconverged_vertices) } else { String::new() },
            st.min, st.median, st.mean, st.max,
            hist.join(", ")
        );
    }
    s
}

/// The one-paragraph summary printed after a bake.
/// The `--max-memory` limit in bytes: the parsed value, `None` for "none", or 3/4 of the RAM
/// that /proc/meminfo reports (no limit where it cannot be read).
fn max_memory(arg: Option<&str>) -> Result<Option<u64>> {
    match arg {
        Some(t) if t.eq_ignore_ascii_case("none") => Ok(None),
        Some(t) => shbake::memory::parse_size(t).map(Some).ok_or_else(|| {
            Error::Usage(format!(
                "--max-memory {t}: expected a size such as 8G, 512M or 1048576, or none"
            ))
        }),
        None => Ok(proc_kib("/proc/meminfo", "MemTotal:").map(|kib| kib * 1024 / 4 * 3)),
    }
}

/// The value in KiB of the line starting with `key` in a /proc file ("VmHWM:   1234 kB").
fn proc_kib(file: &str, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(file).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    line[key.len()..].split_whitespace().next()?.parse().ok()
}

fn summary(
    input: &Path,
    output: &Path,
    r: &shbake::bake::BakeReport,
    elapsed: std::time::Duration,
) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let secs = r.transfer_time.as_secs_f64();
    let mrays = if secs > 0.0 {
        r.rays as f64 / secs / 1e6
    } else {
        0.0
    };
    let _ = writeln!(
        s,
        "baked {} → {}: {} primitive placements, {} vertices, {} triangles; {} rays in {:.2} s ({:.1} Mrays/s); total {:.2} s (import {:.2}, transfer {:.2}, project {:.2}, write {:.2}).",
        input.display(), output.display(), r.placements, r.vertices, r.triangles, r.rays, secs, mrays,
        elapsed.as_secs_f64(), r.import_time.as_secs_f64(), secs, r.project_time.as_secs_f64(), r.write_time.as_secs_f64()
    );
    if let Some(ir) = &r.interreflection {
        let added: Vec<String> = ir
            .bounces
            .iter()
            .map(|b| format!("{:.2e} ({:.2} s)", b.mean_added, b.time.as_secs_f64()))
            .collect();
        let _ = writeln!(
            s,
            "interreflection: {} bounces, stopped by {:?}; mean light added per bounce {}; {} hits kept ({:.1} MB){}.",
            ir.bounces.len().saturating_sub(1),
            ir.stop,
            added.join(", "),
            ir.stored_hits,
            ir.hit_bytes as f64 / 1e6,
            if r.channels == 3 { "; RGB transfer (coloured albedo)" } else { "" },
        );
    }
    let peak = proc_kib("/proc/self/status", "VmHWM:")
        .map(|kib| format!("peak {}, ", shbake::memory::format_size(kib * 1024)))
        .unwrap_or_default();
    let _ = writeln!(s, "memory: {peak}estimated {}.", r.memory.describe());
    if r.write.duplicated_meshes > 0 {
        let _ = writeln!(s, "{} meshes placed by several nodes were duplicated, one per placement (world-space transfer differs).", r.write.duplicated_meshes);
    }
    if r.write.ibl_removed.0 > 0 {
        let (l, i, v) = r.write.ibl_removed;
        let _ = writeln!(s, "re-bake: removed the EXT_lights_image_based output of the earlier bake ({l} light, {i} images, {v} bufferViews).");
    }
    if r.write.shared_meshes > 0 {
        let worst = r.write.shared.iter().map(|m| m.error).fold(0.0, f64::max);
        let _ = writeln!(s, "{} nodes share another node's baked mesh (same transfer; largest shaded-radiance difference {:.3}%), saving {} bytes.", r.write.shared_meshes, worst * 100.0, r.write.bytes_saved);
    }
    if r.write.deindexed_primitives > 0 {
        let _ = writeln!(
            s,
            "{} primitives without NORMAL were unwelded (flat normals, as the glTF spec requires).",
            r.write.deindexed_primitives
        );
    }
    for k in &r.skipped {
        let _ = writeln!(
            s,
            "passed through untouched: mesh {} primitive {} ({})",
            k.mesh, k.primitive, k.mode
        );
    }
    let q = &r.quantization;
    if q.candidates
        .iter()
        .any(|c| c.storage != shbake::pack::Storage::F32)
    {
        let measured: Vec<String> = q
            .candidates
            .iter()
            .map(|c| {
                format!(
                    "{} {} B/vertex {:.3e}",
                    c.storage.name(),
                    c.bytes_per_vertex,
                    c.error
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "quantize: stored {} (relative RMS error of the shaded result, worst environment: {}; tolerance {}).",
            q.chosen.name(),
            measured.join(", "),
            q.tolerance
        );
    }
    for w in &r.write.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    s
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

fn run_render(args: &RenderArgs) -> Result<()> {
    create_parent(&args.output)?;
    let env = match &args.env {
        Some(p) => Some(args.source.input(Some(p))?),
        None => None,
    };
    let opts = shbake::render::Options {
        width: args.width,
        height: args.height,
        exposure: args.exposure,
        ..Default::default()
    };
    shbake::preview::render_file(&args.file, env.as_ref(), &opts, &args.output)?;
    eprintln!("wrote {}", args.output.display());
    Ok(())
}

fn run_accuracy(args: &AccuracyArgs) -> Result<()> {
    use shbake::accuracy::{self, Strategy, SweepOptions};
    shbake::transfer::check_bands(args.bands)?;
    if args.max_bands > shbake::math::sh::MAX_BANDS {
        return Err(Error::Usage(format!(
            "--max-bands {}: must be at most {}",
            args.max_bands,
            shbake::math::sh::MAX_BANDS
        )));
    }
    if args.samples.is_empty() || args.samples.iter().any(|&n| n == 0 || n > 1 << 24) {
        return Err(Error::Usage(
            "--samples: every count must be between 1 and 16777216".into(),
        ));
    }
    if args.reference_samples > 1 << 26 {
        return Err(Error::Usage(
            "--reference-samples: must be at most 67108864".into(),
        ));
    }
    let strategies = if args.strategies.is_empty() {
        Strategy::all()
    } else {
        args.strategies
            .iter()
            .map(|s| {
                Strategy::from_name(s).ok_or_else(|| {
                    Error::Usage(format!(
                        "--strategies {s}: expected SAMPLER+IMPORTANCE with SAMPLER one of \
                         uniform, stratified, fibonacci, sobol and IMPORTANCE cosine or uniform"
                    ))
                })
            })
            .collect::<Result<Vec<_>>>()?
    };
    set_threads(args.threads)?;
    let asset = shbake::scene::asset::read(&args.input)?;
    let scene = shbake::scene::import::import(&asset, args.scene)?;
    let (map, env_name) = match &args.env {
        Some(p) => (
            env::load(p)?,
            p.file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
        ),
        None => (
            env::default::default_env(DEFAULT_ENV_SIZE.0, DEFAULT_ENV_SIZE.1),
            "the default environment".to_string(),
        ),
    };
    let sh = env::project(&map, args.bands, 0.0);
    let opts = SweepOptions {
        bands: args.bands,
        strategies,
        samples: args.samples.clone(),
        reference_samples: args.reference_samples,
        seed: args.seed,
        max_vertices: args.max_vertices,
        max_bands: args.max_bands,
        band_vertices: args.band_vertices,
        ..SweepOptions::default()
    };
    let mut report = accuracy::sweep(&scene, &sh, &map, &opts)?;
    report.asset = args
        .input
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    report.environment = env_name;
    std::fs::create_dir_all(&args.out).map_err(|e| Error::output(&args.out, e.to_string()))?;
    accuracy::write_json(
        &report,
        &args.out.join(format!("{}accuracy.json", args.chart_prefix)),
    )?;
    let charts = shbake::chart::write_charts(&report, &args.out, &args.chart_prefix)?;
    print!("{}", accuracy::table(&report));
    eprintln!(
        "wrote {}accuracy.json and {} charts into {} in {:.1} s",
        args.chart_prefix,
        charts.len(),
        args.out.display(),
        report.seconds
    );
    Ok(())
}
