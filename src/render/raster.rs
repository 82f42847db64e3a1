//! Triangle setup (homogeneous clipping, snapping) and half-space rasterisation.
//!
//! * Clipping is done in homogeneous clip space (Sutherland–Hodgman) against the near plane
//!   `z ≥ −w` and a guard band `|x|, |y| ≤ GUARD·w` that bounds the snapped coordinates; the far
//!   plane is applied per fragment (`z_ndc ≤ 1`), which is equivalent because `z_ndc` is affine in
//!   screen space. An intersection is always computed from the inside endpoint toward the outside
//!   one, so an edge shared by two triangles is clipped to bit-identical points (watertight).
//! * Screen positions are snapped to 1/256 pixel (8 sub-pixel bits, as GPUs do) and the edge
//!   functions are evaluated exactly in `i64`, so coverage decisions are exact.
//! * Fill rule: top-left (Direct3D / OpenGL convention, in image coordinates with y down): a pixel
//!   centre exactly on an edge is covered only if the edge is a *top* edge (horizontal, interior
//!   below) or a *left* edge (interior to its right). Two triangles sharing an edge therefore
//!   never both cover, and never both miss, a pixel centre on it.
//! * Both windings are rasterised (no back-face culling): a clockwise triangle is reordered.
//! * Interpolation: barycentrics from the edge functions at the pixel centre; depth `z_ndc` is
//!   interpolated affinely in screen space, radiance perspective-correctly as
//!   `Σλᵢcᵢ/wᵢ / Σλᵢ/wᵢ`.

use glam::{DMat4, DVec4};

/// Sub-pixel precision: positions are snapped to `1 / SUBPIXEL` pixel.
pub const SUBPIXEL: i64 = 256;
/// Guard band half-width in NDC units (the visible range is ±1).
const GUARD: f64 = 2.0;
/// Vertex capacity of a clipped polygon (3 + one per clip plane).
const MAX_POLY: usize = 8;

/// A clip-space vertex with its linear radiance.
#[derive(Debug, Clone, Copy)]
struct ClipVert {
    p: DVec4,
    c: [f64; 3],
}

impl ClipVert {
    fn lerp(a: &ClipVert, b: &ClipVert, t: f64) -> ClipVert {
        ClipVert {
            p: a.p + (b.p - a.p) * t,
            c: [
                a.c[0] + (b.c[0] - a.c[0]) * t,
                a.c[1] + (b.c[1] - a.c[1]) * t,
                a.c[2] + (b.c[2] - a.c[2]) * t,
            ],
        }
    }
}

/// A set-up screen-space triangle ready for rasterisation (counter-clockwise in the sense that
/// its doubled signed area, in y-down image coordinates, is positive).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ScreenTri {
    /// Snapped positions in 1/[`SUBPIXEL`] pixel units.
    x: [i64; 3],
    y: [i64; 3],
    /// NDC depth of each vertex.
    z: [f64; 3],
    /// 1/w of each vertex.
    inv_w: [f64; 3],
    /// Radiance / w of each vertex.
    c_w: [[f64; 3]; 3],
    /// Doubled signed area (> 0), in SUBPIXEL² units.
    area: i64,
    /// Per edge (opposite vertex i): 0 if top-left (ties covered), −1 otherwise.
    bias: [i64; 3],
    /// Inclusive pixel bounding box, clamped to the image.
    pub(crate) col0: u32,
    pub(crate) col1: u32,
    pub(crate) row0: u32,
    pub(crate) row1: u32,
}

/// Signed distance of `p` to clip plane `k` (inside when ≥ 0).
fn plane_dist(k: usize, p: DVec4) -> f64 {
    match k {
        0 => p.z + p.w,
        1 => GUARD * p.w - p.x,
        2 => GUARD * p.w + p.x,
        3 => GUARD * p.w - p.y,
        _ => GUARD * p.w + p.y,
    }
}
const PLANES: usize = 5;

/// Clips polygon `src[..n]` against plane `k` into `dst`, returning the new vertex count.
fn clip_plane(k: usize, src: &[ClipVert], dst: &mut [ClipVert; MAX_POLY]) -> usize {
    let mut m = 0;
    let n = src.len();
    for i in 0..n {
        let a = &src[i];
        let b = &src[(i + 1) % n];
        let (da, db) = (plane_dist(k, a.p), plane_dist(k, b.p));
        let (ina, inb) = (da >= 0.0, db >= 0.0);
        if ina && m < MAX_POLY {
            dst[m] = *a;
            m += 1;
        }
        if ina != inb && m < MAX_POLY {
            // From the inside endpoint toward the outside one: identical for both users of an edge.
            let (vin, vout, din, dout) = if ina { (a, b, da, db) } else { (b, a, db, da) };
            dst[m] = ClipVert::lerp(vin, vout, din / (din - dout));
            m += 1;
        }
    }
    m
}

/// Projects, clips, snaps and fan-triangulates one world-space triangle, appending the resulting
/// screen triangles to `out`. `positions` are world space, `radiance` already sanitised.
pub(crate) fn setup_triangle(
    view_proj: &DMat4,
    positions: [glam::Vec3; 3],
    radiance: [[f64; 3]; 3],
    width: u32,
    height: u32,
    out: &mut Vec<ScreenTri>,
) {
    let mut a = [ClipVert {
        p: DVec4::ZERO,
        c: [0.0; 3],
    }; MAX_POLY];
    for i in 0..3 {
        let p = *view_proj * positions[i].as_dvec3().extend(1.0);
        if !p.is_finite() {
            return;
        }
        a[i] = ClipVert { p, c: radiance[i] };
    }
    // Trivial accept / reject.
    let mut any_out = false;
    for k in 0..PLANES {
        let d = [0, 1, 2].map(|i| plane_dist(k, a[i].p));
        if d.iter().all(|&x| x < 0.0) {
            return;
        }
        any_out |= d.iter().any(|&x| x < 0.0);
    }
    let mut n = 3;
    if any_out {
        let mut b = a;
        for k in 0..PLANES {
            n = clip_plane(k, &a[..n], &mut b);
            a = b;
            if n < 3 {
                return;
            }
        }
    }
    // Perspective divide and viewport; snap. w > 0 here (near plane clipped, near > 0).
    let (wf, hf) = (f64::from(width), f64::from(height));
    let sub = SUBPIXEL as f64;
    let mut sx = [0i64; MAX_POLY];
    let mut sy = [0i64; MAX_POLY];
    let mut z = [0f64; MAX_POLY];
    let mut inv_w = [0f64; MAX_POLY];
    let mut c_w = [[0f64; 3]; MAX_POLY];
    for i in 0..n {
        let p = a[i].p;
        if p.w.is_nan() || p.w <= 0.0 {
            return;
        }
        let iw = 1.0 / p.w;
        let px = (p.x * iw + 1.0) * 0.5 * wf;
        let py = (1.0 - p.y * iw) * 0.5 * hf;
        sx[i] = (px * sub).round() as i64;
        sy[i] = (py * sub).round() as i64;
        z[i] = p.z * iw;
        inv_w[i] = iw;
        c_w[i] = a[i].c.map(|c| c * iw);
    }
    for j in 1..n - 1 {
        let idx = [0, j, j + 1];
        let mut x = idx.map(|i| sx[i]);
        let mut y = idx.map(|i| sy[i]);
        let mut zz = idx.map(|i| z[i]);
        let mut iw = idx.map(|i| inv_w[i]);
        let mut cw = idx.map(|i| c_w[i]);
        let mut area = edge(x[0], y[0], x[1], y[1], x[2], y[2]);
        if area == 0 {
            continue;
        }
        if area < 0 {
            // Back-facing on screen: swap two vertices (both sides are rendered).
            x.swap(1, 2);
            y.swap(1, 2);
            zz.swap(1, 2);
            iw.swap(1, 2);
            cw.swap(1, 2);
            area = -area;
        }
        // Edge i is opposite vertex i: from vertex i+1 to vertex i+2.
        let bias = [0, 1, 2].map(|i| {
            let (a, b) = ((i + 1) % 3, (i + 2) % 3);
            let (dx, dy) = (x[b] - x[a], y[b] - y[a]);
            if dy < 0 || (dy == 0 && dx > 0) {
                0
            } else {
                -1
            }
        });
        let (xmin, xmax) = (x[0].min(x[1]).min(x[2]), x[0].max(x[1]).max(x[2]));
        let (ymin, ymax) = (y[0].min(y[1]).min(y[2]), y[0].max(y[1]).max(y[2]));
        let (Some((col0, col1)), Some((row0, row1))) = (
            pixel_range(xmin, xmax, width),
            pixel_range(ymin, ymax, height),
        ) else {
            continue;
        };
        out.push(ScreenTri {
            x,
            y,
            z: zz,
            inv_w: iw,
            c_w: cw,
            area,
            bias,
            col0,
            col1,
            row0,
            row1,
        });
    }
}

/// Doubled signed area / edge function of `(a → b)` at `p`: `(b−a) × (p−a)` with y down.
fn edge(ax: i64, ay: i64, bx: i64, by: i64, px: i64, py: i64) -> i64 {
    (bx - ax) * (py - ay) - (by - ay) * (px - ax)
}

/// The inclusive range of pixel indices whose centres `(i + 0.5)·SUBPIXEL` lie in `[lo, hi]`,
/// clamped to `0..size`; `None` if empty.
fn pixel_range(lo: i64, hi: i64, size: u32) -> Option<(u32, u32)> {
    let half = SUBPIXEL / 2;
    // smallest i with i·S + S/2 ≥ lo; largest i with i·S + S/2 ≤ hi.
    let first = (lo - half + SUBPIXEL - 1).div_euclid(SUBPIXEL).max(0);
    let last = (hi - half).div_euclid(SUBPIXEL).min(i64::from(size) - 1);
    if first > last {
        return None;
    }
    Some((first as u32, last as u32))
}

/// Per-band output buffers: rows `row_start..row_start + rows` of the image.
pub(crate) struct Band<'a> {
    pub(crate) row_start: u32,
    pub(crate) width: u32,
    pub(crate) linear: &'a mut [[f32; 3]],
    pub(crate) fragments: &'a mut [u32],
    pub(crate) depth: &'a mut [f64],
}

/// Rasterises `tri` into the rows of `band` (depth test `≤`, as three.js's `LessEqualDepth`).
pub(crate) fn raster_band(tri: &ScreenTri, band: &mut Band<'_>) {
    let rows = (band.fragments.len() / band.width.max(1) as usize) as u32;
    let r0 = tri.row0.max(band.row_start);
    let r1 = tri.row1.min(band.row_start + rows - 1);
    if r0 > r1 {
        return;
    }
    let inv_area = 1.0 / tri.area as f64;
    let (x, y) = (&tri.x, &tri.y);
    // Edge i goes from vertex i+1 to i+2; stepping one pixel right changes it by −dy·S.
    let ea = [1, 2, 0];
    let eb = [2, 0, 1];
    let step = [0, 1, 2].map(|i| -(y[eb[i]] - y[ea[i]]) * SUBPIXEL);
    let half = SUBPIXEL / 2;
    for row in r0..=r1 {
        let py = i64::from(row) * SUBPIXEL + half;
        let px0 = i64::from(tri.col0) * SUBPIXEL + half;
        let mut e = [0, 1, 2].map(|i| edge(x[ea[i]], y[ea[i]], x[eb[i]], y[eb[i]], px0, py));
        let base = ((row - band.row_start) * band.width) as usize;
        for col in tri.col0..=tri.col1 {
            if e[0] + tri.bias[0] >= 0 && e[1] + tri.bias[1] >= 0 && e[2] + tri.bias[2] >= 0 {
                let l = e.map(|v| v as f64 * inv_area);
                let z = l[0] * tri.z[0] + l[1] * tri.z[1] + l[2] * tri.z[2];
                let pix = base + col as usize;
                if z <= 1.0 {
                    band.fragments[pix] += 1;
                    if z <= band.depth[pix] {
                        band.depth[pix] = z;
                        let q = [0, 1, 2].map(|i| l[i] * tri.inv_w[i]);
                        let inv_w = q[0] + q[1] + q[2];
                        band.linear[pix] = [0, 1, 2].map(|ch| {
                            let num = l[0] * tri.c_w[0][ch]
                                + l[1] * tri.c_w[1][ch]
                                + l[2] * tri.c_w[2][ch];
                            (num / inv_w) as f32
                        });
                    }
                }
            }
            for i in 0..3 {
                e[i] += step[i];
            }
        }
    }
}
