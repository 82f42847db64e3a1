//! Tests of the CPU preview renderer against independent geometry: a hand-written pinhole
//! projection (no matrices), ray casting for the perspective-correct colour, the published
//! ACES / sRGB formulas, and a PNG decode.

// Per-channel index loops read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use crate::common::tempdir;
use glam::Vec3;
use shbake::render::{self, tone, Camera, Image, Mesh, Options, ToneMap};

// ---------- independent camera model (three.js PerspectiveCamera, written without matrices) ----------

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn normalize(a: V3) -> V3 {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}
fn v3(v: Vec3) -> V3 {
    [f64::from(v.x), f64::from(v.y), f64::from(v.z)]
}

/// Orthonormal camera frame: (right, up, forward).
fn frame(cam: &Camera) -> (V3, V3, V3) {
    let f = normalize(sub(v3(cam.target), v3(cam.eye)));
    let r = normalize(cross(f, v3(cam.up)));
    let u = cross(r, f);
    (r, u, f)
}

/// Pixel coordinates (row 0 at top) and view depth of world point `p`; `None` behind the eye.
fn project(cam: &Camera, p: V3, w: u32, h: u32) -> Option<(f64, f64, f64)> {
    let (r, u, f) = frame(cam);
    let d = sub(p, v3(cam.eye));
    let (xc, yc, zc) = (dot(d, r), dot(d, u), dot(d, f));
    if zc <= 0.0 {
        return None;
    }
    let t = (f64::from(cam.fov_y_deg) * std::f64::consts::PI / 360.0).tan();
    let aspect = f64::from(w) / f64::from(h);
    let nx = xc / (zc * t * aspect);
    let ny = yc / (zc * t);
    Some((
        (nx + 1.0) * 0.5 * f64::from(w),
        (1.0 - ny) * 0.5 * f64::from(h),
        zc,
    ))
}

/// Snap to the documented 1/256-pixel grid.
fn snap(x: f64) -> f64 {
    (x * 256.0).round() / 256.0
}

/// Ray from the eye through pixel centre (i + 0.5, j + 0.5).
fn pixel_ray(cam: &Camera, i: u32, j: u32, w: u32, h: u32) -> V3 {
    let (r, u, f) = frame(cam);
    let t = (f64::from(cam.fov_y_deg) * std::f64::consts::PI / 360.0).tan();
    let aspect = f64::from(w) / f64::from(h);
    let nx = (f64::from(i) + 0.5) / f64::from(w) * 2.0 - 1.0;
    let ny = 1.0 - (f64::from(j) + 0.5) / f64::from(h) * 2.0;
    let (a, b) = (nx * t * aspect, ny * t);
    normalize([
        f[0] + a * r[0] + b * u[0],
        f[1] + a * r[1] + b * u[1],
        f[2] + a * r[2] + b * u[2],
    ])
}

/// World barycentrics of the ray–plane hit with triangle `t` (Cramer's rule), plus ray distance.
fn ray_bary(o: V3, d: V3, t: [V3; 3]) -> Option<([f64; 3], f64)> {
    let e1 = sub(t[1], t[0]);
    let e2 = sub(t[2], t[0]);
    let pv = cross(d, e2);
    let det = dot(e1, pv);
    if det.abs() < 1e-300 {
        return None;
    }
    let s = sub(o, t[0]);
    let b1 = dot(s, pv) / det;
    let q = cross(s, e1);
    let b2 = dot(d, q) / det;
    let dist = dot(e2, q) / det;
    Some(([1.0 - b1 - b2, b1, b2], dist))
}

/// Is pixel centre `p` covered by screen triangle `v` under the top-left rule? Written from the
/// rule's definition: strictly inside, or on a top edge (horizontal, third vertex below it in
/// y-down coordinates) or a left edge (third vertex to the right of the edge's line).
fn covers(v: [(f64, f64); 3], p: (f64, f64)) -> bool {
    let side = |a: (f64, f64), b: (f64, f64), q: (f64, f64)| {
        (b.0 - a.0) * (q.1 - a.1) - (b.1 - a.1) * (q.0 - a.0)
    };
    if side(v[0], v[1], v[2]) == 0.0 {
        return false;
    }
    for k in 0..3 {
        let (a, b, c) = (v[k], v[(k + 1) % 3], v[(k + 2) % 3]);
        let sp = side(a, b, p);
        let sc = side(a, b, c);
        if sp == 0.0 {
            let top_or_left = if a.1 == b.1 {
                c.1 > a.1
            } else {
                let x_edge = a.0 + (b.0 - a.0) * (c.1 - a.1) / (b.1 - a.1);
                c.0 > x_edge
            };
            if !top_or_left {
                return false;
            }
        } else if (sp > 0.0) != (sc > 0.0) {
            return false;
        }
    }
    true
}

fn expected_coverage(cam: &Camera, tri: [V3; 3], w: u32, h: u32) -> Vec<bool> {
    let s = tri.map(|p| {
        let (x, y, _) = project(cam, p, w, h).expect("test triangle in front of camera");
        (snap(x), snap(y))
    });
    let mut out = vec![false; (w * h) as usize];
    for j in 0..h {
        for i in 0..w {
            out[(j * w + i) as usize] = covers(s, (f64::from(i) + 0.5, f64::from(j) + 0.5));
        }
    }
    out
}

// ---------- helpers ----------

fn opts(w: u32, h: u32) -> Options {
    Options {
        width: w,
        height: h,
        exposure: 1.0,
        background: [0.0; 3],
        tone_map: ToneMap::Linear,
    }
}

fn cam(eye: [f32; 3], target: [f32; 3], fov: f32) -> Camera {
    Camera {
        eye: Vec3::from(eye),
        target: Vec3::from(target),
        up: Vec3::Y,
        fov_y_deg: fov,
        near: 0.1,
        far: 100.0,
    }
}

/// Exact camera: eye (0,0,1), 90° fov, so world (x, y, 0) ↦ pixel ((x+1)·w/2, (1−y)·h/2).
fn exact_cam() -> Camera {
    cam([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], 90.0)
}
/// World point on z = 0 that the exact camera maps to pixel coordinates (px, py) in a 32×32 image.
fn at_px(px: f64, py: f64) -> Vec3 {
    Vec3::new((px / 16.0 - 1.0) as f32, (1.0 - py / 16.0) as f32, 0.0)
}

fn render1(
    positions: &[Vec3],
    tris: &[[u32; 3]],
    rad: &[[f32; 3]],
    c: &Camera,
    o: &Options,
) -> Image {
    render::render(
        &[Mesh {
            positions,
            triangles: tris,
            radiance: rad,
        }],
        c,
        o,
    )
    .expect("render")
}

fn check_coverage(c: &Camera, pos: [Vec3; 3], w: u32, h: u32) -> usize {
    let rad = [[0.5f32; 3]; 3];
    let img = render1(&pos, &[[0, 1, 2]], &rad, c, &opts(w, h));
    let exp = expected_coverage(c, pos.map(v3), w, h);
    let mut mismatches = Vec::new();
    for (k, (&f, &e)) in img.fragments.iter().zip(&exp).enumerate() {
        if (f == 1) != e || f > 1 {
            mismatches.push((k as u32 % w, k as u32 / w, f, e));
        }
    }
    assert!(
        mismatches.is_empty(),
        "coverage mismatches (x, y, got, expected): {mismatches:?}"
    );
    exp.iter().filter(|&&e| e).count()
}

// ---------- coverage and fill rule ----------

#[test]
fn single_triangle_coverage_matches_projection() {
    // Generic triangles, off-axis cameras, non-square images.
    let c1 = cam([0.3, 0.2, 3.0], [0.0, 0.0, 0.0], 50.0);
    let n1 = check_coverage(
        &c1,
        [
            Vec3::new(-0.9, -0.7, 0.1),
            Vec3::new(0.8, -0.4, -0.2),
            Vec3::new(0.1, 0.85, 0.0),
        ],
        64,
        48,
    );
    assert!(
        n1 > 300,
        "triangle should cover a good part of the image, got {n1}"
    );
    let c2 = cam([2.0, 1.5, 2.5], [0.1, -0.1, 0.0], 35.0);
    let n2 = check_coverage(
        &c2,
        [
            Vec3::new(-0.5, 0.0, 0.5),
            Vec3::new(0.6, -0.3, 0.2),
            Vec3::new(0.0, 0.7, -0.6),
        ],
        40,
        72,
    );
    assert!(n2 > 100, "got {n2}");
}

#[test]
fn fill_rule_on_exact_pixel_centres() {
    // Right triangle with vertices on pixel centres (4.5,4.5), (20.5,4.5), (4.5,20.5): the top edge
    // and the left edge are included, the hypotenuse x + y = 25 (a bottom-right edge) is not.
    // Covered centres (i+½, j+½): i, j ≥ 4 and i + j < 24 → 16·17/2 = 136.
    let c = exact_cam();
    let pos = [at_px(4.5, 4.5), at_px(20.5, 4.5), at_px(4.5, 20.5)];
    assert_eq!(check_coverage(&c, pos, 32, 32), 136);
    // Reversed winding (back face): same pixels.
    let rev = [pos[0], pos[2], pos[1]];
    assert_eq!(check_coverage(&c, rev, 32, 32), 136);
    // The mirrored triangle (27.5,27.5), (11.5,27.5), (27.5,11.5): now the axis edges are bottom
    // and right (excluded) and the hypotenuse x + y = 39 is a left edge (included): centres with
    // i, j ≤ 26 and i + j ≥ 38, i.e. Σ_{i=12}^{26} (i − 11) = 120.
    let m = [at_px(27.5, 27.5), at_px(11.5, 27.5), at_px(27.5, 11.5)];
    assert_eq!(check_coverage(&c, m, 32, 32), 120);
}

#[test]
fn shared_edges_are_watertight() {
    // A fan of 8 triangles around a vertex on a pixel centre, spokes through pixel centres:
    // every pixel strictly inside the octagon is written exactly once.
    let c = exact_cam();
    let centre = (16.5, 15.5);
    let rim: Vec<(f64, f64)> = [
        (12, 0),
        (9, 9),
        (0, 12),
        (-9, 9),
        (-12, 0),
        (-9, -9),
        (0, -12),
        (9, -9),
    ]
    .iter()
    .map(|&(dx, dy)| (centre.0 + f64::from(dx), centre.1 + f64::from(dy)))
    .collect();
    let mut pos = vec![at_px(centre.0, centre.1)];
    pos.extend(rim.iter().map(|&(x, y)| at_px(x, y)));
    let tris: Vec<[u32; 3]> = (0..8u32).map(|k| [0, 1 + k, 1 + (k + 1) % 8]).collect();
    let rad = vec![[1.0f32; 3]; pos.len()];
    let img = render1(&pos, &tris, &rad, &c, &opts(32, 32));
    assert!(
        img.fragments.iter().all(|&f| f <= 1),
        "a pixel was written twice"
    );
    let inside = |p: (f64, f64)| {
        (0..8).all(|k| {
            let (a, b) = (rim[k], rim[(k + 1) % 8]);
            // Rim is counter-clockwise in y-down coordinates? Use the sign of the centre.
            let s = |q: (f64, f64)| (b.0 - a.0) * (q.1 - a.1) - (b.1 - a.1) * (q.0 - a.0);
            s(p) * s(centre) > 0.0
        })
    };
    let mut interior = 0;
    for j in 0..32u32 {
        for i in 0..32u32 {
            let p = (f64::from(i) + 0.5, f64::from(j) + 0.5);
            if inside(p) {
                interior += 1;
                assert_eq!(img.fragments[(j * 32 + i) as usize], 1, "gap at ({i},{j})");
            }
        }
    }
    assert!(interior > 300, "interior {interior}");

    // A perspective grid of 6×6 quads on a tilted plane, seen obliquely.
    let c = cam([0.7, 1.9, 2.6], [0.0, 0.0, 0.0], 55.0);
    let n = 6;
    let corner = |u: f64, v: f64| -> V3 { [u * 2.0 - 1.0, 0.25 * (u - v), v * 2.0 - 1.0] };
    let mut pos = Vec::new();
    for b in 0..=n {
        for a in 0..=n {
            let p = corner(f64::from(a) / f64::from(n), f64::from(b) / f64::from(n));
            pos.push(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32));
        }
    }
    let mut tris = Vec::new();
    for b in 0..n {
        for a in 0..n {
            let i = b * (n + 1) + a;
            // Alternate diagonals, mixed windings.
            if (a + b) % 2 == 0 {
                tris.push([i, i + 1, i + n + 2]);
                tris.push([i, i + n + 1, i + n + 2]);
            } else {
                tris.push([i, i + 1, i + n + 1]);
                tris.push([i + 1, i + n + 2, i + n + 1]);
            }
        }
    }
    let rad = vec![[0.3f32; 3]; pos.len()];
    let (w, h) = (96, 80);
    let img = render1(&pos, &tris, &rad, &c, &opts(w, h));
    assert!(
        img.fragments.iter().all(|&f| f <= 1),
        "a pixel was written twice"
    );
    let quad: Vec<(f64, f64)> = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
        .iter()
        .map(|&(u, v)| {
            let (x, y, _) = project(&c, corner(u, v), w, h).expect("in front");
            (x, y)
        })
        .collect();
    let centroid = (
        quad.iter().map(|p| p.0).sum::<f64>() / 4.0,
        quad.iter().map(|p| p.1).sum::<f64>() / 4.0,
    );
    // Signed distance (pixels) inside the projected outline; snapping moves edges ≤ 1/256 px.
    let inside_by = |p: (f64, f64)| {
        (0..4)
            .map(|k| {
                let (a, b) = (quad[k], quad[(k + 1) % 4]);
                let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
                let s =
                    |q: (f64, f64)| ((b.0 - a.0) * (q.1 - a.1) - (b.1 - a.1) * (q.0 - a.0)) / len;
                s(p) * s(centroid).signum()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let (mut inner, mut outer) = (0, 0);
    for j in 0..h {
        for i in 0..w {
            let d = inside_by((f64::from(i) + 0.5, f64::from(j) + 0.5));
            let f = img.fragments[(j * w + i) as usize];
            if d > 0.02 {
                inner += 1;
                assert_eq!(f, 1, "gap at ({i},{j})");
            } else if d < -0.02 {
                outer += 1;
                assert_eq!(f, 0, "spill at ({i},{j})");
            }
        }
    }
    assert!(inner > 1000 && outer > 1000, "inner {inner} outer {outer}");
}

// ---------- interpolation ----------

#[test]
fn colour_is_perspective_correct() {
    // A triangle strongly tilted in depth: affine screen-space interpolation would be off by ~0.1.
    let c = cam([0.0, 0.4, 2.0], [0.0, 0.0, -1.0], 60.0);
    let tri = [
        Vec3::new(-1.2, -0.6, 0.8),
        Vec3::new(1.0, -0.5, 0.5),
        Vec3::new(0.1, 0.6, -6.0),
    ];
    let rad = [[1.0f32, 0.0, 0.2], [0.0, 1.0, 0.4], [0.0, 0.0, 3.0]];
    let (w, h) = (80, 60);
    let img = render1(&tri, &[[0, 1, 2]], &rad, &c, &opts(w, h));
    let wt = tri.map(v3);
    let (mut n, mut max_err, mut max_affine_gap) = (0, 0f64, 0f64);
    // Affine (screen-space) barycentrics, to show the test can tell the two apart.
    let s = wt.map(|p| {
        let (x, y, _) = project(&c, p, w, h).expect("in front");
        (x, y)
    });
    let area = (s[1].0 - s[0].0) * (s[2].1 - s[0].1) - (s[1].1 - s[0].1) * (s[2].0 - s[0].0);
    for j in 0..h {
        for i in 0..w {
            let k = (j * w + i) as usize;
            if img.fragments[k] == 0 {
                continue;
            }
            n += 1;
            let d = pixel_ray(&c, i, j, w, h);
            let (b, _) = ray_bary(v3(c.eye), d, wt).expect("ray hits plane");
            let p = (f64::from(i) + 0.5, f64::from(j) + 0.5);
            let e = |a: (f64, f64), bb: (f64, f64)| {
                (bb.0 - a.0) * (p.1 - a.1) - (bb.1 - a.1) * (p.0 - a.0)
            };
            let aff = [
                e(s[1], s[2]) / area,
                e(s[2], s[0]) / area,
                e(s[0], s[1]) / area,
            ];
            for ch in 0..3 {
                let want: f64 = (0..3).map(|v| b[v] * f64::from(rad[v][ch])).sum();
                let affine: f64 = (0..3).map(|v| aff[v] * f64::from(rad[v][ch])).sum();
                let got = f64::from(img.linear[k][ch]);
                max_err = max_err.max((got - want).abs());
                max_affine_gap = max_affine_gap.max((affine - want).abs());
            }
        }
    }
    eprintln!(
        "perspective-correct: {n} px, max |err| {max_err:.2e}, max affine gap {max_affine_gap:.3}"
    );
    assert!(n > 500, "{n}");
    // Snapping moves vertices ≤ 1/512 px; the colour gradient is < 0.5 per pixel.
    assert!(max_err < 2e-3, "max error {max_err}");
    assert!(
        max_affine_gap > 0.05,
        "test triangle not tilted enough: {max_affine_gap}"
    );
}

#[test]
fn depth_test_keeps_nearest_in_any_order() {
    let c = cam([0.0, 0.0, 3.0], [0.0, 0.0, 0.0], 45.0);
    let near = [
        Vec3::new(-0.6, -0.6, 0.5),
        Vec3::new(0.6, -0.6, 0.5),
        Vec3::new(0.0, 0.6, 0.5),
    ];
    let far = [
        Vec3::new(-1.0, 0.8, -0.5),
        Vec3::new(-1.0, -1.0, -0.5),
        Vec3::new(1.0, -0.2, -0.5),
    ];
    let red = [[1.0f32, 0.0, 0.0]; 3];
    let blue = [[0.0f32, 0.0, 1.0]; 3];
    let (w, h) = (64, 64);
    let o = opts(w, h);
    for near_first in [true, false] {
        let mn = Mesh {
            positions: &near,
            triangles: &[[0, 1, 2]],
            radiance: &red,
        };
        let mf = Mesh {
            positions: &far,
            triangles: &[[0, 2, 1]],
            radiance: &blue,
        };
        let meshes = if near_first { [mn, mf] } else { [mf, mn] };
        let img = render::render(&meshes, &c, &o).expect("render");
        let cov_n = expected_coverage(&c, near.map(v3), w, h);
        let cov_f = expected_coverage(&c, far.map(v3), w, h);
        let mut overlap = 0;
        for k in 0..(w * h) as usize {
            let want = if cov_n[k] {
                [255, 0, 0]
            } else if cov_f[k] {
                [0, 0, 255]
            } else {
                [0, 0, 0]
            };
            overlap += usize::from(cov_n[k] && cov_f[k]);
            assert_eq!(
                &img.rgb8[3 * k..3 * k + 3],
                &want,
                "pixel {k}, near_first {near_first}"
            );
        }
        assert!(overlap > 100, "overlap {overlap}");
    }
}

// ---------- clipping ----------

#[test]
fn near_plane_clipping_is_exact_and_finite() {
    // A huge ground triangle (y = −1) reaching behind the eye, radiance affine in world x, z.
    let c = Camera {
        near: 0.05,
        far: 50.0,
        ..cam([0.0, 0.0, 0.0], [0.0, -0.2, -1.0], 70.0)
    };
    let f = |p: Vec3| [1.0 + 0.02 * p.x, 1.0 + 0.015 * p.z, 0.5];
    let pos = [
        Vec3::new(-30.0, -1.0, 20.0),
        Vec3::new(30.0, -1.0, 20.0),
        Vec3::new(0.0, -1.0, -30.0),
    ];
    // A second, vertical quad crossing the near plane, split along an edge that crosses it too.
    let quad = [
        Vec3::new(0.3, -0.8, 2.0),
        Vec3::new(0.3, -0.8, -3.0),
        Vec3::new(0.3, 0.8, -3.0),
        Vec3::new(0.3, 0.8, 2.0),
    ];
    let rad: Vec<[f32; 3]> = pos.iter().map(|&p| f(p)).collect();
    let qrad: Vec<[f32; 3]> = quad.iter().map(|&p| f(p)).collect();
    let (w, h) = (64, 48);
    let img = render::render(
        &[
            Mesh {
                positions: &pos,
                triangles: &[[0, 1, 2]],
                radiance: &rad,
            },
            Mesh {
                positions: &quad,
                triangles: &[[0, 1, 2], [0, 2, 3]],
                radiance: &qrad,
            },
        ],
        &c,
        &opts(w, h),
    )
    .expect("render");
    assert!(img.linear.iter().flatten().all(|v| v.is_finite()));
    let ground = pos.map(v3);
    let walls = [
        [quad[0], quad[1], quad[2]].map(v3),
        [quad[0], quad[2], quad[3]].map(v3),
    ];
    let (mut n, mut max_err) = (0, 0f64);
    for j in 0..h {
        for i in 0..w {
            let k = (j * w + i) as usize;
            let d = pixel_ray(&c, i, j, w, h);
            // Nearest clear hit among the three triangles; pixels with a hit near a triangle
            // edge or the near/far plane are ambiguous (snapping) and are skipped.
            let fwd = frame(&c).2;
            let mut best: Option<(f64, V3)> = None;
            let mut ambiguous = false;
            for t in std::iter::once(ground).chain(walls) {
                let Some((b, dist)) = ray_bary(v3(c.eye), d, t) else {
                    continue;
                };
                let depth = dist * dot(d, fwd);
                let bmin = b.iter().copied().fold(f64::INFINITY, f64::min);
                if bmin < -1e-3 || !(0.04..=51.0).contains(&depth) {
                    continue;
                }
                if bmin < 1e-3 || !(0.06..=49.0).contains(&depth) {
                    ambiguous = true;
                    continue;
                }
                let p = [0, 1, 2].map(|a| d[a] * dist);
                if best.is_none_or(|(bd, _)| dist < bd) {
                    best = Some((dist, p));
                }
            }
            if ambiguous {
                continue;
            }
            match best {
                None => assert_eq!(img.fragments[k], 0, "pixel {i},{j} should be empty"),
                Some((_, p)) => {
                    n += 1;
                    assert!(img.fragments[k] > 0, "pixel {i},{j} should be covered");
                    let want = f(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32));
                    for ch in 0..3 {
                        let e = (f64::from(img.linear[k][ch]) - f64::from(want[ch])).abs();
                        max_err = max_err.max(e);
                    }
                }
            }
        }
    }
    eprintln!("clipped: {n} px checked, max |err| {max_err:.2e}");
    assert!(n > 1000, "{n}");
    assert!(max_err < 1e-3, "max error {max_err}");
    // Above the horizon (top rows) nothing but the wall; the top-left corner is empty sky.
    assert_eq!(img.fragments[0], 0);
}

#[test]
fn triangle_behind_camera_renders_nothing() {
    let c = cam([0.0, 0.0, 0.0], [0.0, 0.0, -1.0], 60.0);
    let o = Options {
        background: [0.2, 0.3, 0.4],
        ..opts(32, 24)
    };
    // Behind the eye: a mirror image of a visible triangle, and one spanning the eye plane's back.
    let behind = [
        Vec3::new(-1.0, -1.0, 2.0),
        Vec3::new(1.0, -1.0, 2.0),
        Vec3::new(0.0, 1.0, 2.0),
    ];
    let rad = [[5.0f32; 3]; 3];
    let img = render1(&behind, &[[0, 1, 2]], &rad, &c, &o);
    assert!(img.fragments.iter().all(|&f| f == 0));
    let bg = o
        .background
        .map(|x| tone::quantize_u8(tone::srgb_oetf(f64::from(x))));
    assert!(img.rgb8.chunks(3).all(|p| p == bg));
    // In front of the eye but nearer than the near plane (0.1): clipped away entirely.
    let too_near = behind.map(|p| Vec3::new(p.x * 0.02, p.y * 0.02, -0.05));
    let img = render1(&too_near, &[[0, 1, 2]], &rad, &c, &o);
    assert!(
        img.fragments.iter().all(|&f| f == 0),
        "geometry nearer than `near` was drawn"
    );
    // Straddling the near plane: only the part beyond it is drawn. The triangle spans depth
    // 0.02 → 0.5; pixels whose ray hits it nearer than 0.1 stay empty.
    let straddle = [
        Vec3::new(-0.005, 0.0, -0.02),
        Vec3::new(0.1, -0.3, -0.5),
        Vec3::new(0.1, 0.3, -0.5),
    ];
    let img = render1(&straddle, &[[0, 1, 2]], &rad, &c, &o);
    let t = straddle.map(v3);
    let (mut drawn, mut clipped) = (0, 0);
    for j in 0..24 {
        for i in 0..32 {
            let d = pixel_ray(&c, i, j, 32, 24);
            if let Some((b, dist)) = ray_bary([0.0; 3], d, t) {
                let depth = -dist * d[2];
                if b.iter().all(|&x| x > 1e-3) {
                    let f = img.fragments[(j * 32 + i) as usize];
                    if depth < 0.095 {
                        clipped += 1;
                        assert_eq!(f, 0, "pixel {i},{j} at depth {depth} drawn");
                    } else if depth > 0.105 {
                        drawn += 1;
                        assert_eq!(f, 1, "pixel {i},{j} at depth {depth} missing");
                    }
                }
            }
        }
    }
    assert!(drawn > 5 && clipped > 5, "drawn {drawn} clipped {clipped}");
    // Beyond the far plane renders nothing either.
    let beyond = behind.map(|p| Vec3::new(p.x, p.y, -200.0));
    let img = render1(&beyond, &[[0, 1, 2]], &rad, &c, &o);
    assert!(img.fragments.iter().all(|&f| f == 0));
}

// ---------- tone mapping ----------

/// three.js `ACESFilmicToneMapping`, transcribed with GLSL's column-major matrices.
fn aces_ref(c: [f64; 3], exposure: f64) -> [f64; 3] {
    let input_cols = [
        [0.59719, 0.07600, 0.02840],
        [0.35458, 0.90834, 0.13383],
        [0.04823, 0.01566, 0.83777],
    ];
    let output_cols = [
        [1.60475, -0.10208, -0.00327],
        [-0.53108, 1.10813, -0.07276],
        [-0.07367, -0.00605, 1.07602],
    ];
    let mat = |cols: [[f64; 3]; 3], v: [f64; 3]| {
        let mut o = [0.0; 3];
        for (col, &s) in cols.iter().zip(&v) {
            for r in 0..3 {
                o[r] += col[r] * s;
            }
        }
        o
    };
    let v = mat(input_cols, c.map(|x| x * exposure / 0.6));
    let fit = v
        .map(|v| (v * (v + 0.0245786) - 0.000090537) / (v * (0.983729 * v + 0.4329510) + 0.238081));
    mat(output_cols, fit).map(|x| x.clamp(0.0, 1.0))
}

#[test]
fn aces_and_srgb_match_published_formulas() {
    let samples = [
        [0.0, 0.0, 0.0],
        [0.18, 0.18, 0.18],
        [1.0, 0.5, 0.25],
        [0.05, 2.0, 0.7],
        [10.0, 0.01, 3.0],
        [-0.3, 0.4, 0.0],
    ];
    let mut max_err = 0f64;
    for exposure in [0.5, 1.0, 2.3] {
        for s in samples {
            let got = tone::aces_filmic(s, exposure);
            let want = aces_ref(s, exposure);
            for ch in 0..3 {
                max_err = max_err.max((got[ch] - want[ch]).abs());
            }
        }
    }
    assert!(max_err < 1e-12, "ACES max error {max_err}");
    // Closed-form anchors: rows of the output matrix sum to 1 and fit(∞) = 1/0.983729 > 1, so
    // very bright greys saturate to white; fit(0) < 0, so black stays black.
    assert_eq!(tone::aces_filmic([1e9; 3], 1.0), [1.0; 3]);
    assert_eq!(tone::aces_filmic([0.0; 3], 1.0), [0.0; 3]);
    assert_eq!(tone::aces_filmic([f64::NAN, 0.0, 0.0], 1.0), [0.0; 3]);
    // Grey 0.18 at exposure 1, by hand: the rows of In sum to 1, so v = 0.18/0.6 = 0.3 per channel;
    // fit(0.3) = (0.3·0.3245786 − 0.000090537) / (0.3·(0.2951187 + 0.432951) + 0.238081)
    //          = 0.097283043 / 0.45650191 = 0.2131054;
    // the rows of Out sum to 1, 1 and 0.99999.
    let g = tone::aces_filmic([0.18; 3], 1.0);
    let want = [0.213_105_4, 0.213_105_4, 0.213_105_4 * 0.99999];
    for ch in 0..3 {
        assert!((g[ch] - want[ch]).abs() < 1e-7, "{g:?}");
    }
    // Linear: clamp(exposure·c).
    assert_eq!(
        ToneMap::Linear.apply([0.25, 0.8, -1.0], 2.0),
        [0.5, 1.0, 0.0]
    );

    // sRGB OETF (IEC 61966-2-1).
    assert_eq!(tone::srgb_oetf(0.0), 0.0);
    assert!((tone::srgb_oetf(1.0) - 1.0).abs() < 1e-15);
    assert!((tone::srgb_oetf(0.002) - 0.02584).abs() < 1e-15);
    assert!((tone::srgb_oetf(0.5) - 0.735_356_983_052_449_5).abs() < 1e-12);
    assert!((tone::srgb_oetf(0.18) - 0.461_356_129_500_441_5).abs() < 1e-12);
    // The two pieces meet at 0.0031308 (to 1e-7: the published constants are rounded).
    let t = 0.0031308f64;
    assert!((12.92 * t - (1.055 * t.powf(1.0 / 2.4) - 0.055)).abs() < 1e-7);
    assert_eq!(tone::quantize_u8(tone::srgb_oetf(0.5)), 188);
    assert_eq!(tone::quantize_u8(tone::srgb_oetf(0.21586)), 128);
    assert_eq!(tone::quantize_u8(2.0), 255);
    assert_eq!(tone::quantize_u8(f64::NAN), 0);
}

#[test]
fn pipeline_colour_is_aces_then_srgb() {
    // A screen-filling pair of triangles with constant radiance: every pixel is exactly
    // quantize(oetf(aces(c · exposure))) computed from the reference formula.
    let c = exact_cam();
    let pos = [
        at_px(-8.0, -8.0),
        at_px(40.0, -8.0),
        at_px(40.0, 40.0),
        at_px(-8.0, 40.0),
    ];
    let col = [0.7f32, 0.2, 1.6];
    let rad = [col; 4];
    let o = Options {
        tone_map: ToneMap::AcesFilmic,
        exposure: 1.3,
        ..opts(32, 32)
    };
    let img = render1(&pos, &[[0, 1, 2], [0, 2, 3]], &rad, &c, &o);
    let want = aces_ref(col.map(f64::from), 1.3).map(|x| {
        let s = if x <= 0.0031308 {
            12.92 * x
        } else {
            1.055 * x.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    });
    assert!(img.fragments.iter().all(|&f| f == 1));
    for y in 0..32 {
        for x in 0..32 {
            assert_eq!(img.pixel(x, y), Some(want), "pixel {x},{y}");
        }
    }
    // NaN radiance renders as 0 (black), not as NaN or background.
    let nan = [[f32::NAN; 3]; 4];
    let o = Options {
        background: [1.0; 3],
        ..o
    };
    let img = render1(&pos, &[[0, 1, 2], [0, 2, 3]], &nan, &c, &o);
    assert!(img.linear.iter().all(|p| *p == [0.0; 3]));
    assert!(img.rgb8.iter().all(|&b| b == 0));
}

// ---------- framing ----------

#[test]
fn framing_contains_the_bounds() {
    let boxes = [
        (Vec3::new(-1.0, -1.0, -1.0), Vec3::new(1.0, 1.0, 1.0)),
        (Vec3::new(10.0, 0.0, -3.0), Vec3::new(14.0, 0.5, 9.0)),
        (Vec3::new(-0.01, -2.0, -0.01), Vec3::new(0.01, 2.0, 0.01)),
        (Vec3::new(-50.0, -1.0, -50.0), Vec3::new(50.0, 1.0, 50.0)),
    ];
    for (lo, hi) in boxes {
        for (w, h) in [(64u32, 64u32), (128, 48), (40, 100)] {
            let c = Camera::framing(lo, hi, w as f32 / h as f32);
            let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for k in 0..8 {
                let p = [
                    if k & 1 == 0 { lo.x } else { hi.x },
                    if k & 2 == 0 { lo.y } else { hi.y },
                    if k & 4 == 0 { lo.z } else { hi.z },
                ];
                let (x, y, z) =
                    project(&c, p.map(f64::from), w, h).expect("corner in front of eye");
                assert!(
                    z > f64::from(c.near) && z < f64::from(c.far),
                    "depth {z} outside near/far"
                );
                assert!(
                    x >= 0.0 && x <= f64::from(w) && y >= 0.0 && y <= f64::from(h),
                    "corner at ({x},{y}) outside {w}x{h}"
                );
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
            // And it is not lost in the middle: the box spans ≥ 40 % of the limiting side.
            let fill = ((x1 - x0) / f64::from(w)).max((y1 - y0) / f64::from(h));
            assert!(fill > 0.4, "box {lo}..{hi} at {w}x{h} fills only {fill:.2}");
            // Seen from above and from the +Z, +X side.
            let d = c.eye - c.target;
            assert!(d.x > 0.0 && d.y > 0.0 && d.z > 0.0);
        }
    }
    // Degenerate bounds do not produce a broken camera.
    for (lo, hi) in [
        (Vec3::ONE, Vec3::ONE),
        (Vec3::ONE, -Vec3::ONE),
        (Vec3::splat(f32::NAN), Vec3::ONE),
    ] {
        let c = Camera::framing(lo, hi, 1.5);
        c.validate().expect("valid camera");
    }
}

// ---------- determinism, errors, PNG ----------

fn sphere(n: u32) -> (Vec<Vec3>, Vec<[u32; 3]>, Vec<[f32; 3]>) {
    let mut pos = Vec::new();
    let mut rad = Vec::new();
    for j in 0..=n {
        for i in 0..=2 * n {
            let th = std::f32::consts::PI * j as f32 / n as f32;
            let ph = std::f32::consts::PI * i as f32 / n as f32;
            let p = Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin());
            pos.push(p);
            rad.push([
                0.5 + 0.5 * p.x,
                0.5 + 0.5 * p.y,
                (3.0 * p.z).sin().abs() * 2.0,
            ]);
        }
    }
    let mut tris = Vec::new();
    let row = 2 * n + 1;
    for j in 0..n {
        for i in 0..2 * n {
            let a = j * row + i;
            tris.push([a, a + row, a + 1]);
            tris.push([a + 1, a + row, a + row + 1]);
        }
    }
    (pos, tris, rad)
}

#[test]
fn output_is_identical_for_any_thread_count() {
    let (pos, tris, rad) = sphere(24);
    let c = Camera::framing(Vec3::splat(-1.0), Vec3::splat(1.0), 1.25);
    let o = Options {
        width: 100,
        height: 80,
        ..Options::default()
    };
    let mesh = [Mesh {
        positions: &pos,
        triangles: &tris,
        radiance: &rad,
    }];
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| render::render(&mesh, &c, &o).expect("render"))
    };
    let a = run(1);
    let covered = a.fragments.iter().filter(|&&f| f > 0).count();
    eprintln!("sphere covers {covered} of 8000 px");
    assert!(covered > 1000, "{covered}");
    for t in [2, 3, 5] {
        let b = run(t);
        assert_eq!(a.rgb8, b.rgb8, "{t} threads");
        assert_eq!(a.fragments, b.fragments);
        let bits = |i: &Image| {
            i.linear
                .iter()
                .flatten()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b));
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let c = exact_cam();
    let pos = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let rad = [[1.0f32; 3]; 3];
    let o = opts(8, 8);
    let go = |p: &[Vec3], t: &[[u32; 3]], r: &[[f32; 3]], c: &Camera, o: &Options| {
        render::render(
            &[Mesh {
                positions: p,
                triangles: t,
                radiance: r,
            }],
            c,
            o,
        )
    };
    assert!(go(&pos, &[[0, 1, 3]], &rad, &c, &o).is_err());
    assert!(go(&pos, &[[0, 1, 2]], &rad[..2], &c, &o).is_err());
    assert!(go(&pos, &[[0, 1, 2]], &rad, &c, &opts(0, 8)).is_err());
    assert!(go(
        &pos,
        &[[0, 1, 2]],
        &rad,
        &c,
        &Options {
            exposure: f32::NAN,
            ..o
        }
    )
    .is_err());
    assert!(go(&pos, &[[0, 1, 2]], &rad, &Camera { near: 0.0, ..c }, &o).is_err());
    assert!(go(
        &pos,
        &[[0, 1, 2]],
        &rad,
        &Camera {
            fov_y_deg: 180.0,
            ..c
        },
        &o
    )
    .is_err());
    // Non-finite positions: the triangle is skipped.
    let bad = [Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Y];
    let img = go(&bad, &[[0, 1, 2]], &rad, &c, &o).expect("render");
    assert!(img.fragments.iter().all(|&f| f == 0));
    // Infinite radiance stays finite in the buffers.
    let inf = [[f32::INFINITY; 3], [1.0; 3], [f32::NEG_INFINITY; 3]];
    let img = go(&pos, &[[0, 1, 2]], &inf, &c, &o).expect("render");
    assert!(img.linear.iter().flatten().all(|v| !v.is_nan()));
}

#[test]
fn png_round_trips() {
    let (pos, tris, rad) = sphere(8);
    let c = Camera::framing(Vec3::splat(-1.0), Vec3::splat(1.0), 37.0 / 23.0);
    let o = Options {
        width: 37,
        height: 23,
        background: [0.1, 0.2, 0.3],
        ..Options::default()
    };
    let img = render::render(
        &[Mesh {
            positions: &pos,
            triangles: &tris,
            radiance: &rad,
        }],
        &c,
        &o,
    )
    .expect("render");
    let dir = tempdir();
    let path = dir.path().join("preview.png");
    std::fs::write(&path, b"old contents").expect("write");
    render::write_png(&path, &img).expect("write png");
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .expect("ls")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(
        names,
        vec![std::ffi::OsString::from("preview.png")],
        "temp file left behind"
    );

    let file = std::io::BufReader::new(std::fs::File::open(&path).expect("open"));
    let mut reader = png::Decoder::new(file).read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("png frame");
    assert_eq!((info.width, info.height), (37, 23));
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    assert_eq!(&buf[..info.buffer_size()], &img.rgb8[..]);
    assert!(img.fragments.contains(&0) && img.fragments.iter().any(|&f| f > 0));

    // Unwritable destination: typed error, nothing created.
    let missing = dir.path().join("no/such/dir/x.png");
    assert!(render::write_png(&missing, &img).is_err());
}
