//! The Embree comparison table, the scaling table and the peak-memory table (see README
//! "Performance"). `SHBAKE_BENCH_GEN=10000,100000 SHBAKE_BENCH_REPS=3 cargo bench --bench table`.
//!
//! Environment: `SHBAKE_BENCH_FILES` (`:`-separated glTF/GLB, `-` for none; default the saw and
//! the helmet from ../shared), `SHBAKE_BENCH_GEN` (generated torus-knot triangle counts),
//! `SHBAKE_BENCH_K` (rays per vertex, 256), `SHBAKE_BENCH_THREADS`, `SHBAKE_BENCH_REPS`,
//! `SHBAKE_BENCH_EMBREE=0` (skip Embree), `SHBAKE_BENCH_REFERENCE=0` (skip stock obvhs),
//! `SHBAKE_BENCH_BAKE=0` (skip whole bakes), `SHBAKE_BENCH_SCALING_K` (samples of the
//! scaling-vs-samples table, `-` to skip), `SHBAKE_BENCH_MEMORY=0` (skip `/usr/bin/time -v`),
//! `SHBAKE_BENCH_CHARTS` (directory of the scaling chart, default `target/tmp/charts`),
//! `SHBAKE_BENCH_E2E=0` (skip the end-to-end table), `SHBAKE_BENCH_E2E_VERTICES` (vertices its
//! error sweep measures, 1024).

use shbake::scene::{asset, import};
use shbake_lab::{
    end_to_end, end_to_end_table, memory_table, peak_memory, run, scaling, scaling_table, table,
    BenchOptions, MemoryRow,
};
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
    let list = |name: &str, default: &str| -> Vec<usize> {
        var(name)
            .unwrap_or_else(|| default.into())
            .split(',')
            .filter_map(|s| s.trim().parse().ok())
            .collect()
    };
    let generated = list("SHBAKE_BENCH_GEN", "10000,100000,1000000");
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
        bake: var("SHBAKE_BENCH_BAKE").as_deref() != Some("0"),
        embree_args: shbake_lab::embree_isa_args(shbake::accel::Simd::selected()),
        cli: Some(PathBuf::from(env!("CARGO_BIN_EXE_shbake"))),
    };
    if let Err(e) = shbake::accel::Simd::from_env() {
        eprintln!("bench failed: {e}");
        std::process::exit(1);
    }
    println!(
        "CPU: {} ({}); shbake path: {} (SHBAKE_SIMD to choose); Embree options: {}",
        shbake_lab::cpu_model(),
        shbake_lab::cpu_features(),
        shbake::accel::Simd::selected(),
        if opts.embree_args.is_empty() {
            "native ISA".to_string()
        } else {
            opts.embree_args.join(" ")
        }
    );
    println!();
    let fail = |e: shbake::error::Error| -> ! {
        eprintln!("bench failed: {e}");
        std::process::exit(1);
    };
    let rows = run(&opts, &mut std::io::stderr()).unwrap_or_else(|e| fail(e));
    print!("{}", table(&rows, threads));

    // End to end: rays each strategy needs for 1% error, Embree's time for a plain
    // bake's rays against shbake's whole bake, on the files (not the generated meshes).
    if var("SHBAKE_BENCH_E2E").as_deref() != Some("0") {
        let mut e2e = Vec::new();
        for r in rows.iter().filter(|r| !r.mesh.starts_with("torusknot")) {
            eprintln!("end to end {}", r.mesh);
            let got = end_to_end(
                r,
                0.01,
                threads,
                opts.reps,
                num("SHBAKE_BENCH_E2E_VERTICES", 1024),
            )
            .unwrap_or_else(|e| fail(e));
            e2e.extend(got);
        }
        if !e2e.is_empty() {
            println!();
            print!("{}", end_to_end_table(&e2e));
        }
    }

    // Scaling: every generated mesh at K (vs vertices), the middle one at every K of
    // SHBAKE_BENCH_SCALING_K (vs samples), each at 1 and T threads (vs threads).
    let ks = list("SHBAKE_BENCH_SCALING_K", "64,128,256,512,1024");
    let gen: Vec<_> = rows
        .iter()
        .filter(|r| r.mesh.starts_with("torusknot"))
        .collect();
    if !gen.is_empty() && var("SHBAKE_BENCH_SCALING_K").as_deref() != Some("-") {
        let mut srows = Vec::new();
        let tlist = if threads > 1 {
            vec![1, threads]
        } else {
            vec![1]
        };
        let mid = gen[gen.len().saturating_sub(1) / 2].mesh.clone();
        for r in &gen {
            let scene = asset::read(&r.file)
                .and_then(|a| import::import(&a, None))
                .unwrap_or_else(|e| fail(e));
            let mine: Vec<usize> = if r.mesh == mid {
                ks.clone()
            } else {
                vec![opts.k]
            };
            eprintln!("scaling {} K {:?}", r.mesh, mine);
            let got =
                scaling(&r.mesh, &scene, &mine, &tlist, opts.reps).unwrap_or_else(|e| fail(e));
            srows.extend(got);
        }
        println!();
        print!("{}", scaling_table(&srows));
        let dir = var("SHBAKE_BENCH_CHARTS").map_or_else(
            || Path::new(env!("CARGO_TARGET_TMPDIR")).join("charts"),
            PathBuf::from,
        );
        if let Err(e) = std::fs::create_dir_all(&dir) {
            eprintln!("bench failed: {}: {e}", dir.display());
            std::process::exit(1);
        }
        for p in shbake::chart::write_scaling_chart(&shbake_lab::scaling_sweeps(&srows), &dir)
            .unwrap_or_else(|e| fail(e))
        {
            eprintln!("wrote {}", p.display());
        }
    }

    // Peak memory of the real CLI on each generated mesh (shadowed and unshadowed).
    let time = Path::new("/usr/bin/time");
    if var("SHBAKE_BENCH_MEMORY").as_deref() != Some("0") && time.exists() {
        let exe = Path::new(env!("CARGO_BIN_EXE_shbake"));
        let mut mrows = Vec::new();
        for r in &gen {
            for transfer in ["shadowed", "unshadowed"] {
                let out = opts
                    .work_dir
                    .join(format!("{}.{transfer}.baked.glb", r.mesh));
                let peak = peak_memory(time, exe, &r.file, transfer, opts.k, &out)
                    .unwrap_or_else(|e| fail(e));
                mrows.push(MemoryRow {
                    mesh: r.mesh.clone(),
                    triangles: r.triangles,
                    verts: r.verts,
                    transfer: transfer.into(),
                    samples: opts.k,
                    peak_bytes: peak,
                });
            }
        }
        if !mrows.is_empty() {
            println!();
            print!("{}", memory_table(&mrows));
        }
    }
}
