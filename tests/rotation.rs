//! SH rotation by the Ivanic–Ruedenberg recurrences (src/math/rotate.rs): orthogonality,
//! composition, identity, the defining identity Σ_n M_mn y_n(ω) = y_m(R·ω), and agreement with
//! reprojecting a rotated map. Orders l = 1…8 (bands 2…9).

use glam::{DQuat, DVec3};
use shbake::env::{project, project_quat, EnvMap};
use shbake::math::rotate::{quat_from_euler_xyz_deg, rotate, rotation_matrices, BandMatrix};
use shbake::math::sequence::{random_rotation, Rng};
use shbake::math::sh::Basis;

const MAX_BANDS: usize = 9;

fn random_dir(rng: &mut Rng) -> DVec3 {
    let z = 2.0 * rng.next_f64() - 1.0;
    let phi = std::f64::consts::TAU * rng.next_f64();
    let r = (1.0 - z * z).max(0.0).sqrt();
    DVec3::new(r * phi.cos(), z, r * phi.sin())
}

fn matmul(a: &BandMatrix, b: &BandMatrix) -> Vec<f64> {
    let n = a.size();
    let l = a.band() as i64;
    let mut out = vec![0.0; n * n];
    for i in -l..=l {
        for j in -l..=l {
            out[((i + l) as usize) * n + (j + l) as usize] =
                (-l..=l).map(|k| a.get(i, k) * b.get(k, j)).sum();
        }
    }
    out
}

#[test]
fn band_blocks_are_orthogonal() {
    let mut rng = Rng::for_element(7, 0);
    let mut worst = 0.0_f64;
    for _ in 0..20 {
        let q = random_rotation(&mut rng);
        for m in rotation_matrices(q, MAX_BANDS) {
            let l = m.band() as i64;
            for i in -l..=l {
                for j in -l..=l {
                    let dot: f64 = (-l..=l).map(|k| m.get(i, k) * m.get(j, k)).sum();
                    let want = if i == j { 1.0 } else { 0.0 };
                    worst = worst.max((dot - want).abs());
                }
            }
        }
    }
    eprintln!("max |R Rᵀ − I| over bands 0..{MAX_BANDS}: {worst:.2e}");
    assert!(worst < 1e-12, "orthogonality error {worst:e}");
}

#[test]
fn identity_and_composition() {
    for m in rotation_matrices(DQuat::IDENTITY, MAX_BANDS) {
        let l = m.band() as i64;
        for i in -l..=l {
            for j in -l..=l {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!(
                    (m.get(i, j) - want).abs() < 1e-14,
                    "identity l={l} ({i},{j})"
                );
            }
        }
    }
    let mut rng = Rng::for_element(11, 0);
    let mut worst = 0.0_f64;
    for _ in 0..10 {
        let (q1, q2) = (random_rotation(&mut rng), random_rotation(&mut rng));
        let (a, b, c) = (
            rotation_matrices(q1, MAX_BANDS),
            rotation_matrices(q2, MAX_BANDS),
            rotation_matrices(q1 * q2, MAX_BANDS),
        );
        for ((ma, mb), mc) in a.iter().zip(&b).zip(&c) {
            let ab = matmul(ma, mb);
            for (x, y) in ab.iter().zip(mc.as_slice()) {
                worst = worst.max((x - y).abs());
            }
        }
        // −q is the same rotation.
        for (m, n) in c.iter().zip(rotation_matrices(-(q1 * q2), MAX_BANDS)) {
            for (x, y) in m.as_slice().iter().zip(n.as_slice()) {
                assert!((x - y).abs() < 1e-12);
            }
        }
    }
    eprintln!("max |R(q1)R(q2) − R(q1q2)|: {worst:.2e}");
    assert!(worst < 1e-12, "composition error {worst:e}");
}

/// Σ_n M_mn·y_n(ω) = y_m(R·ω) at random directions and rotations, every band.
#[test]
fn matrices_rotate_the_basis_functions() {
    let basis = Basis::new(MAX_BANDS);
    let mut rng = Rng::for_element(3, 0);
    let mut worst = 0.0_f64;
    for _ in 0..20 {
        let q = random_rotation(&mut rng);
        let blocks = rotation_matrices(q, MAX_BANDS);
        for _ in 0..20 {
            let w = random_dir(&mut rng);
            let y = basis.eval_vec(w);
            let yr = basis.eval_vec(q * w);
            for b in &blocks {
                let l = b.band() as i64;
                let base = (l * l) as usize;
                for m in -l..=l {
                    let s: f64 = (-l..=l)
                        .map(|n| b.get(m, n) * y[base + (n + l) as usize])
                        .sum();
                    worst = worst.max((s - yr[base + (m + l) as usize]).abs());
                }
            }
        }
    }
    eprintln!(
        "max |M y(ω) − y(Rω)| over l ≤ {}: {worst:.2e}",
        MAX_BANDS - 1
    );
    assert!(worst < 1e-12, "{worst:e}");
}

/// Band 1 by hand: a rotation of +90° about +Y sends +X to −Z, so the coefficients of a
/// function peaked at +X (y_1^{-1} = −C·X) move to −Z (y_1^1 = −C·Z, positive coefficient).
#[test]
fn band_one_by_hand() {
    let q = DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
    // f = −y_1^{-1}/C = X (a lobe toward +X): coefficient vector (−1, 0, 0)·(1/C).
    let c = vec![[0.0], [-1.0], [0.0], [0.0]];
    let r = rotate(&c, q);
    // f'(ω) = f(R⁻¹ω) = (R⁻¹ω)·X = ω·(R X) = ω·(−Z) = −Z = y_1^1/C: coefficient +1 on m = 1.
    assert!((r[3][0] - 1.0).abs() < 1e-14, "{:?}", r);
    assert!(r[1][0].abs() < 1e-14 && r[2][0].abs() < 1e-14);
}

/// `--env-rotate RX,RY,RZ` applies X, then Y, then Z.
#[test]
fn euler_order_is_x_then_y_then_z() {
    let q = quat_from_euler_xyz_deg(90.0, 90.0, 0.0);
    // X by 90°: +Y → +Z; then Y by 90°: +Z → +X.
    assert!((q * DVec3::Y - DVec3::X).length() < 1e-14);
    let q = quat_from_euler_xyz_deg(0.0, 0.0, 90.0);
    assert!((q * DVec3::X - DVec3::Y).length() < 1e-14);
}

/// A smooth test radiance (degree ≤ 4 in the direction plus a broad lobe).
fn smooth(d: DVec3) -> [f32; 3] {
    let lobe = (d.dot(DVec3::new(0.3, 0.8, -0.52).normalize()))
        .max(0.0)
        .powi(2);
    [
        (1.0 + 0.5 * d.x + 0.3 * d.y * d.z + lobe) as f32,
        (0.7 + d.z * d.z - 0.2 * d.x * d.y) as f32,
        (0.4 + 0.6 * lobe + 0.1 * d.y) as f32,
    ]
}

/// Projecting a rotated map equals rotating the projected coefficients, to quadrature error;
/// and the quaternion projection agrees with the +Y fast path.
#[test]
fn reprojection_agrees_with_rotation() {
    let (w, h) = (512, 256);
    let bands = 6;
    let map = EnvMap::from_fn(w, h, smooth);
    let mut rng = Rng::for_element(5, 0);
    let mut worst = 0.0_f64;
    for _ in 0..3 {
        let q = random_rotation(&mut rng);
        // L'(ω) = L(R⁻¹ω), drawn at pixel centres.
        let rotated = EnvMap::from_fn(w, h, |d| smooth(q.inverse() * d));
        let direct = project(&rotated, bands, 0.0);
        let via = project_quat(&map, bands, q);
        for (a, b) in direct.coeffs.iter().zip(&via.coeffs) {
            for ch in 0..3 {
                worst = worst.max((a[ch] - b[ch]).abs());
            }
        }
    }
    let dc = project(&map, bands, 0.0).coeffs[0][0];
    eprintln!("reprojection vs rotation at {w}x{h}, {bands} bands: {worst:.2e} (DC {dc:.3})");
    // Both sides carry the O(1/H²) error of drawing a smooth map as constant pixels.
    assert!(worst < 2e-4 * dc, "{worst:e}");

    for deg in [0.0, 33.0, -90.0, 200.0] {
        let fast = project(&map, bands, deg);
        let general = project_quat(&map, bands, DQuat::from_rotation_y(f64::to_radians(deg)));
        for (a, b) in fast.coeffs.iter().zip(&general.coeffs) {
            for ch in 0..3 {
                assert!(
                    (a[ch] - b[ch]).abs() < 1e-12,
                    "{deg}°: {} vs {}",
                    a[ch],
                    b[ch]
                );
            }
        }
    }
}
