//! `env`: an environment map projected onto SH, printed as a table or JSON.

use super::EnvArgs;
use shbake::Result;

pub(super) fn run_env(args: &EnvArgs) -> Result<()> {
    shbake::transfer::check_bands(args.bands)?;
    let inputs = [args.source.input(args.file.as_deref())?];
    let input = shbake::bake::take_lights(
        &inputs,
        &shbake::bake::LightOptions {
            choice: args.lights,
            ..Default::default()
        },
    )?
    .remove(0);
    let env = input.project(args.bands)?;
    let lights = input.lights();
    let listed = args.lights != shbake::bake::LightChoice::Off;
    if args.json {
        let mut json = env_json(&input, &env);
        if listed {
            json["lights"] = lights.iter().map(light_json).collect();
        }
        println!(
            "{}",
            serde_json::to_string_pretty(&json).unwrap_or_default()
        );
    } else {
        print!("{}", env_table(&input, &env));
        if listed {
            print!("{}", lights_table(&lights));
        }
    }
    Ok(())
}

fn light_json(l: &shbake::env::lights::Light) -> serde_json::Value {
    serde_json::json!({
        "direction": l.direction.to_array(),
        "irradiance": l.irradiance,
        "angularRadius": l.angular_radius,
        "share": l.share,
    })
}

/// One line per light: direction (glTF axes, elevation above the horizon, azimuth from +X
/// toward +Z), angular radius, irradiance and share of the map's power.
fn lights_table(lights: &[shbake::env::lights::Light]) -> String {
    use std::fmt::Write;
    let mut s = format!("lights: {}\n", lights.len());
    for (i, l) in lights.iter().enumerate() {
        let d = l.direction;
        let _ = writeln!(
            s,
            "  [{i}] direction {:.6} {:.6} {:.6} (elevation {:.2}°, azimuth {:.2}°), angular radius {:.3}°, irradiance {:.6e} {:.6e} {:.6e}, {:.1}% of the power",
            d.x,
            d.y,
            d.z,
            d.y.clamp(-1.0, 1.0).asin().to_degrees(),
            d.z.atan2(d.x).to_degrees(),
            l.angular_radius.to_degrees(),
            l.irradiance[0],
            l.irradiance[1],
            l.irradiance[2],
            l.share * 100.0
        );
    }
    s
}

/// Stable JSON: keys in fixed order, shortest round-trip numbers.
fn env_json(
    input: &shbake::bake::EnvInput,
    env: &shbake::extension::Environment,
) -> serde_json::Value {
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
    serde_json::Value::Object(obj)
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
