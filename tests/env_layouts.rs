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

/// The latitude rule of the exact pixel-patch projection: the default node counts agree with
/// three times as many nodes to rounding, for every band count up to 20 and short maps.
#[test]
fn latitude_rule_is_converged() {
    use shbake::env::LatitudeRule;
    use shbake::math::sh::Basis;
    let mut worst = 0.0_f64;
    for bands in [1, 2, 3, 5, 9, 20] {
        let basis = Basis::new(bands);
        let n = basis.len();
        let (mut a, mut b, mut s) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for h in [1, 2, 3, 7, 64, 1024] {
            let rule = LatitudeRule::new(bands, h);
            let extra = 12 * (bands as f64 * std::f64::consts::PI / h as f64).ceil() as usize;
            let fine = LatitudeRule::with_nodes(3 * bands + 3, 3 * bands + 40 + extra, h);
            for row in (0..h).step_by((h / 8).max(1)).chain([h - 1]) {
                rule.row_integrals(&basis, row, &mut a, &mut s);
                fine.row_integrals(&basis, row, &mut b, &mut s);
                for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                    if (x - y).abs() > 1e-13 {
                        eprintln!("bands {bands} h {h} row {row} i {i}: {x} vs {y}");
                    }
                    worst = worst.max((x - y).abs());
                }
            }
        }
    }
    eprintln!("latitude rule vs 3x nodes: max difference {worst:.2e}");
    assert!(worst < 1e-13, "{worst:e}");
}
