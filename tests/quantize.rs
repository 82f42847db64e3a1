//! Quantized storage (`--quantize`, spec eq. 15): the round trip is within half a step per
//! coefficient, u16 costs less error than u8, `auto` follows the tolerance, quantized outputs
//! validate, re-bakes replace the attributes, constant coefficients (scale 0) are exact, and the
//! bytes do not depend on the thread count. The accessors are decoded here by the test's own
//! reader (normalized integers per glTF 2.0 §3.11), not shbake's.

use crate::common::{read_doc, shbake, tempdir, validate, Doc};
use serde_json::Value;
use shbake::bake::{self, BakeOptions, BakeReport, EnvInput};
use shbake::pack::{self, Packing, QuantizeChoice, Storage};
use shbake::transfer::{TransferKind, TransferOptions};
use std::path::{Path, PathBuf};

/// A smaller cousin of the sample scene (ground, sphere, box, torus shadowing each other), so
/// debug-mode bakes stay quick.
fn sample(dir: &Path) -> PathBuf {
    use glam::Vec3;
    use shbake::samples::{cuboid, plane, sphere, torus};
    let path = dir.join("scene.glb");
    shbake::samples::write_glb(
        &path,
        &[
            ("ground", plane(2.0, 12), [0.8, 0.8, 0.8, 1.0]),
            (
                "sphere",
                sphere(Vec3::new(-0.6, 0.5, 0.3), 0.5, 10),
                [0.9, 0.3, 0.25, 1.0],
            ),
            (
                "box",
                cuboid(Vec3::new(0.35, 0.0, -0.9), Vec3::new(1.05, 0.9, -0.3)),
                [0.3, 0.5, 0.85, 1.0],
            ),
            (
                "torus",
                torus(Vec3::new(0.7, 0.18, 0.8), 0.4, 0.18, 16, 8),
                [0.9, 0.75, 0.3, 1.0],
            ),
        ],
    )
    .unwrap();
    path
}

fn options(
    kind: TransferKind,
    packing: Packing,
    quantize: QuantizeChoice,
    tol: f64,
) -> BakeOptions {
    BakeOptions {
        transfer: TransferOptions {
            kind,
            bands: 3,
            samples: 16,
            seed: 3,
            ..TransferOptions::default()
        },
        packing,
        engine: shbake::pack::Engine::Any,
        quantize,
        tolerance: tol,
        scene: None,
        in_place: false,
        root: None,
        max_memory: None,
        ibl: None,
        auto: Default::default(),
        // The coefficients' storage is what these tests measure; tests/env_lights.rs quantizes a
        // baked light.
        lights: shbake::bake::LightOptions {
            choice: shbake::bake::LightChoice::Off,
            ..Default::default()
        },
    }
}

fn run(input: &Path, out: &Path, opts: &BakeOptions) -> BakeReport {
    bake::bake(
        input,
        out,
        &[EnvInput::default_env(64, 32)],
        opts,
        &|_, _| {},
    )
    .unwrap()
}

/// Splitmix64 → f32 in [lo, hi): test data independent of shbake's generators.
fn uniform(state: &mut u64, lo: f32, hi: f32) -> f32 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    lo + (hi - lo) * ((z >> 40) as f32 / (1u64 << 24) as f32)
}

/// Attribute values of accessor `index` as f32: FLOAT as is, normalized UNSIGNED_SHORT/BYTE as
/// stored/65535 or stored/255 (glTF 2.0 §3.11), honouring byteStride.
fn decode(doc: &Doc, index: usize) -> (usize, Vec<f32>) {
    let acc = &doc.json["accessors"][index];
    let ct = acc["componentType"].as_u64().unwrap();
    if ct == 5126 {
        return doc.floats(index);
    }
    assert_eq!(
        acc["normalized"], true,
        "accessor {index} must be normalized"
    );
    assert!(acc.get("sparse").is_none());
    let comps = match acc["type"].as_str() {
        Some("VEC2") => 2,
        Some("VEC4") => 4,
        t => panic!("accessor {index}: type {t:?}"),
    };
    let size = if ct == 5123 { 2 } else { 1 };
    let count = acc["count"].as_u64().unwrap() as usize;
    let view = &doc.json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
    let buf = &doc.buffers[view["buffer"].as_u64().unwrap() as usize];
    let start = view["byteOffset"].as_u64().unwrap_or(0) as usize
        + acc["byteOffset"].as_u64().unwrap_or(0) as usize;
    let stride = view["byteStride"]
        .as_u64()
        .map_or(comps * size, |s| s as usize);
    assert_eq!(
        stride % 4,
        0,
        "vertex attribute elements must be 4-byte aligned"
    );
    let mut out = Vec::with_capacity(count * comps);
    for e in 0..count {
        for c in 0..comps {
            let o = start + e * stride + c * size;
            out.push(if size == 2 {
                f32::from(u16::from_le_bytes([buf[o], buf[o + 1]])) / 65535.0
            } else {
                f32::from(buf[o]) / 255.0
            });
        }
    }
    (comps, out)
}

/// (values per vertex, vertex-major values dequantized by eq. 15 in f64, quantization record)
/// of primitive (m, p), by the test's own reader.
fn coefficients(doc: &Doc, m: usize, p: usize) -> (usize, Vec<f64>, Option<Value>) {
    let prim = doc.prim(m, p);
    let ext = &prim["extensions"]["EXT_sh_radiance_transfer"];
    let bands = ext["bands"].as_u64().unwrap() as usize;
    let n2 = bands * bands * ext["channels"].as_u64().unwrap_or(1) as usize;
    let attrs: Vec<(usize, Vec<f32>)> = ext["attributes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            decode(
                doc,
                prim["attributes"][a.as_str().unwrap()].as_u64().unwrap() as usize,
            )
        })
        .collect();
    let q = ext.get("quantization").cloned();
    let c = attrs[0].0;
    let vertices = attrs[0].1.len() / c;
    let mut out = Vec::with_capacity(vertices * n2);
    for v in 0..vertices {
        for i in 0..n2 {
            let x = f64::from(attrs[i / c].1[v * c + i % c]);
            out.push(match &q {
                None => x,
                Some(q) => q["offset"][i].as_f64().unwrap() + q["scale"][i].as_f64().unwrap() * x,
            });
        }
    }
    (n2, out, q)
}

#[test]
fn round_trip_is_within_half_a_step_per_coefficient() {
    let mut state = 11;
    let (vertices, n2) = (500, 9);
    // Columns with different ranges, one constant and one spanning zero asymmetrically.
    let coeffs: Vec<f32> = (0..vertices)
        .flat_map(|_| (0..n2).map(|i| i as f32 * 0.1 - 0.3).collect::<Vec<_>>())
        .enumerate()
        .map(|(j, base)| match j % n2 {
            4 => 0.125, // constant column
            i => base + uniform(&mut state, -1.0, 1.0) * (i as f32 + 1.0) * 0.37,
        })
        .collect();
    for storage in [Storage::U16, Storage::U8] {
        let q = pack::quantization(&coeffs, vertices, n2, storage)
            .unwrap()
            .expect("quantized storage has a record");
        assert_eq!((q.offset.len(), q.scale.len()), (n2, n2));
        let levels = f64::from(storage.levels().unwrap());
        let back = q.round_trip(&coeffs);
        let mut worst_fraction: f64 = 0.0;
        for (j, (&g, &b)) in coeffs.iter().zip(&back).enumerate() {
            let i = j % n2;
            // Exact dequantization in f64 of the stored integer, against the spec bound.
            let k = q.quantize_one(i, g);
            assert!(f64::from(k) <= levels);
            let d = (f64::from(g) - q.dequantize_one(i, k)).abs();
            let half_step = q.scale[i] / (2.0 * levels);
            // f64 rounding of (g − o)/s·levels and o + s·k/levels: a few ulps of the operands.
            let slack = 8.0 * f64::EPSILON * (f64::from(g).abs() + q.offset[i].abs() + q.scale[i]);
            assert!(
                d <= half_step + slack,
                "{storage:?} coefficient {i}: |g − ĝ| = {d:e} > scale/2/levels = {half_step:e}"
            );
            if q.scale[i] > 0.0 {
                worst_fraction = worst_fraction.max(d / half_step);
            }
            // The f32 round trip (what a reader holds) adds at most f32 rounding of the result.
            let df = (f64::from(g) - f64::from(b)).abs();
            assert!(df <= half_step + slack + f64::from(b.abs()) * f64::from(f32::EPSILON));
        }
        // Random data reach close to the bound: the check is not vacuous.
        assert!(worst_fraction > 0.9, "{storage:?}: worst {worst_fraction}");
        // Minimum and maximum of every column are represented exactly (q = 0 and q = 1).
        for i in 0..n2 {
            let col = coeffs.iter().skip(i).step_by(n2).map(|&g| f64::from(g));
            let (lo, hi) = col.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), g| {
                (l.min(g), h.max(g))
            });
            assert_eq!(q.offset[i], lo);
            assert_eq!(q.offset[i] + q.scale[i], hi);
        }
        // The constant column: scale 0, stored 0, read back exactly.
        assert_eq!(q.scale[4], 0.0);
        assert!(coeffs
            .iter()
            .skip(4)
            .step_by(n2)
            .all(|&g| q.quantize_one(4, g) == 0));
        assert!(back.iter().skip(4).step_by(n2).all(|&b| b == 0.125));
    }
}

#[test]
fn u16_costs_less_error_than_u8_and_auto_follows_the_tolerance() {
    let dir = tempdir();
    let input = sample(dir.path());
    let out = dir.path().join("o.glb");
    let auto = |packing, tol| {
        run(
            &input,
            &out,
            &options(TransferKind::Shadowed, packing, QuantizeChoice::Auto, tol),
        )
        .quantization
    };
    let r = auto(Packing::Custom, 0.5);
    let err = |s: Storage| r.candidates.iter().find(|c| c.storage == s).unwrap().error;
    let (e8, e16, e32) = (err(Storage::U8), err(Storage::U16), err(Storage::F32));
    eprintln!("sample scene, 3 bands, custom: relative RMS u8 {e8:.3e}, u16 {e16:.3e}");
    assert_eq!(e32, 0.0);
    assert!(e16 > 0.0 && e16 < e8, "u16 {e16} vs u8 {e8}");
    // 257× more levels: the error shrinks by about that much (rounding noise ∝ step).
    assert!(e16 < e8 / 50.0, "u16 {e16} vs u8 {e8}");
    assert!(e8 < 0.05, "u8 error {e8} is implausibly large");
    // Loose tolerance: u8 (VEC4 of u8 = 4 bytes, a quarter of f32).
    assert_eq!(r.chosen, Storage::U8);
    let bpv = |s: Storage| {
        r.candidates
            .iter()
            .find(|c| c.storage == s)
            .unwrap()
            .bytes_per_vertex
    };
    assert_eq!(
        (bpv(Storage::U8), bpv(Storage::U16), bpv(Storage::F32)),
        (12, 24, 48)
    );
    let doc = read_doc(&out);
    for (m, p) in doc.baked_primitives() {
        let q = &doc.prim(m, p)["extensions"]["EXT_sh_radiance_transfer"]["quantization"];
        assert_eq!(q["componentType"], 5121);
    }
    // Between the two errors: u16. Tighter than u16's error: f32.
    assert_eq!(
        auto(Packing::Custom, (e8 * e16).sqrt()).chosen,
        Storage::U16
    );
    let tight = auto(Packing::Custom, e16 / 2.0);
    assert_eq!(tight.chosen, Storage::F32);
    let doc = read_doc(&out);
    for (m, p) in doc.baked_primitives() {
        assert!(doc.prim(m, p)["extensions"]["EXT_sh_radiance_transfer"]
            .get("quantization")
            .is_none());
    }
    // "texcoord": a VEC2 of u8 is padded to 4 bytes, as large as u16, so auto keeps u16.
    let t = auto(Packing::Texcoord, 0.5);
    assert_eq!(t.chosen, Storage::U16);
    let c8 = t
        .candidates
        .iter()
        .find(|c| c.storage == Storage::U8)
        .unwrap();
    let c16 = t
        .candidates
        .iter()
        .find(|c| c.storage == Storage::U16)
        .unwrap();
    assert_eq!((c8.bytes_per_vertex, c16.bytes_per_vertex), (20, 20));
    // The measured error is the file's: the shaded radiance of what a reader decodes.
    let doc = read_doc(&out);
    let fixed16 = run(
        &input,
        &dir.path().join("f.glb"),
        &options(
            TransferKind::Shadowed,
            Packing::Custom,
            QuantizeChoice::Fixed(Storage::U16),
            0.0,
        ),
    );
    assert!((fixed16.quantization.chosen().unwrap().error - e16).abs() <= 1e-12 * e16.max(1e-30));
    drop(doc);
}

/// The error [`shbake::shading::radiance_error`] reports is the closed form for a one-coefficient
/// environment: only L_0 lit, so r(v) = L_0 g_0(v).
#[test]
fn radiance_error_matches_a_closed_form() {
    use shbake::shading::Lighting;
    let env = [[2.0, 1.0, 0.5], [0.0; 3], [0.0; 3], [0.0; 3]];
    let a = [1.0f32, 5.0, 5.0, 5.0, 3.0, -7.0, 0.0, 0.0];
    let b = [1.5f32, -5.0, 5.0, 5.0, 2.0, -7.0, 9.0, 0.0];
    let s = shbake::shading::radiance_error(&a, &b, 4, 1, Lighting::sh(&env)).unwrap();
    let l2 = 4.0 + 1.0 + 0.25;
    assert!((s.error2 - l2 * (0.25 + 1.0)).abs() < 1e-12);
    assert!((s.reference2 - l2 * (1.0 + 9.0)).abs() < 1e-12);
    assert!((s.relative_rms() - (1.25f64 / 10.0).sqrt()).abs() < 1e-12);
    // RGB transfer (eq. 13): value 3i + c of channel c.
    let rgb_a = [1.0f32, 2.0, 3.0, 0.0, 0.0, 0.0];
    let rgb_b = [1.0f32, 2.0, 4.0, 9.0, 9.0, 9.0];
    let s = shbake::shading::radiance_error(&rgb_a, &rgb_b, 6, 3, Lighting::sh(&env)).unwrap();
    assert!((s.error2 - 0.25).abs() < 1e-12, "{s:?}");
    assert!((s.reference2 - (4.0 + 4.0 + 2.25)).abs() < 1e-12, "{s:?}");
    assert!(shbake::shading::radiance_error(&a, &b[..4], 4, 1, Lighting::sh(&env)).is_err());
}

#[test]
fn quantized_outputs_validate_and_decode_within_half_a_step() {
    let dir = tempdir();
    let input = sample(dir.path());
    let reference = dir.path().join("f32.glb");
    run(
        &input,
        &reference,
        &options(
            TransferKind::Shadowed,
            Packing::Texcoord,
            QuantizeChoice::default(),
            0.01,
        ),
    );
    let want = read_doc(&reference);
    for (packing, storage) in [
        (Packing::Texcoord, Storage::U16),
        (Packing::Texcoord, Storage::U8),
        (Packing::Custom, Storage::U8),
    ] {
        let out = dir
            .path()
            .join(format!("{}-{}.glb", packing.name(), storage.name()));
        let r = run(
            &input,
            &out,
            &options(
                TransferKind::Shadowed,
                packing,
                QuantizeChoice::Fixed(storage),
                0.01,
            ),
        );
        assert_eq!(r.quantization.chosen, storage);
        validate(&out);
        let doc = read_doc(&out);
        let levels = f64::from(storage.levels().unwrap());
        for (m, p) in doc.baked_primitives() {
            let (n2, got, q) = coefficients(&doc, m, p);
            let q = q.expect("quantization record");
            assert_eq!(q["componentType"], storage.component_type());
            let (n2f, exact, _) = coefficients(&want, m, p);
            assert_eq!((n2, got.len()), (n2f, exact.len()));
            for (j, (&g, &e)) in got.iter().zip(&exact).enumerate() {
                let scale = q["scale"][j % n2].as_f64().unwrap();
                // Half a step, plus the f32 rounding of the decoded q (≤ 2⁻²⁴ relative).
                let bound = scale / (2.0 * levels) * (1.0 + 1e-6) + scale * 1e-7 + 1e-12;
                assert!(
                    (g - e).abs() <= bound,
                    "mesh {m} prim {p} value {j}: {g} vs {e}"
                );
            }
            // shbake's own reader (inspect / render path) dequantizes the same way.
            let path = format!("/meshes/{m}/primitives/{p}");
            let prim = doc.json.pointer(&path).unwrap();
            let ext = shbake::extension::read_primitive(prim).unwrap().unwrap();
            assert_eq!((ext.bands, ext.packing), (3, packing));
            let (_, lib) =
                shbake::inspect::read_coefficients(prim, &ext, &|i| Ok(decode(&doc, i).1)).unwrap();
            for (&a, &b) in lib.iter().zip(&got) {
                assert!(
                    (f64::from(a) - b).abs() <= 1e-6 * b.abs().max(1.0),
                    "{a} vs {b}"
                );
            }
        }
        // The CPU preview reads it too.
        let shaded = shbake::preview::shade_file(&out, None).unwrap();
        assert!(!shaded.is_empty());
    }
}

#[test]
fn rebaking_a_quantized_file_replaces_its_attributes() {
    let dir = tempdir();
    let input = sample(dir.path());
    let first = dir.path().join("first.gltf");
    let opts = |s| {
        options(
            TransferKind::Unshadowed,
            Packing::Texcoord,
            QuantizeChoice::Fixed(s),
            0.01,
        )
    };
    run(&input, &first, &opts(Storage::U16));
    let a = read_doc(&first);
    let names = |d: &Doc| -> Vec<Vec<String>> {
        d.baked_primitives()
            .into_iter()
            .map(|(m, p)| {
                let mut k: Vec<String> = d.prim(m, p)["attributes"]
                    .as_object()
                    .unwrap()
                    .keys()
                    .cloned()
                    .collect();
                k.sort();
                k
            })
            .collect()
    };
    // Same storage: the old accessors are overwritten in place, nothing appended.
    let second = dir.path().join("second.gltf");
    let r = run(&first, &second, &opts(Storage::U16));
    let b = read_doc(&second);
    assert_eq!(names(&a), names(&b));
    assert_eq!(r.write.accessors_added, 0, "{:?}", r.write);
    assert!(r.write.accessors_reused > 0);
    assert_eq!(
        a.json["accessors"].as_array().unwrap().len(),
        b.json["accessors"].as_array().unwrap().len()
    );
    // Another storage: new accessors, the same attribute names, the old ones unreferenced.
    for s in [Storage::U8, Storage::F32] {
        let third = dir.path().join(format!("third-{}.gltf", s.name()));
        let r = run(&second, &third, &opts(s));
        let c = read_doc(&third);
        assert_eq!(names(&a), names(&c), "{s:?}: attributes stacked");
        assert_eq!(r.write.accessors_orphaned, r.write.accessors_added);
        for (m, p) in c.baked_primitives() {
            let prim = c.prim(m, p);
            let ext = &prim["extensions"]["EXT_sh_radiance_transfer"];
            assert_eq!(ext.get("quantization").is_some(), s != Storage::F32);
            for name in ext["attributes"].as_array().unwrap() {
                let acc = &c.json["accessors"]
                    [prim["attributes"][name.as_str().unwrap()].as_u64().unwrap() as usize];
                assert_eq!(acc["componentType"], s.component_type());
            }
        }
        validate(&third);
    }
}

#[test]
fn constant_coefficients_quantize_to_scale_zero_exactly() {
    // A flat plane under unshadowed transfer: every vertex has the same normal, so every
    // coefficient column is constant (max = min).
    let dir = tempdir();
    let input = dir.path().join("plane.glb");
    shbake::samples::write_glb(
        &input,
        &[("plane", shbake::samples::plane(1.0, 4), [1.0; 4])],
    )
    .unwrap();
    for s in [Storage::U16, Storage::U8] {
        let out = dir.path().join(format!("{}.glb", s.name()));
        let r = run(
            &input,
            &out,
            &options(
                TransferKind::Unshadowed,
                Packing::Texcoord,
                QuantizeChoice::Fixed(s),
                0.01,
            ),
        );
        assert_eq!(r.quantization.chosen().unwrap().error, 0.0);
        let doc = read_doc(&out);
        let (n2, got, q) = coefficients(&doc, 0, 0);
        let q = q.unwrap();
        let scale: Vec<f64> = q["scale"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(scale.iter().all(|&x| x == 0.0), "{scale:?}");
        // Every stored value is 0 and decodes to the offset, the exact f32 coefficient.
        let mut sh = [0.0f64; 9];
        shbake::math::sh::unshadowed_transfer(
            &shbake::math::sh::Basis::new(3),
            glam::DVec3::Y,
            &mut sh,
        );
        for (j, g) in got.iter().enumerate() {
            assert_eq!(*g, q["offset"][j % n2].as_f64().unwrap());
            assert!((g - sh[j % n2]).abs() < 1e-6, "{j}: {g} vs {}", sh[j % n2]);
        }
        validate(&out);
    }
}

#[test]
fn cli_quantized_bytes_do_not_depend_on_threads_and_f32_is_the_default() {
    let dir = tempdir();
    let input = sample(dir.path());
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let bake = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec![
            "bake".to_string(),
            s(&input),
            "-o".into(),
            s(&out),
            "--transfer".into(),
            "shadowed".into(),
            "--samples".into(),
            "8".into(),
        ];
        args.extend(extra.iter().map(|x| x.to_string()));
        let r = shbake(&args);
        assert_eq!(r.code, 0, "{args:?}: {}", r.stderr);
        (std::fs::read(&out).unwrap(), r.stderr)
    };
    let (one, err1) = bake("t1.glb", &["--quantize", "u16", "--threads", "1"]);
    let (two, _) = bake("t2.glb", &["--quantize", "u16", "--threads", "2"]);
    assert!(one == two, "--threads 1 and 2 differ");
    assert!(err1.contains("quantize: stored u16"), "{err1}");
    let (auto, err) = bake(
        "auto.glb",
        &[
            "--quantize",
            "auto",
            "--tolerance",
            "0.5",
            "--pack",
            "custom",
        ],
    );
    assert!(err.contains("quantize: stored u8"), "{err}");
    let (default, derr) = bake("d.glb", &[]);
    let (f32_, _) = bake("f.glb", &["--quantize", "f32"]);
    assert!(
        default == f32_,
        "--quantize f32 must equal the default output"
    );
    assert!(!derr.contains("quantize:"), "{derr}");
    assert!(one.len() < default.len() && auto.len() < one.len());
    let r = shbake(&[
        "bake",
        &s(&input),
        "-o",
        &s(&dir.path().join("x.glb")),
        "--tolerance",
        "-1",
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
}
