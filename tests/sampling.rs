//! Warps (sample, pdf, inverse), the tangent frame, point sets and the RNG.

use crate::common;

use glam::{DVec2, DVec3};
use shbake::math::quadrature::{gauss_legendre, sphere_product};
use shbake::math::sampling::{
    cosine_hemisphere, cosine_hemisphere_pdf, frame, invert_cosine_hemisphere,
    invert_uniform_hemisphere, invert_uniform_sphere, to_local, to_world, uniform_hemisphere,
    uniform_hemisphere_pdf, uniform_sphere, uniform_sphere_pdf, FibonacciCosine,
};
use shbake::math::sequence::{
    fibonacci_square, nested_uniform_scramble, sobol_2d, sphere, unit_square, PointSet, Rng, Strata,
};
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

// ---------------------------------------------------------------------------------------------
// Owen-scrambled Sobol' (Burley 2020, "Practical Hash-based Owen Scrambling", JCGT 9(4))

/// Whether `pts` (32-bit fractions) is a (0,k,2)-net in base 2 for k = log2(len): every
/// elementary interval [a·2^-i, (a+1)·2^-i) × [b·2^-(k−i), (b+1)·2^-(k−i)) of area 2^-k, for
/// every shape i = 0..=k, holds exactly one point. Returns the first failing shape.
fn net_failure(pts: &[(u32, u32)]) -> Option<usize> {
    let n = pts.len();
    assert!(n.is_power_of_two());
    let k = n.trailing_zeros();
    let mut count = vec![0_u32; n];
    for i in 0..=k {
        count.fill(0);
        for &(x, y) in pts {
            // Top i bits of x and top k−i bits of y (shifting by 32 means "no bits").
            let bx = if i == 0 { 0 } else { (x >> (32 - i)) as usize };
            let by = if i == k {
                0
            } else {
                (y >> (32 - (k - i))) as usize
            };
            count[(bx << (k - i)) | by] += 1;
        }
        if count.iter().any(|&c| c != 1) {
            return Some(i as usize);
        }
    }
    None
}

fn to_bits(p: DVec2) -> (u32, u32) {
    // The points are multiples of 2^-32 in [0, 1): exact.
    (
        (p.x * 4_294_967_296.0) as u32,
        (p.y * 4_294_967_296.0) as u32,
    )
}

#[test]
fn sobol_dimension_1_direction_numbers_match_the_published_table() {
    // Joe & Kuo (2008), new-joe-kuo-6.21201, dimension 2 (the first after van der Corput):
    // s = 1, a = 0, m_1 = 1; the recurrence m_k = 2·m_{k−1} ⊕ m_{k−1} gives the published
    // 1, 3, 5, 15, 17, 51, 85, 255, 257, 771, 1285, 3855, 4369, 13107, 21845, 65535 (Bratley &
    // Fox 1988, Table 1, column 2). Direction number v_k = m_k / 2^k as a 32-bit fraction is
    // point 2^(k−1) of the sequence.
    let m: [u32; 16] = [
        1, 3, 5, 15, 17, 51, 85, 255, 257, 771, 1285, 3855, 4369, 13107, 21845, 65535,
    ];
    for (k, &mk) in m.iter().enumerate() {
        let k1 = k as u32 + 1;
        assert_eq!(sobol_2d(1 << k, 1), mk << (32 - k1), "v_{k1}: m = {mk}");
        // Dimension 0 is van der Corput: v_k = 2^-k.
        assert_eq!(sobol_2d(1 << k, 0), 1 << (32 - k1));
    }
    // And the recurrence continues the table past 16 (m_17 = 65537 = 2·65535 ⊕ 65535).
    assert_eq!(sobol_2d(1 << 16, 1), 65537 << 15);
    // The first 8 points (natural order): the standard 2-D Sobol' points.
    let want = [
        (0.0, 0.0),
        (0.5, 0.5),
        (0.25, 0.75),
        (0.75, 0.25),
        (0.125, 0.625),
        (0.625, 0.125),
        (0.375, 0.375),
        (0.875, 0.875),
    ];
    for (i, (x, y)) in want.into_iter().enumerate() {
        let got = (
            f64::from(sobol_2d(i as u32, 0)) / 4_294_967_296.0,
            f64::from(sobol_2d(i as u32, 1)) / 4_294_967_296.0,
        );
        assert_eq!(got, (x, y), "point {i}");
    }
}

#[test]
fn sobol_is_a_0_k_2_net_unscrambled_scrambled_and_in_every_prefix() {
    let kmax = 12;
    // Unscrambled: the first 2^k points, and every aligned block [j·2^k, (j+1)·2^k) (the (0,2)-
    // sequence property), are nets.
    for k in 0..=kmax {
        let n = 1_u32 << k;
        for block in [0_u32, 1, 5, 1000] {
            let pts: Vec<(u32, u32)> = (block * n..(block + 1) * n)
                .map(|i| (sobol_2d(i, 0), sobol_2d(i, 1)))
                .collect();
            assert_eq!(net_failure(&pts), None, "unscrambled k={k} block {block}");
        }
    }
    // A broken set is caught: duplicating a point breaks every shape.
    let mut bad: Vec<(u32, u32)> = (0..16).map(|i| (sobol_2d(i, 0), sobol_2d(i, 1))).collect();
    bad[3] = bad[2];
    assert_eq!(net_failure(&bad), Some(0));
    // Scrambled and shuffled (what the bake draws): every prefix of 2^k points is a net, for
    // many per-vertex scrambles — the index shuffle maps a prefix onto an aligned block, and
    // nested uniform scrambling permutes elementary intervals among themselves.
    let mut pts = Vec::new();
    for el in 0..24 {
        let big = 1 << kmax;
        unit_square(
            PointSet::Sobol,
            big,
            &mut Rng::for_element(99, el),
            &mut pts,
        );
        for k in 0..=kmax {
            let prefix: Vec<(u32, u32)> = pts[..1 << k].iter().map(|&p| to_bits(p)).collect();
            assert_eq!(net_failure(&prefix), None, "element {el}: prefix of 2^{k}");
        }
        // Progressive: the n-point set is the prefix of any larger one.
        let mut short = Vec::new();
        unit_square(
            PointSet::Sobol,
            100,
            &mut Rng::for_element(99, el),
            &mut short,
        );
        assert_eq!(short[..], pts[..100]);
    }
    // Not progressive: stratified and Fibonacci sets of n points are not prefixes of 2n points.
    for set in [PointSet::Stratified, PointSet::Fibonacci] {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        unit_square(set, 64, &mut Rng::for_element(1, 2), &mut a);
        unit_square(set, 128, &mut Rng::for_element(1, 2), &mut b);
        assert_ne!(a[..], b[..64], "{set:?}");
    }
}

#[test]
fn owen_scramble_is_nested_and_uniform() {
    // Nested: values sharing their top b bits still share them after scrambling (Owen's tree of
    // permutations), and the map is a bijection on every block of low bits.
    let mut rng = Rng::for_element(5, 5);
    for _ in 0..2000 {
        let seed = rng.next_u32();
        let (x, y) = (rng.next_u32(), rng.next_u32());
        let common = (x ^ y).leading_zeros();
        let (sx, sy) = (
            nested_uniform_scramble(x, seed),
            nested_uniform_scramble(y, seed),
        );
        assert_eq!(
            (sx ^ sy).leading_zeros(),
            common,
            "{x:#x} {y:#x} seed {seed:#x}"
        );
    }
    for seed in [0_u32, 1, 0xdead_beef] {
        let mut seen = [false; 256];
        for v in 0..256_u32 {
            let s = nested_uniform_scramble(v << 24, seed) >> 24;
            seen[s as usize] = true;
        }
        assert!(
            seen.iter().all(|&s| s),
            "seed {seed:#x}: not a permutation of 8-bit prefixes"
        );
    }
    // Each scrambled point is uniform over [0,1)² (across scrambles): chi² of the first and of
    // the 37th point over an 8×8 grid, 6400 scrambles (df 63; the bound is loose, ≈ 6σ).
    for index in [0_usize, 36] {
        let mut counts = [0_usize; 64];
        let mut pts = Vec::new();
        for el in 0..6400 {
            unit_square(
                PointSet::Sobol,
                index + 1,
                &mut Rng::for_element(3, el),
                &mut pts,
            );
            let p = pts[index];
            counts[(p.x * 8.0) as usize * 8 + (p.y * 8.0) as usize] += 1;
        }
        let chi2: f64 = counts
            .iter()
            .map(|&c| (c as f64 - 100.0).powi(2) / 100.0)
            .sum();
        eprintln!("sobol point {index}: chi² {chi2:.1} (df 63)");
        assert!(chi2 < 130.0, "point {index}: chi² {chi2}");
    }
}

// ---------------------------------------------------------------------------------------------
// Per-vertex determinism of every sampler × importance, and where the choice is recorded

fn small_scene() -> shbake::scene::Scene {
    use shbake::samples::{cuboid, plane, sphere as uv_sphere};
    common::scene_of(vec![
        plane(1.5, 12),
        uv_sphere(glam::Vec3::new(-0.4, 0.5, 0.2), 0.5, 8),
        cuboid(
            glam::Vec3::new(0.2, 0.0, -0.8),
            glam::Vec3::new(0.9, 0.6, -0.2),
        ),
    ])
}

#[test]
fn a_vertex_result_depends_on_nothing_but_seed_and_vertex() {
    use shbake::transfer::{bake_vertices, Importance, TransferKind, TransferOptions};
    let scene = small_scene();
    let total: usize = scene.placements.iter().map(|p| p.positions.len()).sum();
    let flat = |t: &shbake::transfer::Transfer| -> Vec<u32> {
        t.coeffs.iter().flatten().map(|v| v.to_bits()).collect()
    };
    for sampler in PointSet::ALL {
        for importance in Importance::ALL {
            let opts = TransferOptions {
                kind: TransferKind::Shadowed,
                bands: 3,
                samples: 37,
                seed: 4,
                sampler,
                importance,
                ..TransferOptions::default()
            };
            let pool = |k: usize| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(k)
                    .build()
                    .expect("pool")
            };
            let all = pool(1).install(|| bake_vertices(&scene, &opts, &|_| true, &|_| {}));
            let all2 = pool(2).install(|| bake_vertices(&scene, &opts, &|_| true, &|_| {}));
            assert_eq!(
                flat(&all),
                flat(&all2),
                "{sampler:?} {importance:?}: threads"
            );
            // Baking only every third vertex (another set of neighbours in each work chunk)
            // gives those vertices exactly the same bits, the others zero.
            let some = pool(2).install(|| bake_vertices(&scene, &opts, &|g| g % 3 == 1, &|_| {}));
            let (a, s) = (flat(&all), flat(&some));
            for g in 0..total {
                let (va, vs) = (&a[g * 9..g * 9 + 9], &s[g * 9..g * 9 + 9]);
                if g % 3 == 1 {
                    assert_eq!(va, vs, "{sampler:?} {importance:?}: vertex {g}");
                } else {
                    assert!(vs.iter().all(|&b| b == 0), "unselected vertex {g}");
                }
            }
            // The options matter: another sampler or warp changes the noise.
            assert!(a.iter().any(|&b| b != 0));
            let other = TransferOptions {
                importance: match importance {
                    Importance::Cosine => Importance::Uniform,
                    Importance::Uniform => Importance::Cosine,
                },
                ..opts.clone()
            };
            assert_ne!(a, flat(&bake_vertices(&scene, &other, &|_| true, &|_| {})));
        }
    }
}

#[test]
fn sampler_and_importance_are_recorded_in_the_extension_and_shard_headers() {
    use shbake::bake::{self, BakeOptions, EnvInput};
    use shbake::shard::{self, Shard};
    use shbake::transfer::{Importance, TransferKind, TransferOptions};
    let dir = common::tempdir();
    shbake::samples::write_sample_scene(dir.path(), "scene").expect("sample scene");
    let input = dir.path().join("scene.gltf");
    let env = [EnvInput::default_env(32, 16)];
    let opts = |kind, sampler, importance| BakeOptions {
        transfer: TransferOptions {
            kind,
            bands: 2,
            samples: 4,
            sampler,
            importance,
            ..TransferOptions::default()
        },
        ..BakeOptions::default()
    };
    let cases = [
        (
            TransferKind::Shadowed,
            PointSet::Fibonacci,
            Importance::Uniform,
            Some(("fibonacci", "uniform")),
        ),
        (
            TransferKind::Shadowed,
            PointSet::Sobol,
            Importance::Cosine,
            Some(("sobol", "cosine")),
        ),
        // Interreflection always warps by cosine; unshadowed traces no rays.
        (
            TransferKind::Interreflected,
            PointSet::Uniform,
            Importance::Uniform,
            Some(("uniform", "cosine")),
        ),
        (
            TransferKind::Unshadowed,
            PointSet::Sobol,
            Importance::Uniform,
            None,
        ),
    ];
    for (kind, sampler, importance, want) in cases {
        let out = dir.path().join("out.glb");
        let o = opts(kind, sampler, importance);
        let o = BakeOptions {
            transfer: TransferOptions {
                bounces: 1,
                ..o.transfer
            },
            ..o
        };
        bake::bake(&input, &out, &env, &o, &|_, _| {}).expect("bake");
        let bytes = std::fs::read(&out).expect("read");
        let jlen = u32::from_le_bytes(bytes[12..16].try_into().expect("len")) as usize;
        let json: serde_json::Value = serde_json::from_slice(&bytes[20..20 + jlen]).expect("json");
        let ext = &json["meshes"][0]["primitives"][0]["extensions"]["EXT_sh_radiance_transfer"];
        let got = ext["sampler"].as_str().zip(ext["importance"].as_str());
        assert_eq!(got, want, "{kind:?}");
    }
    // Shards: the header carries both, and merge refuses a mix with a message naming them.
    let a = opts(TransferKind::Shadowed, PointSet::Sobol, Importance::Cosine);
    let b = opts(
        TransferKind::Shadowed,
        PointSet::Stratified,
        Importance::Cosine,
    );
    let p0 = shard::bake_partial(&input, &a, Shard { k: 0, n: 2 }, &|_, _| {}).expect("shard 0");
    let p1 = shard::bake_partial(&input, &b, Shard { k: 1, n: 2 }, &|_, _| {}).expect("shard 1");
    let path = dir.path().join("p0.shpart");
    shard::write(&path, &p0).expect("write");
    let back = shard::read(&path).expect("read");
    assert_eq!(back, p0);
    assert_eq!(
        (back.sampler, back.importance),
        (PointSet::Sobol, Importance::Cosine)
    );
    let err = shard::merge(&[p0.clone(), p1.clone()]).expect_err("mixed samplers");
    assert!(err.to_string().contains("sampler"), "{err}");
    let asset = shbake::scene::asset::read(&input).expect("asset");
    let scene = shbake::scene::import::import(&asset, None).expect("import");
    let p1a = shard::bake_partial(&input, &a, Shard { k: 1, n: 2 }, &|_, _| {}).expect("shard 1");
    let err = shard::merge_for(&scene, &b.transfer, &[p0.clone(), p1a.clone()])
        .expect_err("asked for stratified");
    assert!(err.to_string().contains("--sampler sobol"), "{err}");
    assert!(shard::merge_for(&scene, &a.transfer, &[p0, p1a]).is_ok());
    // Version-1 files (no sampler bytes) are refused as unsupported, not misread.
    let mut old = std::fs::read(&path).expect("read");
    old[8..12].copy_from_slice(&1_u32.to_le_bytes());
    let err = shard::Partial::from_bytes(&path, &old).expect_err("version 1");
    assert!(err.to_string().contains("version 1"), "{err}");
}

#[test]
fn the_command_line_default_sampler_is_the_library_default() {
    use shbake::transfer::{DEFAULT_IMPORTANCE, DEFAULT_SAMPLER};
    let dir = common::tempdir();
    shbake::samples::write_sample_scene(dir.path(), "scene").expect("sample scene");
    let out = dir.path().join("out.gltf");
    let input = dir.path().join("scene.gltf");
    let (input, out_arg) = (input.to_str().expect("utf-8"), out.to_str().expect("utf-8"));
    let run = common::shbake(&[
        "bake",
        input,
        "--samples",
        "2",
        "--bands",
        "1",
        "-o",
        out_arg,
    ]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let json = common::json_of(&out);
    let ext = &json["meshes"][0]["primitives"][0]["extensions"]["EXT_sh_radiance_transfer"];
    assert_eq!(ext["sampler"], DEFAULT_SAMPLER.name());
    assert_eq!(ext["importance"], DEFAULT_IMPORTANCE.name());
    assert_eq!(
        shbake::transfer::TransferOptions::default().sampler,
        DEFAULT_SAMPLER
    );
}

/// The prepared Fibonacci directions are the warped lattice points of `unit_square`'s
/// Fibonacci set for the same RNG draw (angle addition instead of one sincos per point), for
/// several sizes and shifts, wrap-around included. The bound is the lattice's own rounding:
/// frac(i/Φ + s.y) loses log2(i) bits of s.y (about 1e-13 rad at i = 1000), which the
/// prepared azimuths, wrapped before the shift is added, do not.
#[test]
fn fibonacci_cosine_directions_are_the_warped_lattice() {
    let mut worst = 0.0_f64;
    for n in [1, 2, 7, 64, 256, 1000] {
        let fib = FibonacciCosine::new(n);
        assert_eq!(fib.len(), n);
        for seed in 0..20 {
            let mut rng = Rng::for_element(seed, n as u64);
            let mut points = Vec::new();
            unit_square(PointSet::Fibonacci, n, &mut rng.clone(), &mut points);
            let shift = rng.next_dvec2();
            let mut got = Vec::new();
            fib.directions(shift, |d| got.push(d));
            assert_eq!(got.len(), n);
            for (p, d) in points.iter().zip(&got) {
                let want = cosine_hemisphere(*p);
                worst = worst.max((want - *d).abs().max_element());
                assert!((d.length() - 1.0).abs() < 1e-14, "not unit: {d:?}");
                assert!(d.z >= 0.0);
            }
        }
    }
    assert!(worst < 1e-12, "largest difference {worst:e}");
    eprintln!("largest difference {worst:e}");
}
