//! Lights taken out of the environment by `shbake bake` (spec "Lights", eqs. 23–25): the
//! stored values against closed forms, energy, both modes' JSON, re-bakes, quantization,
//! instancing and determinism.
//!
//! Run: `cargo test --release --test integration env_lights:: -- --nocapture`

use crate::common::{self, tempdir};
use glam::DVec3;
use serde_json::Value;
use shbake::bake::{BakeOptions, EnvInput, LightChoice, LightOptions};
use shbake::env::{EnvMap, Layout, LayoutMap};
use shbake::extension::LightsMode;
use shbake::math::window::WindowKind;
use shbake::transfer::{TransferKind, TransferOptions};
use std::path::{Path, PathBuf};

const SUN_DEG: f64 = 0.5;
const SUN_RADIANCE: f32 = 40_000.0;

/// A sun at `elevation` degrees towards +X.
fn sun_at(elevation_deg: f64) -> DVec3 {
    let e = elevation_deg.to_radians();
    DVec3::new(e.cos(), e.sin(), 0.0)
}

/// A blue sky over a brown ground with a 0.5° sun of radiance [`SUN_RADIANCE`] at `sun`
/// (`None`: the soft sky alone).
fn sky(sun: Option<DVec3>) -> EnvInput {
    let cos_r = SUN_DEG.to_radians().cos();
    let map = EnvMap::from_fn(1024, 512, |d| {
        let base = if d.y > 0.0 {
            [0.4 + 0.4 * d.y as f32, 0.6 + 0.3 * d.y as f32, 1.0]
        } else {
            [0.3, 0.25, 0.2]
        };
        match sun {
            Some(s) if d.dot(s) >= cos_r => base.map(|b| b + SUN_RADIANCE),
            _ => base,
        }
    });
    EnvInput {
        name: "sky".into(),
        source: "sky.hdr".into(),
        map: LayoutMap {
            layout: Layout::Equirect,
            image: map,
        },
        rotation: glam::DQuat::IDENTITY,
        scale: 1.0,
        window: WindowKind::None,
        lights: Vec::new(),
    }
}

fn options(kind: TransferKind, mode: LightsMode) -> BakeOptions {
    BakeOptions {
        transfer: TransferOptions {
            kind,
            bands: 3,
            samples: 64,
            seed: 2,
            ..TransferOptions::default()
        },
        lights: LightOptions {
            mode,
            ..LightOptions::default()
        },
        ..BakeOptions::default()
    }
}

/// A JSON array of numbers.
fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// `o` with everything kept in SH (`--lights off`).
fn without_lights(o: &BakeOptions) -> BakeOptions {
    BakeOptions {
        lights: LightOptions {
            choice: LightChoice::Off,
            ..o.lights
        },
        ..o.clone()
    }
}

fn plane(dir: &Path) -> PathBuf {
    let input = dir.join("plane.glb");
    shbake::samples::write_glb(
        &input,
        &[("plane", shbake::samples::plane(2.0, 6), [1.0; 4])],
    )
    .unwrap();
    input
}

fn bake(input: &Path, out: &Path, env: &EnvInput, o: &BakeOptions) -> shbake::bake::BakeReport {
    shbake::bake::bake(input, out, std::slice::from_ref(env), o, &|_, _| {}).unwrap()
}

fn root_env(doc: &common::Doc) -> shbake::extension::Environment {
    let root: shbake::extension::Root =
        serde_json::from_value(doc.json["extensions"][shbake::extension::NAME].clone()).unwrap();
    root.environments[0].clone()
}

/// The stored values of primitive (0, 0): channels·n² coefficients and the lights' values per
/// vertex, from the attributes the extension lists.
fn values(doc: &common::Doc) -> (usize, Vec<f32>, Value) {
    let p = doc.prim(0, 0);
    let ext = p["extensions"][shbake::extension::NAME].clone();
    let lights = ext["lights"].as_array().map_or(0, Vec::len);
    let per = 9 + lights;
    let attrs: Vec<(usize, Vec<f32>)> = ext["attributes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| doc.floats(p["attributes"][a.as_str().unwrap()].as_u64().unwrap() as usize))
        .collect();
    let c = attrs[0].0;
    let vertices = attrs[0].1.len() / c;
    let mut out = Vec::new();
    for v in 0..vertices {
        for i in 0..per {
            out.push(attrs[i / c].1[v * c + i % c]);
        }
    }
    (per, out, ext)
}

/// A plane under the 0.5° sun at 45°: one light, found where it is with the map's own sun
/// energy; at 3 bands texcoord it sits in the spare component of the fifth set, and every
/// vertex stores t = (1 + cos α)/2 · cos 45°/π (spec eq. 24) to 3·10⁻⁴ (the 32-point disc
/// lattice of a shadowed bake; an unshadowed one stores the closed form), in both transfer kinds.
#[test]
fn a_plane_under_a_sun_stores_the_closed_form() {
    let d = tempdir();
    let input = plane(d.path());
    let sun = sun_at(45.0);
    let env = sky(Some(sun));
    for kind in [TransferKind::Shadowed, TransferKind::Unshadowed] {
        let out = d.path().join(format!("{}.glb", kind.name()));
        let r = bake(&input, &out, &env, &options(kind, LightsMode::Baked));
        common::validate(&out);
        let doc = common::read_doc(&out);
        let e = root_env(&doc);
        assert_eq!(e.lights.len(), 1);
        let l = &e.lights[0];
        assert_eq!(l.mode, LightsMode::Baked);
        assert!(DVec3::from_array(l.direction).angle_between(sun) < SUN_DEG.to_radians());
        assert_eq!(r.lights[0].len(), 1);
        let (per, v, ext) = values(&doc);
        assert_eq!(per, 10);
        assert_eq!(ext["attributes"].as_array().unwrap().len(), 5);
        assert_eq!(
            ext["lights"],
            serde_json::json!([{"attribute": "TEXCOORD_4", "component": 1, "environment": 0, "light": 0}])
        );
        let exact = shbake::transfer::sun::unoccluded(
            DVec3::Y,
            DVec3::from_array(l.direction),
            l.angular_radius,
        );
        assert!((exact * std::f64::consts::PI / 45f64.to_radians().cos() - 1.0).abs() < 0.02);
        for t in v.chunks_exact(per).map(|g| g[9]) {
            assert!(
                (f64::from(t) / exact - 1.0).abs() < 3e-4,
                "{kind:?}: {t} vs {exact}"
            );
        }
        // `inspect` reads the layout back.
        let run = common::shbake(&["inspect", out.to_str().unwrap()]);
        assert_eq!(run.code, 0, "{}", run.stderr);
    }
}

/// Energy (spec "Lights"): the stored residual's coefficients plus the light's directional
/// projection E·y_i(d) are the lights-off projection of the same map, to 0.2% of the largest
/// coefficient (the 0.5° disc against a direction changes band 2 by ~1e-4).
#[test]
fn residual_plus_light_is_the_map() {
    let d = tempdir();
    let input = plane(d.path());
    let env = sky(Some(sun_at(30.0)));
    let on = d.path().join("on.glb");
    let off = d.path().join("off.glb");
    let o = options(TransferKind::Unshadowed, LightsMode::Baked);
    bake(&input, &on, &env, &o);
    bake(&input, &off, &env, &without_lights(&o));
    let (a, b) = (
        root_env(&common::read_doc(&on)),
        root_env(&common::read_doc(&off)),
    );
    assert!(b.lights.is_empty());
    let l = &a.lights[0];
    let light = shbake::math::lights::directional(DVec3::from_array(l.direction), l.irradiance, 3);
    let largest = b
        .coefficients
        .iter()
        .flatten()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    for (i, ((r, f), dl)) in a
        .coefficients
        .iter()
        .zip(&b.coefficients)
        .zip(&light)
        .enumerate()
    {
        for c in 0..3 {
            let err = (r[c] + dl[c] - f[c]).abs() / largest;
            assert!(err < 2e-3, "coefficient {i} channel {c}: {err}");
        }
    }
    // The light carries most of the power; the residual sky is what is left.
    assert!(a.coefficients[0][0] < 0.5 * b.coefficients[0][0]);
}

/// Light mode: one `KHR_lights_punctual` directional light (colour E/max E, intensity max E) on
/// a new root node whose −Z travels away from the sun, recorded as the light's `node`; no
/// primitive `lights`. A light-mode re-bake reuses the node, a baked re-bake removes the light,
/// and both outputs validate.
#[test]
fn light_mode_writes_a_punctual_light_and_rebakes_replace_it() {
    let d = tempdir();
    let input = plane(d.path());
    let env = sky(Some(sun_at(40.0)));
    let o = options(TransferKind::Shadowed, LightsMode::Light);
    let out = d.path().join("light.gltf");
    bake(&input, &out, &env, &o);
    common::validate(&out);
    let doc = common::read_doc(&out);
    let j = &doc.json;
    let e = root_env(&doc);
    let l = &e.lights[0];
    assert_eq!(l.mode, LightsMode::Light);
    let node = l.node.expect("node");
    assert!(j["extensionsUsed"]
        .as_array()
        .unwrap()
        .iter()
        .any(|x| x == "KHR_lights_punctual"));
    let k = &j["extensions"]["KHR_lights_punctual"]["lights"][0];
    assert_eq!(k["type"], "directional");
    let intensity = k["intensity"].as_f64().unwrap();
    let colour = numbers(&k["color"]);
    for (c, e) in colour.iter().zip(l.irradiance) {
        assert!((c * intensity - e).abs() < 1e-9 * intensity);
    }
    let n = &j["nodes"][node];
    assert_eq!(n["extensions"]["KHR_lights_punctual"]["light"], 0);
    let q = numbers(&n["rotation"]);
    let q = glam::DQuat::from_xyzw(q[0], q[1], q[2], q[3]);
    let travel = q * DVec3::NEG_Z;
    assert!(travel.angle_between(-DVec3::from_array(l.direction)) < 1e-9);
    let scene = j["scene"].as_u64().unwrap_or(0) as usize;
    assert!(j["scenes"][scene]["nodes"]
        .as_array()
        .unwrap()
        .contains(&Value::from(node)));
    assert!(doc.prim(0, 0)["extensions"][shbake::extension::NAME]
        .get("lights")
        .is_none());
    let nodes = j["nodes"].as_array().unwrap().len();

    // Re-bake in light mode: the same node, one light.
    let again = d.path().join("again.gltf");
    let r = bake(&out, &again, &env, &o);
    assert_eq!(r.write.lights_removed, 1);
    let j2 = common::json_of(&again);
    assert_eq!(j2["nodes"].as_array().unwrap().len(), nodes);
    assert_eq!(
        j2["extensions"]["KHR_lights_punctual"]["lights"]
            .as_array()
            .unwrap()
            .len(),
        1
    );
    assert_eq!(
        j2["nodes"][node]["extensions"]["KHR_lights_punctual"]["light"],
        0
    );
    common::validate(&again);

    // Re-bake in baked mode: the light is gone, its node is left empty.
    let baked = d.path().join("baked.gltf");
    bake(
        &out,
        &baked,
        &env,
        &options(TransferKind::Shadowed, LightsMode::Baked),
    );
    let j3 = common::json_of(&baked);
    assert!(j3["extensions"].get("KHR_lights_punctual").is_none());
    assert!(!j3["extensionsUsed"]
        .as_array()
        .unwrap()
        .iter()
        .any(|x| x == "KHR_lights_punctual"));
    assert!(j3["nodes"][node].get("extensions").is_none());
    common::validate(&baked);
}

/// A soft sky has no light: the output is byte-identical to `--lights off`.
#[test]
fn a_soft_sky_keeps_everything_in_sh() {
    let d = tempdir();
    let input = plane(d.path());
    let env = sky(None);
    let o = options(TransferKind::Shadowed, LightsMode::Baked);
    let (a, b) = (d.path().join("a.glb"), d.path().join("b.glb"));
    let r = bake(&input, &a, &env, &o);
    assert!(r.lights.iter().all(Vec::is_empty));
    bake(&input, &b, &env, &without_lights(&o));
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

/// The sample scene with a sun, both modes: byte-identical at 1 and 2 threads; baked mode's
/// light values shade a floor point beside the box darker than the open floor (its shadow).
#[test]
fn lights_are_thread_independent_and_cast_shadows() {
    let d = tempdir();
    shbake::samples::write_sample_scene(d.path(), "scene").unwrap();
    let input = d.path().join("scene.gltf");
    let env = sky(Some(sun_at(35.0)));
    for mode in [LightsMode::Baked, LightsMode::Light] {
        let mut outs = Vec::new();
        for threads in [1, 2] {
            let out = d.path().join(format!("{}-{threads}.glb", mode_name(mode)));
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| bake(&input, &out, &env, &options(TransferKind::Shadowed, mode)));
            outs.push(std::fs::read(&out).unwrap());
        }
        assert!(
            outs[0] == outs[1],
            "{mode:?}: outputs differ between 1 and 2 threads"
        );
    }
    // Shadows: the floor's stored t ranges from about the open value to near 0.
    let doc = common::read_doc(&d.path().join("baked-1.glb"));
    let floor = (0..doc.json["meshes"].as_array().unwrap().len())
        .find(|&m| doc.json["meshes"][m]["name"] == "floor")
        .unwrap_or(0);
    let p = doc.prim(floor, 0);
    let ext = &p["extensions"][shbake::extension::NAME];
    let slot = &ext["lights"][0];
    let (c, data) = doc.floats(
        p["attributes"][slot["attribute"].as_str().unwrap()]
            .as_u64()
            .unwrap() as usize,
    );
    let comp = slot["component"].as_u64().unwrap() as usize;
    let t: Vec<f32> = data.chunks_exact(c).map(|e| e[comp]).collect();
    let open =
        shbake::transfer::sun::unoccluded(DVec3::Y, sun_at(35.0), SUN_DEG.to_radians()) as f32;
    let max = t.iter().copied().fold(0.0f32, f32::max);
    let min = t.iter().copied().fold(f32::INFINITY, f32::min);
    assert!((max / open - 1.0).abs() < 0.01, "{max} vs {open}");
    assert!(min < 0.1 * open, "no floor vertex is in shadow: {min}");
}

fn mode_name(m: LightsMode) -> &'static str {
    shbake::extension::Named::name(m)
}

/// Quantized storage: the light's value has its offset and scale after the coefficients' and
/// decodes within half a step.
#[test]
fn a_quantized_light_decodes_within_half_a_step() {
    let d = tempdir();
    shbake::samples::write_sample_scene(d.path(), "scene").unwrap();
    let input = d.path().join("scene.gltf");
    let env = sky(Some(sun_at(35.0)));
    let f32_out = d.path().join("f.glb");
    let u16_out = d.path().join("q.glb");
    let o = options(TransferKind::Shadowed, LightsMode::Baked);
    bake(&input, &f32_out, &env, &o);
    bake(
        &input,
        &u16_out,
        &env,
        &BakeOptions {
            quantize: shbake::pack::QuantizeChoice::Fixed(shbake::pack::Storage::U16),
            ..o.clone()
        },
    );
    common::validate(&u16_out);
    let (f, q) = (common::read_doc(&f32_out), common::read_doc(&u16_out));
    let (_, exact, _) = values(&f);
    let asset = shbake::scene::asset::read(&u16_out).unwrap();
    let p = q.prim(0, 0);
    let ext: shbake::extension::Primitive =
        serde_json::from_value(p["extensions"][shbake::extension::NAME].clone()).unwrap();
    let quant = ext.quantization.clone().unwrap();
    assert_eq!(quant.offset.len(), 10);
    let (_, back) = shbake::inspect::read_coefficients(p, &ext, &|i| {
        shbake::scene::accessor::read_f32(&asset, i).map(|d| d.data)
    })
    .unwrap();
    let step = quant.scale[9] / 65535.0;
    for (a, b) in exact.chunks_exact(10).zip(back.chunks_exact(10)) {
        assert!(
            f64::from((a[9] - b[9]).abs()) <= 0.5 * step + 1e-7,
            "{} vs {}",
            a[9],
            b[9]
        );
    }
}

/// `--lights 2` on a cube map is refused naming the file; `auto` bakes it with no light.
#[test]
fn a_light_count_needs_an_equirectangular_map() {
    let mut env = sky(Some(sun_at(30.0)));
    env.map.layout = Layout::CrossHorizontal;
    let err = shbake::bake::take_lights(
        std::slice::from_ref(&env),
        &LightOptions {
            choice: LightChoice::Count(2),
            ..LightOptions::default()
        },
    )
    .unwrap_err();
    assert!(
        err.to_string().contains("sky.hdr") && err.to_string().contains("equirectangular"),
        "{err}"
    );
    let auto =
        shbake::bake::take_lights(std::slice::from_ref(&env), &LightOptions::default()).unwrap();
    assert!(auto[0].lights.is_empty());
}

/// `--ibl-compat` keeps the whole map: its irradiance coefficients are those of a lights-off
/// bake.
#[test]
fn the_image_based_light_keeps_the_sun() {
    let d = tempdir();
    let input = plane(d.path());
    let env = sky(Some(sun_at(30.0)));
    let o = BakeOptions {
        ibl: Some(shbake::env::ibl::IblOptions { size: 16 }),
        ..options(TransferKind::Unshadowed, LightsMode::Baked)
    };
    let (a, b) = (d.path().join("a.gltf"), d.path().join("b.gltf"));
    bake(&input, &a, &env, &o);
    bake(&input, &b, &env, &without_lights(&o));
    let ibl = |p: &Path| {
        common::json_of(p)["extensions"]["EXT_lights_image_based"]["lights"][0]
            ["irradianceCoefficients"]
            .clone()
    };
    assert_eq!(ibl(&a), ibl(&b));
}

/// Instancing with baked lights: copies that differ by a translation, unshadowed, store the
/// same light values (t depends on the normal alone) and share one mesh; shadowed copies whose
/// only difference is the sun's shadow of one on the other do not.
#[test]
fn translated_unshadowed_copies_share_with_a_baked_light() {
    let d = tempdir();
    let input = d.path().join("two.gltf");
    let cube = shbake::samples::cuboid(glam::Vec3::splat(-0.5), glam::Vec3::splat(0.5));
    shbake::samples::write_glb(&d.path().join("cube.glb"), &[("cube", cube, [1.0; 4])]).unwrap();
    // Two nodes placing the same mesh, 1.5 apart along the sun's azimuth.
    let mut j = common::json_of(&d.path().join("cube.glb"));
    j["nodes"] = serde_json::json!([{"mesh": 0}, {"mesh": 0, "translation": [-1.5, 0.0, 0.0]}]);
    j["scenes"] = serde_json::json!([{"nodes": [0, 1]}]);
    let glb_bin = common::read_doc(&d.path().join("cube.glb")).buffers[0].clone();
    std::fs::write(d.path().join("two.bin"), &glb_bin).unwrap();
    j["buffers"] = serde_json::json!([{"uri": "two.bin", "byteLength": glb_bin.len()}]);
    std::fs::write(&input, serde_json::to_vec(&j).unwrap()).unwrap();
    let env = sky(Some(sun_at(20.0)));
    let out = d.path().join("u.gltf");
    let r = bake(
        &input,
        &out,
        &env,
        &options(TransferKind::Unshadowed, LightsMode::Baked),
    );
    assert_eq!((r.write.shared_meshes, r.write.duplicated_meshes), (1, 0));
    let out = d.path().join("s.gltf");
    let r = bake(
        &input,
        &out,
        &env,
        &BakeOptions {
            tolerance: 0.0,
            ..options(TransferKind::Shadowed, LightsMode::Baked)
        },
    );
    assert_eq!((r.write.shared_meshes, r.write.duplicated_meshes), (0, 1));
}

/// Against the lighting itself (spec "Lights"; the goal): on the sample scene under the
/// default sky, whose sun SH holds poorly, `--bands auto` reports each band count's error
/// against the ground truth. With the sun taken out, 3 bands are within 2% of it and 1%
/// tolerance converges at ≤ 4 bands; with everything in SH, 3 bands err more than 10% and
/// even 8 do not converge.
#[test]
fn with_the_sun_as_a_light_three_bands_meet_the_ground_truth() {
    let d = tempdir();
    shbake::samples::write_sample_scene(d.path(), "scene").unwrap();
    let input = d.path().join("scene.gltf");
    let env = EnvInput::default_env(1024, 512);
    let o = |choice| BakeOptions {
        transfer: TransferOptions {
            kind: TransferKind::Shadowed,
            samples: 256,
            ..TransferOptions::default()
        },
        auto: shbake::bake::AutoOptions {
            max_bands: Some(8),
            ..Default::default()
        },
        lights: LightOptions {
            choice,
            ..LightOptions::default()
        },
        ..BakeOptions::default()
    };
    let at = |r: &shbake::bake::BakeReport, n: usize| {
        r.choices.bands.truth.as_ref().unwrap()[n - 1].1.corrected()
    };
    let lit = bake(&input, &d.path().join("a.glb"), &env, &o(LightChoice::Auto));
    let sh = bake(&input, &d.path().join("b.glb"), &env, &o(LightChoice::Off));
    eprintln!(
        "3 bands against the truth: {:.2}% with the sun as a light, {:.2}% in SH; chosen {} and {}",
        100.0 * at(&lit, 3),
        100.0 * at(&sh, 3),
        lit.choices.bands.bands,
        sh.choices.bands.bands
    );
    assert!(at(&lit, 3) < 0.02, "{}", at(&lit, 3));
    assert!(at(&sh, 3) > 0.10, "{}", at(&sh, 3));
    assert!(lit.choices.bands.bands <= 4 && lit.choices.bands.converged());
    assert!(!sh.choices.bands.converged());
}

/// Ringing (Sloan 2017): the default sky's sun makes its SH reconstruction negative somewhere at
/// every band count 2…8, so a `--window` must blur it; in its residual, the sun taken out, the
/// most negative radiance is at least 20 times smaller (what remains rings off the horizon).
#[test]
fn the_residual_sky_does_not_ring() {
    let full = EnvInput::default_env(512, 256);
    let mut residual = full.clone();
    residual.take_lights(4).unwrap();
    assert_eq!(residual.lights.len(), 1);
    for n in 2..=8 {
        let (with_sun, _) =
            shbake::math::window::min_reconstruction(&full.project(n).unwrap().coefficients);
        let (rest, _) =
            shbake::math::window::min_reconstruction(&residual.project(n).unwrap().coefficients);
        eprintln!(
            "{n} bands: minimum radiance {with_sun:.4} with the sun in SH, {rest:.4} without"
        );
        assert!(with_sun < 0.0, "{n} bands: {with_sun}");
        assert!(
            rest >= with_sun / 20.0,
            "{n} bands: {rest} against {with_sun}"
        );
    }
}
