//! The band sweep: truncated SH radiance for n = 1…max_bands against a brute-force,
//! non-SH quadrature of the environment map and against the ground truth (see the parent
//! module's docs).

use super::TruthInfo;
use super::{compare, gather, radiance_truncated, rms, shadowed, vertex_errors};
use super::{BakeCheck, BandRecord, BandSweep, LightInfo, LightsInfo, Strategy, SweepOptions};
use crate::accel::Accel;
use crate::env::{self, EnvMap, ShRgb};
use crate::math::sh;
use crate::scene::Scene;
use crate::shading::shade_lit;
use crate::transfer::{
    self, sun,
    truth::{self, Truth, TruthOptions},
};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use std::time::Instant;

/// Largest sub-pixel grid side of the brute-force quadrature.
const MAX_SUBDIVISION: usize = 32;
/// A pixel is split until a visibility edge across it can change the result by about this
/// fraction of the total ∫L dω.
const EDGE_TOLERANCE: f64 = 1e-4;

/// The band sweep of [`super::sweep`]: `transfer_samples` and `seeds` are the reference's.
pub(super) fn band_sweep(
    scene: &Scene,
    env_map: &EnvMap,
    opts: &SweepOptions,
    transfer_samples: usize,
    seeds: [u64; 2],
) -> BandSweep {
    let started = Instant::now();
    let nb = opts.max_bands.max(1);
    let nc = sh::num_coeffs(nb);
    let map = downsample(env_map, opts.band_env_width.max(8));
    let env_sh = env::project(&map, nb, 0.0);
    // A ray start is finite exactly when its vertex's position is (`transfer::ray_starts`).
    let (positions, _) = transfer::world_mesh(scene);
    let normals = transfer::world_normals(scene);
    let usable: Vec<usize> = (0..positions.len())
        .filter(|&g| positions[g].is_finite() && unit(normals[g]).is_some())
        .collect();
    let count = opts.band_vertices.clamp(1, usable.len().max(1));
    let picked: Vec<usize> = (0..count)
        .filter_map(|k| usable.get(k * usable.len() / count).copied())
        .collect();
    let mut mask = vec![false; positions.len()];
    for &g in &picked {
        mask[g] = true;
    }
    let bake = |seed: u64| {
        let o = shadowed(nb, opts.reference, transfer_samples, seed);
        let t = transfer::bake_vertices(
            scene,
            &o,
            &|g| mask.get(g as usize).copied().unwrap_or(false),
            &|_| {},
        );
        gather(&t, &picked, nc)
    };
    let (g1, g2) = (bake(seeds[0]), bake(seeds[1]));
    let g: Vec<f64> = g1.iter().zip(&g2).map(|(a, b)| 0.5 * (a + b)).collect();

    let transfer::RayVertices { starts, accel, .. } =
        transfer::RayVertices::of(scene, u64::MAX, &|g| mask[g as usize]);
    let table = PixelTable::new(&map);
    let brute: Vec<([f64; 3], u64)> = picked
        .par_iter()
        .map(|&g| {
            let n = unit(normals[g]).unwrap_or(DVec3::Y);
            let origin = accel.offset_origin(starts[g], n.as_vec3());
            brute_radiance(&accel, &map, &table, origin, n)
        })
        .collect();
    let exact: Vec<[f64; 3]> = brute.iter().map(|b| b.0).collect();
    let rays: u64 = brute.iter().map(|b| b.1).sum();
    let exact_rms = rms(&exact).max(f64::MIN_POSITIVE);
    let sh_bands = nb.max(opts.bands);
    let (truth, truth_info, full_sh) = ground_truth(scene, env_map, opts, &picked, sh_bands);
    let lit = truth
        .as_ref()
        .filter(|_| opts.lights > 0)
        .map(|t| Lit::of(scene, env_map, opts, &picked, sh_bands, t));
    let records = (1..=nb)
        .map(|n| {
            let k = n * n;
            let approx: Vec<[f64; 3]> = g
                .chunks_exact(nc)
                .map(|v| radiance_truncated(v, &env_sh, k))
                .collect();
            let (sum, max) = vertex_errors(&approx, &exact);
            let truth_rms = truth.as_ref().and_then(|t| {
                let full: Vec<[f64; 3]> = g
                    .chunks_exact(nc)
                    .map(|v| radiance_truncated(v, &full_sh, k))
                    .collect();
                t.error_of(&full).ok().map(|e| e.relative_rms)
            });
            let lit_truth_rms = truth
                .as_ref()
                .zip(lit.as_ref())
                .and_then(|(t, l)| t.error_of(&l.shade(&g, nc, k)).ok().map(|e| e.relative_rms));
            BandRecord {
                bands: n,
                radiance_rms: (sum / approx.len().max(1) as f64).sqrt() / exact_rms,
                max_vertex: max / exact_rms,
                truth_rms,
                lit_truth_rms,
                residual_rms: lit.as_ref().and_then(|l| l.residual_error(&g, nc, k)),
            }
        })
        .collect();
    let bake_check = truth.as_ref().map(|t| {
        let nb = opts.bands;
        let strategy = Strategy {
            sampler: transfer::DEFAULT_SAMPLER,
            importance: transfer::DEFAULT_IMPORTANCE,
        };
        let o = shadowed(nb, strategy, transfer::DEFAULT_SAMPLES, opts.seed);
        let d = transfer::bake_vertices(
            scene,
            &o,
            &|g| mask.get(g as usize).copied().unwrap_or(false),
            &|_| {},
        );
        let (k, d) = (nb * nb, gather(&d, &picked, nb * nb));
        let full: Vec<[f64; 3]> = d
            .chunks_exact(k)
            .map(|v| radiance_truncated(v, &full_sh, k))
            .collect();
        BakeCheck {
            bands: nb,
            samples: transfer::DEFAULT_SAMPLES,
            strategy: strategy.name(),
            truth_rms: t.error_of(&full).map_or(f64::NAN, |e| e.relative_rms),
            lit_truth_rms: lit
                .as_ref()
                .and_then(|l| t.error_of(&l.shade(&d, k, k)).ok())
                .map(|e| e.relative_rms),
        }
    });
    let noise = compare(&g1, &g2, nc, &env_sh, exact_rms).radiance_rms / 2.0;
    BandSweep {
        vertices: picked.len(),
        env_width: map.width,
        env_height: map.height,
        brute_rays_per_vertex: rays as f64 / picked.len().max(1) as f64,
        transfer_samples,
        noise_radiance_rms: noise,
        seconds: started.elapsed().as_secs_f64(),
        records,
        truth: truth_info,
        lights: lit.map(|l| l.info),
        bake: bake_check,
    }
}

/// The lighting of the curve with lights: the map's lights taken out as `bake --lights`
/// takes them, the residual projected at full resolution and each light's shadowed disc
/// transfer at the picked vertices (module docs, "With lights").
struct Lit {
    residual: ShRgb,
    /// E_j of every light, RGB.
    irradiance: Vec<[f64; 3]>,
    /// t of every picked vertex (outer) and light (inner).
    transfer: Vec<Vec<f64>>,
    /// Per picked vertex, the truth S − S_x of the residual and Σ S² of the whole truth
    /// (`None` when no light was found).
    split: Option<(Vec<[f64; 3]>, f64)>,
    info: LightsInfo,
}

impl Lit {
    fn of(
        scene: &Scene,
        env_map: &EnvMap,
        opts: &SweepOptions,
        picked: &[usize],
        bands: usize,
        truth: &Truth,
    ) -> Self {
        let started = Instant::now();
        let x = env::lights::extract(env_map, opts.lights);
        let residual = env::project(&x.residual, bands, 0.0);
        let mut transfer = vec![Vec::with_capacity(x.lights.len()); picked.len()];
        for (j, l) in x.lights.iter().enumerate() {
            // As the bake seeds light j: its seed plus the light's place in the list.
            let seed = opts.seed.wrapping_add(j as u64);
            let t = sun::bake(
                scene,
                l.direction,
                l.angular_radius,
                opts.light_samples,
                seed,
                true,
            );
            let all: Vec<f32> = t.into_iter().flatten().collect();
            for (out, &g) in transfer.iter_mut().zip(picked) {
                out.push(all.get(g).map_or(0.0, |&v| f64::from(v)));
            }
        }
        let irradiance: Vec<[f64; 3]> = x.lights.iter().map(|l| l.irradiance).collect();
        let excess = EnvMap {
            data: env_map
                .data
                .iter()
                .zip(&x.residual.data)
                .map(|(m, r)| [m[0] - r[0], m[1] - r[1], m[2] - r[2]])
                .collect(),
            ..x.residual.clone()
        };
        let o = TruthOptions {
            samples: opts.truth_samples,
            seed: opts.seed,
            ..TruthOptions::default()
        };
        // `band_sweep` validated the map and picked scene vertices: this cannot fail.
        let split = (!x.lights.is_empty())
            .then(|| truth::ground_truth(scene, &excess, picked, &o).ok())
            .flatten()
            .map(|sx| {
                let whole: f64 = truth
                    .values
                    .iter()
                    .flat_map(|v| v.radiance)
                    .map(|s| s * s)
                    .sum();
                let light: Vec<[f64; 3]> = transfer
                    .iter()
                    .map(|t| lights_term(t, &irradiance))
                    .collect();
                let light_rms = share(&light, sx.values.iter().map(|v| v.radiance), whole);
                let rest = truth
                    .values
                    .iter()
                    .zip(&sx.values)
                    .map(|(s, x)| [0, 1, 2].map(|c| s.radiance[c] - x.radiance[c]))
                    .collect();
                (rest, whole, light_rms)
            });
        let info = LightsInfo {
            light_rms: split.as_ref().map(|s| s.2),
            lights: x
                .lights
                .iter()
                .map(|l| LightInfo {
                    direction: l.direction.to_array(),
                    angular_radius: l.angular_radius,
                    irradiance: l.irradiance,
                    share: l.share,
                })
                .collect(),
            samples: opts.light_samples,
            seconds: started.elapsed().as_secs_f64(),
        };
        Lit {
            irradiance,
            residual,
            transfer,
            split: split.map(|(rest, whole, _)| (rest, whole)),
            info,
        }
    }

    /// The residual's Σ_{i<k} L'_i·g_i against its part of the truth, as a share of the whole
    /// (`None` without lights).
    fn residual_error(&self, g: &[f64], nc: usize, k: usize) -> Option<f64> {
        let (rest, whole) = self.split.as_ref()?;
        let sh: Vec<[f64; 3]> = g
            .chunks_exact(nc)
            .map(|v| radiance_truncated(v, &self.residual, k))
            .collect();
        Some(share(&sh, rest.iter().copied(), *whole))
    }

    /// Σ_{i<k} L'_i·g_i + Σ_j E_j·t_j of every vertex of `g` (`nc` coefficients each, in the
    /// order of the picked vertices): [`crate::shading::shade_lit`] of the values a baked
    /// asset stores.
    fn shade(&self, g: &[f64], nc: usize, k: usize) -> Vec<[f64; 3]> {
        g.chunks_exact(nc)
            .zip(&self.transfer)
            .map(|(v, t)| {
                let stored: Vec<f64> = v[..k].iter().chain(t).copied().collect();
                shade_lit(&stored, 1, k, &self.residual.coeffs, &self.irradiance)
            })
            .collect()
    }
}

/// Σ_j E_j·t_j of one vertex.
fn lights_term(t: &[f64], irradiance: &[[f64; 3]]) -> [f64; 3] {
    shade_lit(t, 1, 0, &[], irradiance)
}

/// √(Σ_{v,c} (a − b)² / whole) for `whole` = Σ S² of the truth that `b` is a part of.
fn share(a: &[[f64; 3]], b: impl Iterator<Item = [f64; 3]>, whole: f64) -> f64 {
    let e: f64 = a
        .iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |c| (x[c] - y[c]).powi(2)))
        .sum();
    if whole > 0.0 {
        (e / whole).sqrt()
    } else {
        0.0
    }
}

/// The ground truth of the `picked` vertices on the full map (`None` when
/// `opts.truth_samples` is 0) and the map projected onto `bands` bands at full resolution.
fn ground_truth(
    scene: &Scene,
    env_map: &EnvMap,
    opts: &SweepOptions,
    picked: &[usize],
    bands: usize,
) -> (Option<Truth>, Option<TruthInfo>, ShRgb) {
    let full_sh = env::project(env_map, bands, 0.0);
    if opts.truth_samples == 0 {
        return (None, None, full_sh);
    }
    let started = Instant::now();
    let o = TruthOptions {
        samples: opts.truth_samples,
        seed: opts.seed,
        ..TruthOptions::default()
    };
    // `sweep` validated the map, and `picked` holds scene vertices: this cannot fail.
    let Ok(truth) = truth::ground_truth(scene, env_map, picked, &o) else {
        return (None, None, full_sh);
    };
    let zeros = vec![[0.0; 3]; picked.len()];
    let noise = truth.error_of(&zeros).map_or(f64::NAN, |e| e.noise);
    let info = TruthInfo {
        samples: opts.truth_samples,
        env_width: env_map.width,
        env_height: env_map.height,
        noise,
        rays: truth.rays,
        seconds: started.elapsed().as_secs_f64(),
    };
    (Some(truth), Some(info), full_sh)
}

fn unit(n: Vec3) -> Option<DVec3> {
    let n = n.as_dvec3();
    let l2 = n.length_squared();
    (l2.is_finite() && l2 > 1e-24).then(|| n / l2.sqrt())
}

/// `map` box-filtered (solid-angle weighted) to at most `max_width` columns, keeping the aspect
/// ratio; returned unchanged when already that small.
#[must_use]
pub fn downsample(map: &EnvMap, max_width: usize) -> EnvMap {
    let (w, h) = (map.width, map.height);
    if w <= max_width || h == 0 {
        return map.clone();
    }
    let w2 = max_width;
    let h2 = (h * w2 / w).max(1);
    let mut sum = vec![[0.0_f64; 3]; w2 * h2];
    let mut weight = vec![0.0_f64; w2 * h2];
    for row in 0..h {
        let omega = env::row_solid_angle(row, w, h);
        let r2 = (row * h2 / h).min(h2 - 1);
        for col in 0..w {
            let c2 = (col * w2 / w).min(w2 - 1);
            let Some(px) = map.get(col, row) else {
                continue;
            };
            let k = r2 * w2 + c2;
            for c in 0..3 {
                sum[k][c] += omega * f64::from(px[c]);
            }
            weight[k] += omega;
        }
    }
    let data = sum
        .iter()
        .zip(&weight)
        .map(|(s, &wt)| {
            if wt > 0.0 {
                [(s[0] / wt) as f32, (s[1] / wt) as f32, (s[2] / wt) as f32]
            } else {
                [0.0; 3]
            }
        })
        .collect();
    EnvMap {
        width: w2,
        height: h2,
        data,
    }
}

/// Sub-pixel grid side of every pixel of the brute-force quadrature.
struct PixelTable {
    sub: Vec<u8>,
}

impl PixelTable {
    /// Side k of pixel p: ⌈w_p / (ε·Σw)⌉ clamped to 1…32, w_p = mean(L_p)·ΔΩ_p: a visibility
    /// edge crossing k of the k² sub-pixels misjudges at most ~w_p/k.
    fn new(map: &EnvMap) -> Self {
        let (w, h) = (map.width, map.height);
        let weight = |row: usize, px: [f32; 3]| {
            f64::from(px[0] + px[1] + px[2]) / 3.0 * env::row_solid_angle(row, w, h)
        };
        let mut total = 0.0;
        for row in 0..h {
            for col in 0..w {
                total += map.get(col, row).map_or(0.0, |px| weight(row, px));
            }
        }
        let mut sub = Vec::with_capacity(w * h);
        for row in 0..h {
            for col in 0..w {
                let wp = map.get(col, row).map_or(0.0, |px| weight(row, px));
                let k = if total > 0.0 {
                    (wp / (EDGE_TOLERANCE * total)).ceil()
                } else {
                    1.0
                };
                sub.push(k.clamp(1.0, MAX_SUBDIVISION as f64) as u8);
            }
        }
        PixelTable { sub }
    }
}

/// E = ∫ L(ω)·V(ω)·max(n·ω, 0)/π dω by sub-pixel quadrature of the piecewise-constant map: one
/// ray through the centre of each sub-pixel, weighted by its exact solid angle. Returns the RGB
/// radiance and the rays traced.
fn brute_radiance(
    accel: &Accel,
    map: &EnvMap,
    table: &PixelTable,
    origin: Vec3,
    n: DVec3,
) -> ([f64; 3], u64) {
    use std::f64::consts::{FRAC_1_PI, PI, TAU};
    let (w, h) = (map.width, map.height);
    let mut acc = [0.0_f64; 3];
    let mut rays = 0_u64;
    for row in 0..h {
        for col in 0..w {
            let (Some(px), Some(&k)) = (map.get(col, row), table.sub.get(row * w + col)) else {
                continue;
            };
            if px == [0.0; 3] {
                continue;
            }
            let k = usize::from(k);
            let kf = k as f64;
            for b in 0..k {
                // Sub-row b spans v from v0 (top) to v1; latitude λ = π(v − ½).
                let v0 = 1.0 - (row as f64 + b as f64 / kf) / h as f64;
                let v1 = 1.0 - (row as f64 + (b as f64 + 1.0) / kf) / h as f64;
                let d_omega =
                    TAU / (w as f64 * kf) * (((v0 - 0.5) * PI).sin() - ((v1 - 0.5) * PI).sin());
                let v = 0.5 * (v0 + v1);
                for a in 0..k {
                    let u = (col as f64 + (a as f64 + 0.5) / kf) / w as f64;
                    let dir = env::uv_to_dir(u, v);
                    let c = n.dot(dir);
                    if c <= 0.0 {
                        continue;
                    }
                    rays += 1;
                    if !accel.occluded(origin, dir.as_vec3(), f32::INFINITY) {
                        let f = c * FRAC_1_PI * d_omega;
                        for ch in 0..3 {
                            acc[ch] += f * f64::from(px[ch]);
                        }
                    }
                }
            }
        }
    }
    (acc, rays)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downsample_preserves_the_integral_of_radiance() {
        // L = 1 + y (y = sin latitude): ∫ L dω = 4π; solid-angle weighting keeps it exactly
        // for any map that is constant along rows.
        let map = EnvMap::from_fn(64, 32, |d| [(1.0 + d.y) as f32, 1.0, 2.0]);
        let small = downsample(&map, 16);
        assert_eq!((small.width, small.height), (16, 8));
        let integral = |m: &EnvMap| {
            let mut s = 0.0;
            for row in 0..m.height {
                for col in 0..m.width {
                    s += f64::from(m.get(col, row).unwrap_or([0.0; 3])[0])
                        * env::row_solid_angle(row, m.width, m.height);
                }
            }
            s
        };
        let (a, b) = (integral(&map), integral(&small));
        assert!((a - b).abs() < 1e-5 * a, "{a} {b}");
    }

    #[test]
    fn brute_force_of_a_constant_sky_without_occluders_is_its_radiance() {
        // ∫ L·max(n·ω,0)/π dω = L for constant L (and no occluder: an empty BVH).
        let map = EnvMap::constant(64, 32, [2.0, 1.0, 0.5]);
        let table = PixelTable::new(&map);
        let accel = Accel::build(&[], &[]);
        for n in [DVec3::Y, DVec3::new(0.6, 0.0, 0.8), -DVec3::Z] {
            let (e, rays) = brute_radiance(&accel, &map, &table, Vec3::ZERO, n);
            assert!(rays > 0);
            for (got, want) in e.iter().zip([2.0, 1.0, 0.5]) {
                assert!((got - want).abs() < 2e-3 * want, "{n}: {e:?}");
            }
        }
    }
}
