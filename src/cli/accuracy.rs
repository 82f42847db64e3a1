//! `accuracy`: the strategy and band sweeps of a scene, written as JSON and charts and printed
//! as a table.

use super::{set_threads, AccuracyArgs, DEFAULT_ENV_SIZE};
use shbake::env;
use shbake::{Error, Result};

pub(super) fn run_accuracy(args: &AccuracyArgs) -> Result<()> {
    use shbake::accuracy::{self, Strategy, SweepOptions};
    if args.redraw {
        let report = accuracy::read_json(&args.input)?;
        std::fs::create_dir_all(&args.out).map_err(|e| Error::output(&args.out, e.to_string()))?;
        let charts = shbake::chart::write_charts(&report, &args.out, &args.chart_prefix)?;
        print!("{}", accuracy::table(&report));
        eprintln!("drew {} charts into {}", charts.len(), args.out.display());
        return Ok(());
    }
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
    if args.truth_samples > 1 << 24 {
        return Err(Error::Usage(
            "--truth-samples: must be at most 16777216".into(),
        ));
    }
    if args.reference_samples > 1 << 26 {
        return Err(Error::Usage(
            "--reference-samples: must be at most 67108864".into(),
        ));
    }
    if args.light_samples == 0 || args.light_samples > 1 << 24 {
        return Err(Error::Usage(
            "--light-samples: must be between 1 and 16777216".into(),
        ));
    }
    let lights = match args.lights {
        shbake::bake::LightChoice::Off => 0,
        shbake::bake::LightChoice::Auto => env::lights::AUTO_MAX,
        shbake::bake::LightChoice::Count(n) => n,
    };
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
        truth_samples: args.truth_samples,
        lights,
        light_samples: args.light_samples,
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
