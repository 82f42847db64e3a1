//! Ringing of truncated SH and windows against it (src/math/window.rs): for sun-dominated maps
//! the unwindowed reconstruction goes negative, the Sloan-deringed one does not (and is
//! minimal: half its λ goes negative again). Prints a table of min radiance / min irradiance
//! by band count and window, and the Sloan attenuation per band.

use crate::common;

use shbake::env::{default_env, load, project, EnvMap};
use shbake::math::window::{
    dering, fibonacci_sphere, min_reconstruction, min_reconstruction_windowed, Window, WindowKind,
};

/// Independent check on a different, denser direction set (no refinement): min over channels.
fn min_on_dense(coeffs: &[[f64; 3]], n: usize) -> f64 {
    let bands = coeffs.len().isqrt();
    let basis = shbake::math::sh::Basis::new(bands);
    let mut y = vec![0.0; basis.len()];
    let mut worst = f64::INFINITY;
    for d in fibonacci_sphere(n) {
        // A different set: rotate the Fibonacci points by a fixed irrational angle.
        let d = glam::DQuat::from_rotation_x(0.377) * d;
        basis.eval(d, &mut y);
        let mut v = [0.0; 3];
        for (c, yi) in coeffs.iter().zip(&y) {
            for ch in 0..3 {
                v[ch] += c[ch] * yi;
            }
        }
        worst = worst.min(v[0]).min(v[1]).min(v[2]);
    }
    worst
}

fn table(name: &str, env: &EnvMap) {
    let max_bands = 8;
    let full = project(env, max_bands, 0.0);
    // Mean radiance (DC reconstruction): the scale for "non-negative to rounding".
    let mean = full.coeffs[0][0]
        .min(full.coeffs[0][1])
        .min(full.coeffs[0][2])
        * 0.282_094_791_773_878_14;
    eprintln!(
        "\n{name}: min radiance / min irradiance of the reconstruction (mean radiance {mean:.3})"
    );
    eprint!("bands");
    for k in WindowKind::ALL {
        eprint!(" | {:>26}", k.name());
    }
    eprintln!();
    for bands in 2..=max_bands {
        let c = &full.coeffs[..bands * bands];
        eprint!("{bands:>5}");
        for kind in WindowKind::ALL {
            let w = dering(kind, c);
            let (r, e) = min_reconstruction_windowed(c, &w);
            eprint!(" | {r:>9.3} {e:>9.3} p={:<6.3}", w.parameter);
        }
        eprintln!();

        let (r0, _) = min_reconstruction(c);
        assert!(
            r0 < 0.0,
            "{name}, {bands} bands: unwindowed min {r0} should ring negative"
        );
        let sloan = dering(WindowKind::Sloan, c);
        assert_eq!(sloan.kind, WindowKind::Sloan);
        assert!(sloan.parameter > 0.0);
        let mut wc = c.to_vec();
        sloan.apply(&mut wc);
        let dense = min_on_dense(&wc, 60_000);
        assert!(
            dense >= -1e-9 * mean,
            "{name}, {bands} bands: Sloan-windowed min {dense} on the check set"
        );
        // Minimal: half the λ rings negative again.
        let half = Window {
            kind: WindowKind::Sloan,
            parameter: 0.5 * sloan.parameter,
        };
        let (rh, _) = min_reconstruction_windowed(c, &half);
        assert!(
            rh < 0.0,
            "{name}, {bands} bands: λ/2 gives min {rh}, not minimal"
        );
        if bands == max_bands {
            let f = sloan.factors(bands);
            eprintln!(
                "Sloan λ = {:.4e} at {bands} bands, attenuation per band: {}",
                sloan.parameter,
                f.iter()
                    .map(|x| format!("{x:.4}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            );
        }
    }
}

#[test]
fn sun_dominated_maps_ring_and_sloan_window_derings() {
    table("default sky 512x256", &default_env(512, 256));
    if let Some(p) = common::corpus_path("env/hdr_polyhaven_1k/pedestrian_overpass_1k.hdr") {
        match load(&p) {
            Ok(env) => table("pedestrian_overpass_1k", &env),
            Err(e) => panic!("{e}"),
        }
    }
}

#[test]
fn window_shapes() {
    let hann = Window {
        kind: WindowKind::Hann,
        parameter: 4.0,
    };
    assert!((hann.attenuation(0) - 1.0).abs() < 1e-15);
    assert!((hann.attenuation(2) - 0.5).abs() < 1e-15);
    assert_eq!(hann.attenuation(4), 0.0);
    let lanczos = Window {
        kind: WindowKind::Lanczos,
        parameter: 2.0,
    };
    assert!((lanczos.attenuation(1) - 2.0 / std::f64::consts::PI).abs() < 1e-15);
    let sloan = Window {
        kind: WindowKind::Sloan,
        parameter: 0.25,
    };
    // 1/(1 + λ·l²(l+1)²): l = 1 → 1/(1 + 0.25·4) = 0.5.
    assert!((sloan.attenuation(1) - 0.5).abs() < 1e-15);
    let gauss = Window {
        kind: WindowKind::Gauss,
        parameter: 0.1,
    };
    assert!((gauss.attenuation(2) - (-0.6_f64).exp()).abs() < 1e-15);
    for k in WindowKind::ALL {
        assert_eq!(WindowKind::from_name(k.name()), Some(k));
    }
    // A non-negative function needs no window.
    let c = vec![[1.0; 3], [0.1; 3], [0.0; 3], [0.0; 3]];
    assert_eq!(dering(WindowKind::Sloan, &c), Window::NONE);
}
