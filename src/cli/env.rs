//! `env`: an environment map projected onto SH, printed as a table or JSON.

use super::EnvArgs;
use shbake::Result;

pub(super) fn run_env(args: &EnvArgs) -> Result<()> {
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
