//! `bake` and `merge`: the arguments mapped to [`BakeOptions`], the output name, then the
//! library's bake (whole or one shard) or merge.

use super::summary::{choices_summary, summary};
use super::{
    create_parent, proc_kib, set_threads, Auto, BakeArgs, ImportanceArg, LightsModeArg, PackArg,
    QuantizeArg,
};
use super::{SamplerArg, TransferArg};
use shbake::bake::{AutoOptions, BakeOptions, EnvInput};
use shbake::transfer::{TransferKind, TransferOptions};
use shbake::{Error, Result};
use std::path::{Path, PathBuf};

/// `bake` (whole, or one `--shard`), or `merge` of `parts` when given.
pub(super) fn run_bake(args: &BakeArgs, parts: Option<&[PathBuf]>) -> Result<()> {
    // Options first: a bad option fails before any file is read or folder created.
    let opts = bake_options(args)?;
    set_threads(args.threads)?;
    let output = output_name(args);
    let envs = environments(args)?;
    create_parent(&output)?;
    match (parts, &args.shard) {
        (Some(parts), _) => merge(args, parts, &output, &envs, &opts),
        (None, Some(shard)) => bake_shard(args, shard, &output, &opts),
        (None, None) => bake_whole(args, &output, &envs, &opts),
    }
}

/// The library's options for the arguments, validated.
///
/// # Errors
/// [`Error::Usage`] for `--sampler` other than sobol with `--samples auto`, an unreadable
/// `--max-memory`, or any option [`BakeOptions::validate`] refuses.
fn bake_options(args: &BakeArgs) -> Result<BakeOptions> {
    use shbake::pack::{Packing, QuantizeChoice, Storage};
    let bands = match args.bands {
        Auto::Fixed(n) => n,
        Auto::Auto => args.max_bands,
    };
    let auto = auto_options(args, bands)?;
    let engine = args.engine.engine();
    let opts = BakeOptions {
        transfer: transfer_options(args, bands),
        packing: match args.pack {
            Some(PackArg::Texcoord) => Packing::Texcoord,
            Some(PackArg::Custom) => Packing::Custom,
            None => engine.packing(),
        },
        engine,
        quantize: match args.quantize {
            QuantizeArg::F32 => QuantizeChoice::Fixed(Storage::F32),
            QuantizeArg::U16 => QuantizeChoice::Fixed(Storage::U16),
            QuantizeArg::U8 => QuantizeChoice::Fixed(Storage::U8),
            QuantizeArg::Auto => QuantizeChoice::Auto,
        },
        tolerance: args.tolerance,
        scene: args.scene,
        in_place: args.in_place,
        root: args.root.clone(),
        max_memory: max_memory(args.max_memory.as_deref())?,
        ibl: args.ibl_compat.then_some(shbake::env::ibl::IblOptions {
            size: args.ibl_size,
        }),
        auto,
        lights: shbake::bake::LightOptions {
            choice: args.lights,
            mode: match args.lights_mode {
                LightsModeArg::Light => shbake::extension::LightsMode::Light,
                LightsModeArg::Baked => shbake::extension::LightsMode::Baked,
            },
            samples: args.light_samples,
        },
    };
    opts.validate()?;
    Ok(opts)
}

/// `--samples auto` and `--bands auto` (`bands` is `--max-bands` for the latter); refuses a
/// `--sampler` that the adaptive sampler cannot honour.
fn auto_options(args: &BakeArgs, bands: usize) -> Result<AutoOptions> {
    let auto = AutoOptions {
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
    Ok(auto)
}

/// The transfer options (`--samples auto` starts from `--max-samples`).
fn transfer_options(args: &BakeArgs, bands: usize) -> TransferOptions {
    TransferOptions {
        kind: match args.transfer {
            TransferArg::Unshadowed => TransferKind::Unshadowed,
            TransferArg::Shadowed => TransferKind::Shadowed,
            TransferArg::Interreflected => TransferKind::Interreflected,
        },
        bands,
        samples: match args.samples {
            Auto::Fixed(n) => n,
            Auto::Auto => args.max_samples,
        },
        seed: args.seed,
        sampler: args.sampler.unwrap_or(SamplerArg::Fibonacci).point_set(),
        importance: match args.importance {
            ImportanceArg::Cosine => shbake::transfer::Importance::Cosine,
            ImportanceArg::Uniform => shbake::transfer::Importance::Uniform,
        },
        bounces: args.bounces,
        tolerance: args.bounce_tolerance,
        skip_clear: true,
    }
}

/// `-o`, else the input itself with `--in-place`, else INPUT_STEM.baked.glb beside the input.
fn output_name(args: &BakeArgs) -> PathBuf {
    match &args.output {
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
    }
}

/// The `--env` maps (the default environment when none is given), read and oriented.
fn environments(args: &BakeArgs) -> Result<Vec<EnvInput>> {
    if args.env.is_empty() {
        Ok(vec![args.source.input(None)?])
    } else {
        args.env
            .iter()
            .map(|p| args.source.input(Some(p)))
            .collect::<Result<Vec<_>>>()
    }
}

/// `merge`: the shards' `parts` combined into the bytes of a single-machine bake.
fn merge(
    args: &BakeArgs,
    parts: &[PathBuf],
    output: &Path,
    envs: &[EnvInput],
    opts: &BakeOptions,
) -> Result<()> {
    let started = std::time::Instant::now();
    let report = shbake::shard::merge_bake(&args.input, parts, output, envs, opts)?;
    eprint!(
        "{}",
        summary(&args.input, output, opts, &report, started.elapsed())
    );
    Ok(())
}

/// The progress bar of a bake, drawn on stderr.
fn progress_bar() -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} baking [{bar:40}] {pos}/{len} vertices ({eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar
}

/// The library's progress callback, moving `bar`.
fn progress_of(bar: &indicatif::ProgressBar) -> impl Fn(usize, usize) + Sync + '_ {
    |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    }
}

/// `bake --shard K/N`: one shard's partial result, written to `-o`.
fn bake_shard(args: &BakeArgs, text: &str, output: &Path, opts: &BakeOptions) -> Result<()> {
    let bar = progress_bar();
    let started = std::time::Instant::now();
    if args.output.is_none() {
        return Err(Error::Usage("--shard needs -o PART.shpart".into()));
    }
    let shard = shbake::shard::Shard::parse(text)?;
    let partial = shbake::shard::bake_partial(&args.input, opts, shard, &progress_of(&bar));
    bar.finish_and_clear();
    shbake::shard::write(output, &partial?)?;
    eprintln!(
        "baked shard {text} of {} → {} in {:.2} s",
        args.input.display(),
        output.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// A whole bake, its summary and, with `--report`, the JSON report.
fn bake_whole(args: &BakeArgs, output: &Path, envs: &[EnvInput], opts: &BakeOptions) -> Result<()> {
    let bar = progress_bar();
    let started = std::time::Instant::now();
    let report = shbake::bake::bake(&args.input, output, envs, opts, &progress_of(&bar));
    bar.finish_and_clear();
    let report = report?;
    eprint!(
        "{}",
        summary(&args.input, output, opts, &report, started.elapsed())
    );
    eprint!("{}", choices_summary(&report.choices));
    if let Some(path) = &args.report {
        create_parent(path)?;
        shbake::report::Report::new(&args.input, opts, &report, args.report_timing).write(path)?;
    }
    Ok(())
}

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
