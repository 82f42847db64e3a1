//! The issue-10 table: `cargo bench --bench table` (release). Environment:
//! `SHBAKE_BENCH_FILES` (`:`-separated glTF paths; default ReciprocatingSaw and DamagedHelmet
//! from ../shared/corpus; `-` for none), `SHBAKE_BENCH_GEN` (comma-separated triangle counts of generated
//! torus knots, default `10000,100000,1000000`), `SHBAKE_BENCH_K` (256), `SHBAKE_BENCH_REPS` (3),
//! `SHBAKE_BENCH_THREADS` (all cores), `SHBAKE_BENCH_EMBREE` (`0` to skip Embree; default: run
//! ../shared/tools/embree_rays/run.sh when present), `SHBAKE_BENCH_REFERENCE` (`0` to skip the
//! stock obvhs traversal).

use shbake::bench::{run, table, BenchOptions};
use std::path::{Path, PathBuf};

fn var(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|s| !s.is_empty())
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let shared = root.join("../shared");
    let files: Vec<PathBuf> = match var("SHBAKE_BENCH_FILES") {
        Some(s) if s == "-" => Vec::new(),
        Some(s) => s.split(':').map(PathBuf::from).collect(),
        None => [
            "ReciprocatingSaw/glTF-Binary/ReciprocatingSaw.glb",
            "DamagedHelmet/glTF-Binary/DamagedHelmet.glb",
        ]
        .iter()
        .map(|m| shared.join("corpus/models").join(m))
        .filter(|p| {
            let ok = p.exists();
            if !ok {
                eprintln!("skipping {}: not found", p.display());
            }
            ok
        })
        .collect(),
    };
    let num =
        |name: &str, default: usize| var(name).and_then(|s| s.parse().ok()).unwrap_or(default);
    let generated = var("SHBAKE_BENCH_GEN")
        .unwrap_or_else(|| "10000,100000,1000000".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let script = shared.join("tools/embree_rays/run.sh");
    let embree =
        (var("SHBAKE_BENCH_EMBREE").as_deref() != Some("0") && script.exists()).then_some(script);
    let threads = num(
        "SHBAKE_BENCH_THREADS",
        std::thread::available_parallelism().map_or(1, |n| n.get()),
    );
    let opts = BenchOptions {
        files,
        generated,
        k: num("SHBAKE_BENCH_K", 256),
        threads,
        reps: num("SHBAKE_BENCH_REPS", 3),
        seed: 0,
        reference: var("SHBAKE_BENCH_REFERENCE").as_deref() != Some("0"),
        embree,
        work_dir: std::env::temp_dir().join("shbake-bench"),
    };
    match run(&opts, &mut std::io::stderr()) {
        Ok(rows) => print!("{}", table(&rows, threads)),
        Err(e) => {
            eprintln!("bench failed: {e}");
            std::process::exit(1);
        }
    }
}
