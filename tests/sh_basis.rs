//! The SH basis against closed forms and independent evaluations (spec/conventions.md).

use glam::{DQuat, DVec3, Vec3};
use shbake::math::quadrature::{gauss_legendre, sphere_product};
use shbake::math::sequence::Rng;
use shbake::math::sh::{
    band_order, clamped_cosine_zh, index, num_coeffs, unshadowed_transfer, Basis, MAX_BANDS,
};
use std::f64::consts::PI;

fn random_dir(rng: &mut Rng) -> DVec3 {
    let z = 1.0 - 2.0 * rng.next_f64();
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * rng.next_f64();
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

fn random_rotation(rng: &mut Rng) -> DQuat {
    let axis = random_dir(rng);
    DQuat::from_axis_angle(axis, 2.0 * PI * rng.next_f64())
}

/// One row of the table in spec/conventions.md: index, the 6-decimal constant printed there, its
/// exact value, and the polynomial in glTF (X, Y, Z) that multiplies it.
struct Row {
    i: usize,
    printed: f64,
    exact: f64,
    poly: fn(f64, f64, f64) -> f64,
}

/// Mirrors the table "First 16 basis functions" of spec/conventions.md, row for row.
fn table() -> Vec<Row> {
    let s = f64::sqrt;
    vec![
        Row {
            i: 0,
            printed: 0.282095,
            exact: 0.5 * s(1.0 / PI),
            poly: |_, _, _| 1.0,
        },
        Row {
            i: 1,
            printed: -0.488603,
            exact: -s(3.0 / (4.0 * PI)),
            poly: |x, _, _| x,
        },
        Row {
            i: 2,
            printed: 0.488603,
            exact: s(3.0 / (4.0 * PI)),
            poly: |_, y, _| y,
        },
        Row {
            i: 3,
            printed: -0.488603,
            exact: -s(3.0 / (4.0 * PI)),
            poly: |_, _, z| z,
        },
        Row {
            i: 4,
            printed: 1.092548,
            exact: 0.5 * s(15.0 / PI),
            poly: |x, _, z| z * x,
        },
        Row {
            i: 5,
            printed: -1.092548,
            exact: -0.5 * s(15.0 / PI),
            poly: |x, y, _| x * y,
        },
        Row {
            i: 6,
            printed: 0.315392,
            exact: 0.25 * s(5.0 / PI),
            poly: |_, y, _| 3.0 * y * y - 1.0,
        },
        Row {
            i: 7,
            printed: -1.092548,
            exact: -0.5 * s(15.0 / PI),
            poly: |_, y, z| z * y,
        },
        Row {
            i: 8,
            printed: 0.546274,
            exact: 0.25 * s(15.0 / PI),
            poly: |x, _, z| z * z - x * x,
        },
        Row {
            i: 9,
            printed: -0.590044,
            exact: -0.25 * s(35.0 / (2.0 * PI)),
            poly: |x, _, z| x * (3.0 * z * z - x * x),
        },
        Row {
            i: 10,
            printed: 2.890611,
            exact: 0.5 * s(105.0 / PI),
            poly: |x, y, z| z * x * y,
        },
        Row {
            i: 11,
            printed: -0.457046,
            exact: -0.25 * s(21.0 / (2.0 * PI)),
            poly: |x, y, _| x * (5.0 * y * y - 1.0),
        },
        Row {
            i: 12,
            printed: 0.373176,
            exact: 0.25 * s(7.0 / PI),
            poly: |_, y, _| y * (5.0 * y * y - 3.0),
        },
        Row {
            i: 13,
            printed: -0.457046,
            exact: -0.25 * s(21.0 / (2.0 * PI)),
            poly: |_, y, z| z * (5.0 * y * y - 1.0),
        },
        Row {
            i: 14,
            printed: 1.445306,
            exact: 0.25 * s(105.0 / PI),
            poly: |x, y, z| y * (z * z - x * x),
        },
        Row {
            i: 15,
            printed: -0.590044,
            exact: -0.25 * s(35.0 / (2.0 * PI)),
            poly: |x, _, z| z * (z * z - 3.0 * x * x),
        },
    ]
}

#[test]
fn printed_table_constants_round_the_exact_values() {
    let t = table();
    assert_eq!(t.len(), 16);
    for (k, r) in t.iter().enumerate() {
        assert_eq!(r.i, k);
        // 6 decimals: |printed − exact| ≤ half a unit in the 6th decimal.
        assert!(
            (r.printed - r.exact).abs() <= 0.5e-6 + 1e-15,
            "row {k}: printed {} vs exact {}",
            r.printed,
            r.exact
        );
    }
}

#[test]
fn first_16_functions_match_explicit_polynomials() {
    let basis = Basis::new(4);
    let mut y = vec![0.0; 16];
    let mut rng = Rng::for_element(1, 0);
    let mut dirs: Vec<DVec3> = (0..200).map(|_| random_dir(&mut rng)).collect();
    dirs.extend([
        DVec3::X,
        DVec3::Y,
        DVec3::Z,
        -DVec3::X,
        -DVec3::Y,
        -DVec3::Z,
    ]);
    for d in dirs {
        basis.eval(d, &mut y);
        for r in table() {
            let want = r.exact * (r.poly)(d.x, d.y, d.z);
            assert!(
                (y[r.i] - want).abs() < 1e-12,
                "y[{}] at {d}: {} vs {want}",
                r.i,
                y[r.i]
            );
        }
    }
}

#[test]
fn closed_form_constants_at_chosen_directions() {
    let basis = Basis::new(4);
    let s = f64::sqrt;
    let h = std::f64::consts::FRAC_1_SQRT_2;
    // (direction, index, exact value)
    let cases = [
        (DVec3::X, 0, 0.5 * s(1.0 / PI)),
        (DVec3::Y, 2, s(3.0 / (4.0 * PI))),
        (DVec3::Z, 3, -s(3.0 / (4.0 * PI))),
        (DVec3::X, 1, -s(3.0 / (4.0 * PI))),
        (DVec3::new(h, 0.0, h), 4, 0.5 * 0.5 * s(15.0 / PI)),
        (DVec3::new(h, h, 0.0), 5, -0.5 * 0.5 * s(15.0 / PI)),
        (DVec3::Y, 6, 2.0 * 0.25 * s(5.0 / PI)),
        (DVec3::X, 6, -0.25 * s(5.0 / PI)),
        (DVec3::Z, 8, 0.25 * s(15.0 / PI)),
        (DVec3::X, 8, -0.25 * s(15.0 / PI)),
        (DVec3::X, 9, 0.25 * s(35.0 / (2.0 * PI))),
        (DVec3::Z, 15, -0.25 * s(35.0 / (2.0 * PI))),
        (DVec3::Y, 12, 2.0 * 0.25 * s(7.0 / PI)),
        (DVec3::X, 11, 0.25 * s(21.0 / (2.0 * PI))),
        (
            DVec3::ONE / s(3.0),
            10,
            0.5 * s(105.0 / PI) / (3.0 * s(3.0)),
        ),
    ];
    for (d, i, want) in cases {
        let y = basis.eval_vec(d);
        assert!(
            (y[i] - want).abs() < 1e-12,
            "y[{i}]({d}) = {} vs {want}",
            y[i]
        );
    }
    // The printed constants of the brief, as the amplitude of each function.
    let c = [
        0.282095, 0.488603, 1.092548, 0.315392, 0.546274, 0.590044, 2.890611, 0.457046, 0.373176,
        1.445306,
    ];
    let exact = [
        0.5 * s(1.0 / PI),
        s(3.0 / (4.0 * PI)),
        0.5 * s(15.0 / PI),
        0.25 * s(5.0 / PI),
        0.25 * s(15.0 / PI),
        0.25 * s(35.0 / (2.0 * PI)),
        0.5 * s(105.0 / PI),
        0.25 * s(21.0 / (2.0 * PI)),
        0.25 * s(7.0 / PI),
        0.25 * s(105.0 / PI),
    ];
    for (a, b) in c.iter().zip(exact) {
        assert!((a - b).abs() <= 0.5e-6, "{a} vs {b}");
    }
}

/// Coefficients (ascending powers) of d^k/dx^k applied to polynomial `p`.
fn differentiate(p: &[f64], k: usize) -> Vec<f64> {
    let mut p = p.to_vec();
    for _ in 0..k {
        if p.len() <= 1 {
            return vec![0.0];
        }
        p = p
            .iter()
            .enumerate()
            .skip(1)
            .map(|(j, c)| c * j as f64)
            .collect();
    }
    p
}

fn factorial(n: usize) -> f64 {
    (1..=n).map(|k| k as f64).product()
}

/// P_l^m(x) with Condon–Shortley phase by Rodrigues' formula:
/// P_l^m = (−1)^m (1−x²)^{m/2} d^{l+m}/dx^{l+m} (x²−1)^l / (2^l l!), via exact integer
/// polynomial coefficients (exact in f64 for l ≤ 10).
fn legendre_rodrigues(l: usize, m: usize, x: f64) -> f64 {
    // (x² − 1)^l = Σ_k C(l,k) x^{2k} (−1)^{l−k}
    let mut p = vec![0.0; 2 * l + 1];
    for k in 0..=l {
        let binom = factorial(l) / (factorial(k) * factorial(l - k));
        p[2 * k] = binom * if (l - k) % 2 == 0 { 1.0 } else { -1.0 };
    }
    let d = differentiate(&p, l + m);
    let val = d.iter().rev().fold(0.0, |acc, c| acc * x + c);
    let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
    sign * (1.0 - x * x).powf(m as f64 / 2.0) * val / (2f64.powi(l as i32) * factorial(l))
}

/// y_l^m from the definition with θ, φ trig: θ from glTF +Y, φ from +Z toward +X.
fn sh_by_definition(l: usize, m: i64, d: DVec3) -> f64 {
    let theta = d.y.clamp(-1.0, 1.0).acos();
    let phi = d.x.atan2(d.z);
    let am = m.unsigned_abs() as usize;
    let k = ((2 * l + 1) as f64 / (4.0 * PI) * factorial(l - am) / factorial(l + am)).sqrt();
    let p = legendre_rodrigues(l, am, theta.cos());
    match m {
        0 => k * p,
        m if m > 0 => std::f64::consts::SQRT_2 * k * (m as f64 * phi).cos() * p,
        m => std::f64::consts::SQRT_2 * k * ((-m) as f64 * phi).sin() * p,
    }
}

#[test]
fn agrees_with_rodrigues_definition_up_to_band_10() {
    let bands = 11;
    let basis = Basis::new(bands);
    let mut y = vec![0.0; num_coeffs(bands)];
    let mut rng = Rng::for_element(2, 0);
    let mut worst = 0.0_f64;
    for _ in 0..100 {
        let d = random_dir(&mut rng);
        basis.eval(d, &mut y);
        for (i, &yi) in y.iter().enumerate() {
            let (l, m) = band_order(i);
            let want = sh_by_definition(l, m, d);
            worst = worst.max((yi - want).abs());
            assert!((yi - want).abs() < 1e-10, "y_{l}^{m}({d}): {yi} vs {want}");
        }
    }
    eprintln!("max |recurrence − Rodrigues| over l ≤ 10: {worst:.2e}");
}

#[test]
fn gauss_legendre_is_exact_to_degree_2n_minus_1() {
    let (x, w) = gauss_legendre(2);
    assert!((x[1] - 1.0 / 3f64.sqrt()).abs() < 1e-15 && (x[0] + x[1]).abs() < 1e-15);
    assert!((w[0] - 1.0).abs() < 1e-15 && (w[1] - 1.0).abs() < 1e-15);
    let (x, w) = gauss_legendre(3);
    assert!((x[2] - 0.6f64.sqrt()).abs() < 1e-15 && x[1] == 0.0);
    assert!((w[1] - 8.0 / 9.0).abs() < 1e-15 && (w[2] - 5.0 / 9.0).abs() < 1e-15);
    for n in [1, 4, 7, 12, 21, 40] {
        let (x, w) = gauss_legendre(n);
        assert!(x.windows(2).all(|p| p[0] < p[1]), "nodes ascend, n={n}");
        for k in 0..2 * n {
            let got: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(k as i32)).sum();
            let want = if k % 2 == 0 {
                2.0 / (k as f64 + 1.0)
            } else {
                0.0
            };
            assert!((got - want).abs() < 1e-13, "n={n} k={k}: {got} vs {want}");
        }
    }
}

#[test]
fn orthonormal_under_exact_quadrature() {
    let n = MAX_BANDS;
    let nc = num_coeffs(n);
    // Exact for degree ≤ 2n−1 in cos θ and trig degree ≤ 2n+1 in φ: all products y_i·y_j.
    let quad = sphere_product(n + 1, 2 * n + 2);
    let basis = Basis::new(n);
    let mut vals = vec![0.0; quad.len() * nc];
    for (q, (d, _)) in quad.iter().enumerate() {
        basis.eval(*d, &mut vals[q * nc..(q + 1) * nc]);
    }
    // max_err[b] = max over i, j < b² of |∫ y_i y_j − δ_ij|.
    let mut err = vec![0.0_f64; n + 1];
    for i in 0..nc {
        for j in 0..=i {
            let g: f64 = quad
                .iter()
                .enumerate()
                .map(|(q, (_, w))| w * vals[q * nc + i] * vals[q * nc + j])
                .sum();
            let e = (g - if i == j { 1.0 } else { 0.0 }).abs();
            let b = band_order(i).0 + 1; // smallest band count containing both
            err[b] = err[b].max(e);
        }
    }
    for b in 1..=n {
        err[b] = err[b].max(err[b - 1]);
        eprintln!("bands {b:2}: max |<y_i,y_j> − δ_ij| = {:.2e}", err[b]);
        if b <= 10 {
            assert!(err[b] < 1e-10, "bands {b}: {}", err[b]);
        } else {
            assert!(err[b] < 1e-9, "bands {b}: {}", err[b]);
        }
    }
}

#[test]
fn smaller_bases_are_prefixes_of_larger_ones() {
    let big = Basis::new(MAX_BANDS);
    let mut rng = Rng::for_element(3, 0);
    for _ in 0..20 {
        let d = random_dir(&mut rng);
        let full = big.eval_vec(d);
        for b in 1..MAX_BANDS {
            let small = Basis::new(b).eval_vec(d);
            assert_eq!(small.len(), b * b);
            assert_eq!(&small[..], &full[..b * b]);
        }
    }
}

#[test]
fn f32_fast_path_agrees_with_f64() {
    let mut rng = Rng::for_element(4, 0);
    let mut y32 = vec![0.0_f32; num_coeffs(MAX_BANDS)];
    for bands in 1..=MAX_BANDS {
        let basis = Basis::new(bands);
        let mut worst = 0.0_f64;
        for _ in 0..200 {
            let d = random_dir(&mut rng).as_vec3().normalize();
            let y64 = basis.eval_vec(d.as_dvec3());
            basis.eval_f32(d, &mut y32);
            for (a, b) in y32.iter().zip(&y64) {
                worst = worst.max((f64::from(*a) - b).abs());
            }
        }
        eprintln!("bands {bands:2}: max |eval_f32 − eval| = {worst:.2e}");
        assert!(worst < 1e-6, "bands {bands}: max f32 error {worst:e}");
    }
    // Poles and axes, where the fast path's polynomials are exact.
    let basis = Basis::new(4);
    for d in [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::Y] {
        basis.eval_f32(d, &mut y32);
        let y64 = basis.eval_vec(d.as_dvec3());
        for (a, b) in y32.iter().zip(&y64) {
            assert!((f64::from(*a) - b).abs() < 1e-6);
        }
    }
}

/// P_l(x) by Bonnet's recurrence.
fn legendre(l: usize, x: f64) -> f64 {
    let (mut p0, mut p1) = (1.0, x);
    if l == 0 {
        return 1.0;
    }
    for k in 2..=l {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    p1
}

#[test]
fn addition_theorem() {
    let basis = Basis::new(MAX_BANDS);
    let mut rng = Rng::for_element(5, 0);
    for _ in 0..100 {
        let (a, b) = (random_dir(&mut rng), random_dir(&mut rng));
        let (ya, yb) = (basis.eval_vec(a), basis.eval_vec(b));
        for l in 0..MAX_BANDS {
            let s: f64 = (index(l, -(l as i64))..=index(l, l as i64))
                .map(|i| ya[i] * yb[i])
                .sum();
            let want = (2 * l + 1) as f64 / (4.0 * PI) * legendre(l, a.dot(b));
            assert!((s - want).abs() < 1e-11, "l={l}: {s} vs {want}");
        }
    }
}

/// A smooth non-band-limited test function: a few von Mises–Fisher-like lobes.
fn lobes(d: DVec3, centres: &[(DVec3, f64, f64)]) -> f64 {
    centres
        .iter()
        .map(|(c, kappa, a)| a * (kappa * (c.dot(d) - 1.0)).exp())
        .sum()
}

#[test]
fn band_energies_are_rotation_invariant() {
    let bands = 8;
    let nc = num_coeffs(bands);
    let basis = Basis::new(bands);
    // Fine enough that the aliasing of the (fast-decaying) higher bands is negligible.
    let quad = sphere_product(40, 80);
    let mut rng = Rng::for_element(6, 0);
    let mut y = vec![0.0; nc];
    for _ in 0..3 {
        let centres: Vec<(DVec3, f64, f64)> = (0..4)
            .map(|_| {
                let c = random_dir(&mut rng);
                (c, 1.0 + 3.0 * rng.next_f64(), rng.next_f64() - 0.3)
            })
            .collect();
        let rot = random_rotation(&mut rng);
        let mut c0 = vec![0.0; nc];
        let mut c1 = vec![0.0; nc];
        for (d, w) in &quad {
            basis.eval(*d, &mut y);
            let (f0, f1) = (lobes(*d, &centres), lobes(rot * *d, &centres));
            for i in 0..nc {
                c0[i] += w * f0 * y[i];
                c1[i] += w * f1 * y[i];
            }
        }
        let mut differs = false;
        for l in 0..bands {
            let r = index(l, -(l as i64))..=index(l, l as i64);
            let e0: f64 = c0[r.clone()].iter().map(|c| c * c).sum();
            let e1: f64 = c1[r.clone()].iter().map(|c| c * c).sum();
            assert!(
                (e0 - e1).abs() < 1e-10 * (1.0 + e0),
                "band {l}: energy {e0} vs rotated {e1}"
            );
            differs |= c0[r.clone()]
                .iter()
                .zip(&c1[r])
                .any(|(a, b)| (a - b).abs() > 1e-4);
        }
        // The rotation really moved the coefficients (otherwise the test is vacuous).
        assert!(differs);
    }
}

#[test]
fn clamped_cosine_projection() {
    let bands = 9; // l ≤ 8
    let nc = num_coeffs(bands);
    let basis = Basis::new(bands);
    let mut rng = Rng::for_element(7, 0);
    // Integrate over the hemisphere around n in n's own frame, where max(n·ω,0)·y_lm(ω) is a
    // polynomial of degree ≤ 9: Gauss–Legendre in cos θ' on [0,1] and uniform φ' are exact.
    let (gx, gw) = gauss_legendre(8);
    let nphi = 20;
    let mut y = vec![0.0; nc];
    for _ in 0..20 {
        let n = random_dir(&mut rng);
        let (t, b) = n.any_orthonormal_pair();
        let mut acc = vec![0.0; nc];
        for (x, w) in gx.iter().zip(&gw) {
            let ct = 0.5 * (x + 1.0);
            let st = (1.0 - ct * ct).sqrt();
            for k in 0..nphi {
                let phi = 2.0 * PI * (k as f64 + 0.5) / nphi as f64;
                let d = t * (st * phi.cos()) + b * (st * phi.sin()) + n * ct;
                basis.eval(d, &mut y);
                let wt = 0.5 * w * 2.0 * PI / nphi as f64 * ct;
                for i in 0..nc {
                    acc[i] += wt * y[i];
                }
            }
        }
        let yn = basis.eval_vec(n);
        for i in 0..nc {
            let (l, _) = band_order(i);
            let want = clamped_cosine_zh(l) * yn[i];
            assert!(
                (acc[i] - want).abs() < 1e-12,
                "l={l} i={i}: {} vs {want}",
                acc[i]
            );
        }
        // And the library's exact unshadowed transfer is that divided by π.
        let mut g = vec![0.0; nc];
        unshadowed_transfer(&basis, n, &mut g);
        for i in 0..nc {
            assert!((g[i] - acc[i] / PI).abs() < 1e-12);
        }
    }
}

#[test]
fn clamped_cosine_formula_matches_the_integral() {
    // Â_l = 2π ∫_0^1 x P_l(x) dx, exact with Gauss–Legendre on [0,1] (degree l+1).
    let (gx, gw) = gauss_legendre(12);
    for l in 0..MAX_BANDS {
        let integral: f64 = gx
            .iter()
            .zip(&gw)
            .map(|(x, w)| {
                let t = 0.5 * (x + 1.0);
                0.5 * w * t * legendre(l, t)
            })
            .sum::<f64>()
            * 2.0
            * PI;
        assert!(
            (clamped_cosine_zh(l) - integral).abs() < 1e-14,
            "l={l}: {} vs {integral}",
            clamped_cosine_zh(l)
        );
    }
    // The table in spec/conventions.md.
    let table = [
        PI,
        2.0 * PI / 3.0,
        PI / 4.0,
        0.0,
        -PI / 24.0,
        0.0,
        PI / 64.0,
        0.0,
        -PI / 128.0,
    ];
    for (l, want) in table.into_iter().enumerate() {
        assert!((clamped_cosine_zh(l) - want).abs() < 1e-15, "l={l}");
    }
}

#[test]
fn index_band_order_round_trip() {
    for i in 0..num_coeffs(MAX_BANDS) {
        let (l, m) = band_order(i);
        assert!(m.unsigned_abs() as usize <= l, "i={i}: l={l} m={m}");
        assert_eq!(index(l, m), i);
    }
    let mut i = 0;
    for l in 0..MAX_BANDS {
        for m in -(l as i64)..=l as i64 {
            assert_eq!(index(l, m), i);
            assert_eq!(band_order(i), (l, m));
            i += 1;
        }
    }
    // Larger indices near perfect squares.
    for l in [100usize, 1000, 1 << 20] {
        assert_eq!(band_order(l * l - 1), (l - 1, (l - 1) as i64));
        assert_eq!(band_order(l * l), (l, -(l as i64)));
    }
}
