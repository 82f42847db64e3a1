//! Sharded bakes: shards 0/3, 1/3, 2/3 merged equal the single-machine bake bit for bit, in the
//! Transfer and in the written file; bad shard sets are refused.

use crate::common::tempdir;
use shbake::bake::{self, BakeOptions, EnvInput};
use shbake::pack::Packing;
use shbake::shard::{self, Partial, Shard};
use shbake::transfer::{self, TransferKind, TransferOptions};
use shbake::ErrorClass;
use std::path::{Path, PathBuf};

fn sample(dir: &Path) -> PathBuf {
    shbake::samples::write_sample_scene(dir, "scene").unwrap();
    dir.join("scene.gltf")
}

fn options(kind: TransferKind) -> BakeOptions {
    BakeOptions {
        transfer: TransferOptions {
            kind,
            bands: 3,
            samples: 16,
            seed: 7,
            ..TransferOptions::default()
        },
        packing: Packing::Custom,
        engine: shbake::pack::Engine::Any,
        quantize: Default::default(),
        tolerance: shbake::bake::DEFAULT_TOLERANCE,
        scene: None,
        in_place: false,
        root: None,
        max_memory: None,
        ibl: None,
        auto: Default::default(),
        lights: Default::default(),
    }
}

fn partials(input: &Path, opts: &BakeOptions, n: usize) -> Vec<Partial> {
    (0..n)
        .map(|k| shard::bake_partial(input, opts, Shard { k, n }, &|_, _| {}).unwrap())
        .collect()
}

#[test]
fn merged_shards_equal_full_bake_bit_for_bit() {
    let dir = tempdir();
    let input = sample(dir.path());
    for kind in [TransferKind::Shadowed, TransferKind::Unshadowed] {
        let opts = options(kind);
        let asset = shbake::scene::asset::read(&input).unwrap();
        let scene = shbake::scene::import::import(&asset, None).unwrap();
        let full = transfer::bake(&scene, &opts.transfer, &|_| {});
        assert!(full.coeffs.iter().flatten().any(|&v| v != 0.0));

        // Through the file format, and in a shuffled order.
        let mut parts = partials(&input, &opts, 3);
        for (k, p) in parts.iter().enumerate() {
            let path = dir.path().join(format!("part{k}.shpart"));
            shard::write(&path, p).unwrap();
            assert_eq!(&shard::read(&path).unwrap(), p);
        }
        parts.rotate_left(1);
        // Each shard alone is incomplete: it holds about a third of the vertices.
        let total: usize = scene.placements.iter().map(|p| p.positions.len()).sum();
        assert!(parts[0].values.len() < total * 9 / 2);
        let merged = shard::merge_for(&scene, &opts.transfer, &parts).unwrap();
        assert_eq!(merged.coeffs.len(), full.coeffs.len());
        for (a, b) in merged.coeffs.iter().zip(&full.coeffs) {
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(a), bits(b), "{kind:?}");
        }
        // The partial format does not carry the clear-vertex count; all else equal.
        let merged = shbake::transfer::Transfer {
            clear_vertices: full.clear_vertices,
            ..merged
        };
        assert_eq!(merged, full, "{kind:?}");
        if kind == TransferKind::Shadowed {
            assert_eq!(merged.rays, full.rays);
            assert!(full.rays > 0);
        }

        // Written output: identical bytes.
        let envs = [EnvInput::default_env(32, 16)];
        let out_full = dir.path().join(format!("full-{}.glb", kind.name()));
        let out_merged = dir.path().join(format!("merged-{}.glb", kind.name()));
        bake::bake(&input, &out_full, &envs, &opts, &|_, _| {}).unwrap();
        let part_paths: Vec<PathBuf> = (0..3)
            .map(|k| dir.path().join(format!("part{k}.shpart")))
            .collect();
        let report = shard::merge_bake(&input, &part_paths, &out_merged, &envs, &opts).unwrap();
        assert_eq!(report.vertices, total);
        let a = std::fs::read(&out_full).unwrap();
        let b = std::fs::read(&out_merged).unwrap();
        assert!(a == b, "{kind:?}: merged file differs from the full bake");
    }
}

#[test]
fn bad_shard_sets_are_refused() {
    let dir = tempdir();
    let input = sample(dir.path());
    let opts = options(TransferKind::Unshadowed);
    let parts = partials(&input, &opts, 3);
    let usage = |r: shbake::Result<transfer::Transfer>| {
        let e = r.unwrap_err();
        assert_eq!(e.class(), ErrorClass::Usage, "{e}");
        e.to_string()
    };
    // Missing shard.
    let m = usage(shard::merge(&parts[..2]));
    assert!(m.contains("missing shard(s) 2/3"), "{m}");
    // Duplicated shard.
    let m = usage(shard::merge(&[
        parts[0].clone(),
        parts[1].clone(),
        parts[1].clone(),
        parts[2].clone(),
    ]));
    assert!(m.contains("1/3 is given more than once"), "{m}");
    // Mismatched options between shards.
    let mut other = options(TransferKind::Unshadowed);
    other.transfer.seed = 8;
    let odd = shard::bake_partial(&input, &other, Shard { k: 1, n: 3 }, &|_, _| {}).unwrap();
    let m = usage(shard::merge(&[parts[0].clone(), odd, parts[2].clone()]));
    assert!(m.contains("different transfer options"), "{m}");
    // Shards agree with each other but not with the merge's options.
    let asset = shbake::scene::asset::read(&input).unwrap();
    let scene = shbake::scene::import::import(&asset, None).unwrap();
    let m = usage(shard::merge_for(&scene, &other.transfer, &parts));
    assert!(m.contains("seed 7") && m.contains("8"), "{m}");
    // Different shard counts.
    let two = partials(&input, &opts, 2);
    let m = usage(shard::merge(&[parts[0].clone(), two[1].clone()]));
    assert!(m.contains("shard count"), "{m}");
    // A different scene.
    let mut moved = parts.clone();
    moved[1].digest ^= 1;
    let m = usage(shard::merge(&moved));
    assert!(m.contains("different scene"), "{m}");
    // Interreflected cannot be sharded.
    let e = shard::bake_partial(
        &input,
        &options(TransferKind::Interreflected),
        Shard { k: 0, n: 2 },
        &|_, _| {},
    )
    .unwrap_err();
    assert_eq!(e.class(), ErrorClass::Usage);
    assert!(e.to_string().contains("interreflection"), "{e}");
}

#[test]
fn shard_parsing_and_file_errors() {
    assert_eq!(Shard::parse("2/5").unwrap(), Shard { k: 2, n: 5 });
    for bad in ["3/3", "1/0", "x/2", "1", "-1/2", "1/2/3"] {
        let e = Shard::parse(bad).unwrap_err();
        assert_eq!(e.class(), ErrorClass::Usage, "{bad}");
    }
    // Counts add up to the total for any n.
    for n in 1..6 {
        for total in [0_u64, 1, 4, 5, 17] {
            let sum: u64 = (0..n).map(|k| Shard { k, n }.count(total)).sum();
            assert_eq!(sum, total);
        }
    }
    let dir = tempdir();
    let input = sample(dir.path());
    let p = &partials(&input, &options(TransferKind::Unshadowed), 2)[0];
    let bytes = p.to_bytes();
    let path = Path::new("x.shpart");
    // Every truncation is a typed input error, never a panic.
    for cut in [0, 7, 12, 30, bytes.len() - 1] {
        let e = Partial::from_bytes(path, &bytes[..cut]).unwrap_err();
        assert_eq!(e.class(), ErrorClass::Input, "cut {cut}: {e}");
        assert!(e.to_string().contains("x.shpart"), "{e}");
    }
    let mut bad = bytes.clone();
    bad[0] = b'X';
    assert!(Partial::from_bytes(path, &bad).is_err());
}
