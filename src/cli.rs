//! Command-line arguments → library calls. The only module that prints.

use clap::{Args, Parser, Subcommand};
use shbake::env::{self, EnvMap, ShRgb};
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
    /// Regenerate the project's own sample files (default environment as .hdr/.exr, sample scene).
    Samples {
        /// Output folder.
        #[arg(default_value = "samples")]
        dir: PathBuf,
    },
}

/// Environment selection shared by `env` and `bake`.
#[derive(Debug, Args)]
struct EnvSource {
    /// Rotate the environment about +Y before projecting, in degrees (counter-clockwise seen from above).
    #[arg(long = "rotate-y", default_value_t = 0.0, allow_negative_numbers = true)]
    rotate_y: f64,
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

/// Resolution of the embedded default environment when it is projected.
const DEFAULT_ENV_SIZE: (usize, usize) = (1024, 512);

pub fn run() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Env(args) => run_env(&args),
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

fn check_bands(bands: usize) -> Result<()> {
    if (1..=shbake::math::sh::MAX_BANDS).contains(&bands) {
        Ok(())
    } else {
        Err(Error::Usage(format!(
            "--bands {bands}: must be between 1 and {}",
            shbake::math::sh::MAX_BANDS
        )))
    }
}

/// Loads the map at `file`, or generates the default environment.
fn load_env(file: Option<&Path>) -> Result<(EnvMap, String)> {
    match file {
        Some(path) => Ok((env::load::load(path)?, path.display().to_string())),
        None => Ok((
            env::default::default_env(DEFAULT_ENV_SIZE.0, DEFAULT_ENV_SIZE.1),
            "default".to_string(),
        )),
    }
}

fn run_env(args: &EnvArgs) -> Result<()> {
    check_bands(args.bands)?;
    if !args.source.rotate_y.is_finite() {
        return Err(Error::Usage("--rotate-y must be a finite number".into()));
    }
    let (map, name) = load_env(args.file.as_deref())?;
    let sh = env::project::project(&map, args.bands, args.source.rotate_y);
    if args.json {
        println!("{}", env_json(&name, &map, args.source.rotate_y, &sh));
    } else {
        print!("{}", env_table(&name, &map, args.source.rotate_y, &sh));
    }
    Ok(())
}

/// Stable JSON: keys in fixed order, shortest round-trip numbers.
fn env_json(name: &str, map: &EnvMap, rotate_y: f64, sh: &ShRgb) -> String {
    let coeffs: Vec<serde_json::Value> = sh
        .coeffs
        .iter()
        .map(|c| serde_json::json!([c[0], c[1], c[2]]))
        .collect();
    let mut obj = serde_json::Map::new();
    obj.insert("source".into(), name.into());
    obj.insert("width".into(), map.width.into());
    obj.insert("height".into(), map.height.into());
    obj.insert("rotateY".into(), rotate_y.into());
    obj.insert("basis".into(), shbake::extension::BASIS.into());
    obj.insert("bands".into(), sh.bands.into());
    obj.insert("coefficients".into(), coeffs.into());
    serde_json::to_string_pretty(&serde_json::Value::Object(obj)).unwrap_or_default()
}

fn env_table(name: &str, map: &EnvMap, rotate_y: f64, sh: &ShRgb) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{name}: {}x{} equirectangular, rotated {rotate_y}° about +Y, {} bands",
        map.width, map.height, sh.bands
    );
    let _ = writeln!(s, "{:>4} {:>3} {:>4} {:>13} {:>13} {:>13}", "i", "l", "m", "R", "G", "B");
    for (i, c) in sh.coeffs.iter().enumerate() {
        let (l, m) = shbake::math::sh::band_order(i);
        let _ = writeln!(
            s,
            "{i:>4} {l:>3} {m:>4} {:>13.6e} {:>13.6e} {:>13.6e}",
            c[0], c[1], c[2]
        );
    }
    s
}
