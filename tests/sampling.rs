//! Warps (sample, pdf, inverse), the tangent frame, point sets and the RNG.

use glam::{DVec2, DVec3};
use shbake::math::quadrature::{gauss_legendre, sphere_product};
use shbake::math::sampling::{
    cosine_hemisphere, cosine_hemisphere_pdf, frame, invert_cosine_hemisphere,
    invert_uniform_hemisphere, invert_uniform_sphere, to_local, to_world, uniform_hemisphere,
    uniform_hemisphere_pdf, uniform_sphere, uniform_sphere_pdf,
};
use shbake::math::sequence::{fibonacci_square, sphere, unit_square, PointSet, Rng, Strata};
use std::f64::consts::PI;

type Warp = fn(DVec2) -> DVec3;
type Inverse = fn(DVec3) -> DVec2;
type Pdf = fn(DVec3) -> f64;

fn warps() -> [(&'static str, Warp, Inverse, Pdf); 3] {
    [
        (
            "uniform_sphere",
            uniform_sphere,
            invert_uniform_sphere,
            |_| uniform_sphere_pdf(),
        ),
        (
            "uniform_hemisphere",
            uniform_hemisphere,
            invert_uniform_hemisphere,
            |d| {
                if d.z >= 0.0 {
                    uniform_hemisphere_pdf()
                } else {
                    0.0
                }
            },
        ),
        (
            "cosine_hemisphere",
            cosine_hemisphere,
            invert_cosine_hemisphere,
            |d| cosine_hemisphere_pdf(d.z),
        ),
    ]
}

/// Distance on the torus [0,1)² (φ wraps).
fn torus_dist(a: DVec2, b: DVec2) -> f64 {
    let dx = (a.x - b.x).abs();
    let dy = (a.y - b.y).abs();
    dx.max(dy.min(1.0 - dy))
}

#[test]
fn warps_are_unit_and_invert() {
    let mut rng = Rng::for_element(10, 0);
    for (name, warp, inv, _) in warps() {
        for _ in 0..2000 {
            // Keep away from the poles, where φ is undefined.
            let u = DVec2::new(0.001 + 0.998 * rng.next_f64(), rng.next_f64());
            let d = warp(u);
            assert!(
                (d.length() - 1.0).abs() < 1e-12,
                "{name}: |d| = {}",
                d.length()
            );
            if name != "uniform_sphere" {
                assert!(d.z >= 0.0, "{name}: below the horizon");
            }
            let back = inv(d);
            assert!((0.0..1.0).contains(&back.x) && (0.0..1.0).contains(&back.y));
            assert!(torus_dist(back, u) < 1e-9, "{name}: {u} -> {d} -> {back}");
            // And sample ∘ invert on the direction side.
            assert!((warp(back) - d).length() < 1e-9, "{name}");
        }
    }
}

#[test]
fn pdf_is_the_inverse_jacobian_of_the_warp() {
    // |∂ω/∂u₁ × ∂ω/∂u₂| = 1/pdf(ω): the pdf belongs to the warp, not just integrates to 1.
    let mut rng = Rng::for_element(11, 0);
    let h = 1e-6;
    for (name, warp, _, pdf) in warps() {
        for _ in 0..500 {
            let u = DVec2::new(0.01 + 0.98 * rng.next_f64(), 0.01 + 0.98 * rng.next_f64());
            let dx = (warp(u + DVec2::new(h, 0.0)) - warp(u - DVec2::new(h, 0.0))) / (2.0 * h);
            let dy = (warp(u + DVec2::new(0.0, h)) - warp(u - DVec2::new(0.0, h))) / (2.0 * h);
            let jac = dx.cross(dy).length();
            let want = 1.0 / pdf(warp(u));
            assert!(
                (jac - want).abs() < 1e-5 * want,
                "{name} at {u}: jacobian {jac} vs 1/pdf {want}"
            );
        }
    }
}

#[test]
fn pdfs_integrate_to_one() {
    // The integrands are smooth on each hemisphere, so split the rule at the equator (z = 0):
    // Gauss–Legendre in z on [0,1] and [−1,0] × uniform φ.
    let (gx, gw) = gauss_legendre(16);
    let nphi = 16;
    for (name, _, _, pdf) in warps() {
        let mut total = 0.0;
        for sign in [1.0, -1.0] {
            for (x, w) in gx.iter().zip(&gw) {
                let z = sign * 0.5 * (x + 1.0);
                let r = (1.0 - z * z).sqrt();
                for k in 0..nphi {
                    let phi = 2.0 * PI * (k as f64 + 0.5) / nphi as f64;
                    let d = DVec3::new(r * phi.cos(), r * phi.sin(), z);
                    total += 0.5 * w * (2.0 * PI / nphi as f64) * pdf(d);
                }
            }
        }
        assert!((total - 1.0).abs() < 1e-12, "{name}: ∫pdf = {total}");
    }
}

#[test]
fn monte_carlo_moments_of_cos_theta() {
    // E[cos θ], E[cos² θ] under each warp vs the analytic values; tolerance 5σ.
    let n = 40_000;
    let cases: [(&str, Warp, f64, f64); 3] = [
        ("uniform_sphere", uniform_sphere, 0.0, 1.0 / 3.0),
        ("uniform_hemisphere", uniform_hemisphere, 0.5, 1.0 / 3.0),
        ("cosine_hemisphere", cosine_hemisphere, 2.0 / 3.0, 0.5),
    ];
    for (name, warp, m1, m2) in cases {
        let mut rng = Rng::for_element(12, 0);
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let z = warp(rng.next_dvec2()).z;
            s1 += z;
            s2 += z * z;
        }
        let (e1, e2) = (s1 / n as f64, s2 / n as f64);
        let sigma = ((m2 - m1 * m1) / n as f64).sqrt();
        assert!((e1 - m1).abs() < 5.0 * sigma, "{name}: E[cos] {e1} vs {m1}");
        // Var(z²) ≤ 1/4 on [0,1]: a loose 5σ bound.
        assert!(
            (e2 - m2).abs() < 5.0 * (0.25 / n as f64).sqrt(),
            "{name}: E[cos²] {e2} vs {m2}"
        );
    }
}

#[test]
fn frame_is_right_handed_orthonormal_and_round_trips() {
    let mut rng = Rng::for_element(13, 0);
    let mut normals: Vec<DVec3> = (0..500).map(|_| uniform_sphere(rng.next_dvec2())).collect();
    normals.extend([
        DVec3::Z,
        -DVec3::Z,
        DVec3::X,
        DVec3::Y,
        DVec3::new(1e-9, 0.0, -1.0).normalize(),
        DVec3::new(0.0, 1e-12, 1.0).normalize(),
    ]);
    for n in normals {
        let (t, b, nn) = frame(n);
        assert_eq!(nn, n);
        for (a, name) in [(t, "t"), (b, "b")] {
            assert!(
                (a.length() - 1.0).abs() < 1e-12,
                "{name} not unit for n={n}"
            );
            assert!(a.dot(n).abs() < 1e-12, "{name} not ⟂ n for n={n}");
        }
        assert!(t.dot(b).abs() < 1e-12);
        assert!((t.cross(b) - n).length() < 1e-12, "left-handed for n={n}");
        assert!((to_world(DVec3::Z, t, b, n) - n).length() < 1e-15);
        let v = cosine_hemisphere(rng.next_dvec2());
        let w = to_world(v, t, b, n);
        assert!(w.dot(n) >= -1e-15 && (w.dot(n) - v.z).abs() < 1e-12);
        assert!((to_local(w, t, b, n) - v).length() < 1e-12);
    }
}

#[test]
fn rng_is_deterministic_per_seed_and_element() {
    let draw = |seed, el| {
        let mut r = Rng::for_element(seed, el);
        (0..8).map(|_| r.next_u32()).collect::<Vec<_>>()
    };
    assert_eq!(draw(1, 2), draw(1, 2));
    assert_ne!(draw(1, 2), draw(1, 3));
    assert_ne!(draw(1, 2), draw(2, 2));
    assert_ne!(draw(0, 1), draw(1, 0));
    for set in PointSet::ALL {
        let mut a = Vec::new();
        let mut b = Vec::new();
        unit_square(set, 37, &mut Rng::for_element(5, 9), &mut a);
        unit_square(set, 37, &mut Rng::for_element(5, 9), &mut b);
        assert_eq!(a, b, "{set:?}");
        let (mut sa, mut sb) = (Vec::new(), Vec::new());
        sphere(set, 37, &mut Rng::for_element(5, 9), &mut sa);
        sphere(set, 37, &mut Rng::for_element(5, 9), &mut sb);
        assert_eq!(sa, sb, "{set:?}");
        sphere(set, 37, &mut Rng::for_element(5, 10), &mut sb);
        assert_ne!(sa, sb, "{set:?}: elements must decorrelate");
        assert_eq!(PointSet::from_name(set.name()), Some(set));
    }
}

#[test]
fn rng_outputs_are_uniform() {
    // Chi-square over 64 buckets of next_f64 and of the low 6 bits of next_u32, pooled over many
    // elements (streams). df = 63: mean 63, sd ≈ 11.2; the bound 63 + 6·11.2 ≈ 130 is loose.
    let buckets = 64;
    let (elements, draws) = (2000u64, 50);
    let mut hi = vec![0usize; buckets];
    let mut lo = vec![0usize; buckets];
    let mut first = vec![0usize; buckets];
    for el in 0..elements {
        let mut r = Rng::for_element(42, el);
        // The first draw across elements must be uniform too (no seeding artefacts).
        first[(r.next_f64() * buckets as f64) as usize] += 1;
        for _ in 0..draws {
            hi[(r.next_f64() * buckets as f64) as usize] += 1;
            lo[(r.next_u32() & 63) as usize] += 1;
        }
    }
    let chi2 = |counts: &[usize], expect: f64| -> f64 {
        counts
            .iter()
            .map(|&c| (c as f64 - expect).powi(2) / expect)
            .sum()
    };
    let expect = (elements * draws) as f64 / buckets as f64;
    let (c_hi, c_lo) = (chi2(&hi, expect), chi2(&lo, expect));
    let c_first = chi2(&first, elements as f64 / buckets as f64);
    eprintln!("chi² (df 63): high bits {c_hi:.1}, low bits {c_lo:.1}, first draws {c_first:.1}");
    assert!(c_hi < 130.0 && c_lo < 130.0 && c_first < 130.0);
    // A broken generator (all in one bucket) would give ≫ 1000.
    assert!(c_hi > 10.0 && c_lo > 10.0, "suspiciously perfect");
}

#[test]
fn stratified_has_exactly_one_point_per_equal_area_cell() {
    let mut out = Vec::new();
    for n in [1usize, 2, 3, 5, 7, 10, 16, 17, 63, 64, 100, 101, 256, 257] {
        let strata = Strata::new(n);
        assert_eq!(strata.len(), n);
        // The cells tile [0,1)²: equal areas 1/n summing to 1.
        let mut area = 0.0;
        for k in 0..n {
            let (lo, hi) = strata.cell(k);
            let a = (hi - lo).x * (hi - lo).y;
            assert!(
                (a - 1.0 / n as f64).abs() < 1e-14,
                "n={n} cell {k} area {a}"
            );
            assert!(lo.cmpge(DVec2::ZERO).all() && hi.cmple(DVec2::ONE).all());
            area += a;
        }
        assert!((area - 1.0).abs() < 1e-12);
        // Near-square: rows ≈ √n and every row has ≥ rows columns.
        assert_eq!(strata.rows(), n.isqrt());
        for seed in 0..4 {
            unit_square(
                PointSet::Stratified,
                n,
                &mut Rng::for_element(seed, n as u64),
                &mut out,
            );
            assert_eq!(out.len(), n);
            let mut hits = vec![0; n];
            for p in &out {
                assert!((0.0..1.0).contains(&p.x) && (0.0..1.0).contains(&p.y));
                let inside: Vec<usize> = (0..n)
                    .filter(|&k| {
                        let (lo, hi) = strata.cell(k);
                        p.cmpge(lo).all() && p.cmplt(hi).all()
                    })
                    .collect();
                assert_eq!(inside.len(), 1, "n={n}: {p} lies in cells {inside:?}");
                hits[inside[0]] += 1;
            }
            assert!(hits.iter().all(|&h| h == 1), "n={n}: {hits:?}");
        }
    }
}

#[test]
fn all_point_sets_lie_in_the_unit_square_and_on_the_sphere() {
    let mut sq = Vec::with_capacity(1000);
    let mut sp = Vec::new();
    for set in PointSet::ALL {
        for n in [0usize, 1, 2, 13, 256, 1000] {
            for el in 0..5 {
                let cap = sq.capacity();
                unit_square(set, n, &mut Rng::for_element(3, el), &mut sq);
                assert_eq!(sq.len(), n);
                assert!(n > cap || sq.capacity() == cap, "reallocated without need");
                for p in &sq {
                    assert!(
                        (0.0..1.0).contains(&p.x) && (0.0..1.0).contains(&p.y),
                        "{set:?} {p}"
                    );
                }
                sphere(set, n, &mut Rng::for_element(3, el), &mut sp);
                assert_eq!(sp.len(), n);
                for d in &sp {
                    assert!((d.length() - 1.0).abs() < 1e-12);
                }
            }
        }
    }
    // The Fibonacci lattice puts one point in each x-stratum [i/n, (i+1)/n), shifted or not.
    let n = 89;
    fibonacci_square(n, &mut sq);
    let mut strata = vec![0; n];
    for p in &sq {
        strata[(p.x * n as f64) as usize] += 1;
    }
    assert!(strata.iter().all(|&c| c == 1));
    let mut shifted = Vec::new();
    unit_square(
        PointSet::Fibonacci,
        n,
        &mut Rng::for_element(1, 1),
        &mut shifted,
    );
    assert_ne!(shifted, sq);
    let mut strata = vec![0; n];
    for p in &shifted {
        let s = p.x * n as f64 - 0.5;
        // Shifted lattice: x positions stay equally spaced mod 1.
        let k = s.rem_euclid(1.0);
        assert!((k - (shifted[0].x * n as f64 - 0.5).rem_euclid(1.0)).abs() < 1e-9);
        strata[(p.x * n as f64) as usize] += 1;
    }
    assert!(strata.iter().all(|&c| c == 1));
}

/// A smooth function on the sphere with known integral: f(ω) = exp(a·ω) + (b·ω)², ∫ = 4π sinh|a|/|a|
/// + 4π|b|²/3.
fn smooth(d: DVec3, a: DVec3, b: DVec3) -> f64 {
    (a.dot(d)).exp() + b.dot(d).powi(2)
}

#[test]
fn stratified_fibonacci_and_sobol_beat_uniform_on_a_smooth_integral() {
    let n = 256;
    let a = DVec3::new(0.7, -0.4, 0.9);
    let b = DVec3::new(-0.3, 0.8, 0.2);
    let exact = 4.0 * PI * a.length().sinh() / a.length() + 4.0 * PI * b.length_squared() / 3.0;
    // Cross-check the closed form with the product quadrature (guards the test itself).
    let q: f64 = sphere_product(30, 60)
        .iter()
        .map(|(d, w)| w * smooth(*d, a, b))
        .sum();
    assert!((q - exact).abs() < 1e-10 * exact);
    let trials = 40;
    let mut mean_err = [0.0; 4];
    let mut pts = Vec::new();
    for (s, set) in PointSet::ALL.into_iter().enumerate() {
        for seed in 0..trials {
            sphere(set, n, &mut Rng::for_element(seed, 7), &mut pts);
            let est =
                pts.iter().map(|d| smooth(*d, a, b)).sum::<f64>() / uniform_sphere_pdf() / n as f64;
            mean_err[s] += (est - exact).abs() / trials as f64;
        }
    }
    let [uniform, stratified, fibonacci, sobol] = mean_err;
    eprintln!(
        "n={n}, mean |error| over {trials} seeds: uniform {uniform:.2e}, stratified \
         {stratified:.2e}, fibonacci {fibonacci:.2e}, sobol {sobol:.2e} (exact {exact:.4})"
    );
    assert!(sobol < 0.5 * uniform, "sobol {sobol} vs uniform {uniform}");
    assert!(
        stratified < 0.5 * uniform,
        "stratified {stratified} vs uniform {uniform}"
    );
    assert!(
        fibonacci < 0.5 * uniform,
        "fibonacci {fibonacci} vs uniform {uniform}"
    );
}

#[test]
fn stratified_square_feeds_the_cosine_warp_unbiasedly() {
    // ∫ (1/π) cos⁺ θ · z dω = 2/3 estimated with stratified cosine samples: E[z] = 2/3.
    let n = 100;
    let mut pts = Vec::new();
    let mut mean = 0.0;
    let trials = 200;
    for seed in 0..trials {
        unit_square(
            PointSet::Stratified,
            n,
            &mut Rng::for_element(seed, 0),
            &mut pts,
        );
        mean +=
            pts.iter().map(|u| cosine_hemisphere(*u).z).sum::<f64>() / (n as f64 * trials as f64);
    }
    assert!((mean - 2.0 / 3.0).abs() < 1e-3, "{mean}");
}
