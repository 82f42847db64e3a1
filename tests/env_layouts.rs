//! Environment layouts (equirect fast path, angular probes, cube maps) and projection speed.

use shbake::env::{project, EnvMap};
use std::time::Instant;

/// Projection throughput at 2048×1024, 3 bands (printed; meaningful in release builds).
#[test]
fn projection_throughput_2048x1024_3_bands() {
    let (w, h) = (2048, 1024);
    let env = EnvMap::from_fn(w, h, |d| [(1.0 + d.x) as f32, d.y.abs() as f32, 0.5]);
    let _ = project(&env, 3, 0.0);
    let reps = if cfg!(debug_assertions) { 1 } else { 20 };
    let t = Instant::now();
    let mut dc = 0.0;
    for _ in 0..reps {
        dc += project(&env, 3, 0.0).coeffs[0][2];
    }
    let secs = t.elapsed().as_secs_f64() / f64::from(reps);
    eprintln!(
        "projection 2048x1024, 3 bands: {:.2} ms, {:.0} Mpixels/s",
        secs * 1e3,
        (w * h) as f64 / secs / 1e6
    );
    // 0.5 constant in blue: L_0 = 0.5·√(4π) per repetition.
    let want = 0.5 * (4.0 * std::f64::consts::PI).sqrt() * f64::from(reps);
    assert!((dc - want).abs() < 1e-6 * want, "{dc} vs {want}");
}
