//! The bundle driver of [`Accel::occluded_bundle`]: picks the stream of the [`Simd`] path, bins
//! the rays a chunk at a time (`binning`) and traces them group by group. Each path's
//! preparation and stream closures are defined inside its `#[target_feature]` function, so
//! they are compiled with that function's features (and inlined into the stream loop).

use super::binning::{GroupRays, BIN_CHUNK, GROUP};
use super::{lanes, Accel, Simd, STACK};
use glam::{Vec3, Vec3A};
use std::ops::Range;

/// Traversal stack of [`Accel::stream`]: node and ray mask; allocated once per bundle.
pub(super) struct StreamStack {
    pub(super) node: [(u32, u64); STACK],
}

impl Accel {
    /// [`Accel::occluded`] for rays sharing one origin (e.g. all rays of a vertex):
    /// `out[k] = occluded(origin, dirs[k], tmax)` for k < min(dirs.len(), out.len()).
    ///
    /// Except on the [`Simd::Scalar`] path the rays are regrouped by direction (octant, then a
    /// Z-order grid of the octahedral map within it) and cut into groups of at most [`GROUP`]
    /// consecutive rays with the same direction signs, and each group traverses the wide BVH
    /// together as a ray stream ([`Accel::stream`] with AVX-512, [`Accel::stream8`] with AVX2
    /// or portably). Every ray's triangle tests do the scalar test's operations in its order, so
    /// each answer is bit-identical to [`Accel::occluded`] (the box tests may differ only in
    /// which conservative boxes are entered, which cannot change an any-hit answer). On the
    /// scalar path the rays are traced one by one.
    pub fn occluded_bundle(&self, origin: Vec3, dirs: &[Vec3], tmax: f32, out: &mut [bool]) {
        let n = dirs.len().min(out.len());
        let (dirs, out) = (&dirs[..n], &mut out[..n]);
        match self.bundle_path() {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd` is only ever a path that `Simd::is_available` confirmed.
            Simd::Avx512 => unsafe { self.occluded_bundle_avx512(origin, dirs, tmax, out) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Simd::Avx2 => unsafe { self.occluded_bundle_avx2(origin, dirs, tmax, out) },
            Simd::Portable => self.occluded_bundle_portable(origin, dirs, tmax, out),
            _ => {
                for (o, d) in out.iter_mut().zip(dirs) {
                    *o = self.occluded(origin, *d, tmax);
                }
            }
        }
    }

    /// The streams' bundle driver: the rays, regrouped by direction [`BIN_CHUNK`] at a time
    /// (`prepare`), are traced in groups of at most [`GROUP`] consecutive rays with equal
    /// direction signs (`stream(o, rays, range, stack)`, the occluded rays as a bit mask).
    #[inline(always)]
    fn bundle(
        &self,
        origin: Vec3,
        dirs: &[Vec3],
        tmax: f32,
        out: &mut [bool],
        mut prepare: impl FnMut(&mut GroupRays, &[Vec3], &mut [u16; BIN_CHUNK]),
        mut stream: impl FnMut(Vec3A, &GroupRays, Range<usize>, &mut StreamStack) -> u64,
    ) {
        out.fill(false);
        if !origin.is_finite() || tmax.is_nan() {
            return;
        }
        let o = Vec3A::from(origin);
        let mut order = [0_u16; BIN_CHUNK];
        let mut rays = GroupRays::new();
        let mut stack = StreamStack {
            node: [(0, 0); STACK],
        };
        for (cd, co) in dirs.chunks(BIN_CHUNK).zip(out.chunks_mut(BIN_CHUNK)) {
            prepare(&mut rays, cd, &mut order);
            let order = &order[..cd.len()];
            let mut i = 0;
            while i < cd.len() {
                let oct = rays.octant[i];
                let mut j = i + 1;
                while j < cd.len() && j - i < GROUP && rays.octant[j] == oct {
                    j += 1;
                }
                let hits = stream(o, &rays, i..j, &mut stack);
                for (lane, &k) in order[i..j].iter().enumerate() {
                    co[k as usize] = (hits >> lane) & 1 != 0;
                }
                i = j;
            }
        }
    }

    /// [`Accel::occluded_bundle`] with AVX-512 ([`Accel::stream`]).
    ///
    /// # Safety
    /// The CPU must support AVX-512F, AVX-512VL, AVX, POPCNT, BMI1 and BMI2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx,popcnt,bmi1,bmi2")]
    unsafe fn occluded_bundle_avx512(
        &self,
        origin: Vec3,
        dirs: &[Vec3],
        tmax: f32,
        out: &mut [bool],
    ) {
        // SAFETY (both closures): these features are enabled here (caller's contract).
        let prepare = |rays: &mut GroupRays, cd: &[Vec3], order: &mut [u16; BIN_CHUNK]| unsafe {
            rays.prepare_avx512(cd, order);
        };
        self.bundle(
            origin,
            dirs,
            tmax,
            out,
            prepare,
            |o, rays, range, st| unsafe {
                if tmax == f32::INFINITY {
                    self.stream::<false>(o, rays, range, tmax, st)
                } else {
                    self.stream::<true>(o, rays, range, tmax, st)
                }
            },
        );
    }

    /// [`Accel::occluded_bundle`] with AVX2 ([`Accel::stream8`] over `__m256`).
    ///
    /// # Safety
    /// The CPU must support AVX2, AVX, POPCNT, BMI1 and BMI2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx,popcnt,bmi1,bmi2")]
    unsafe fn occluded_bundle_avx2(
        &self,
        origin: Vec3,
        dirs: &[Vec3],
        tmax: f32,
        out: &mut [bool],
    ) {
        use std::arch::x86_64::__m256;
        // The closure is defined here, so it is compiled with this function's features.
        // SAFETY: AVX2, AVX, POPCNT and BMI1/2 are enabled here (caller's contract).
        let stream = |o, rays: &_, range, st: &mut _| unsafe {
            self.stream8_any::<__m256>(o, rays, range, tmax, st)
        };
        // A closure defined here, not the function path: LLVM keeps the preparation out of
        // line (a call through FnMut), and such a closure is compiled with this function's
        // features while a plain function is not.
        let prepare = |rays: &mut GroupRays, cd: &[Vec3], order: &mut _| rays.prepare(cd, order);
        self.bundle(origin, dirs, tmax, out, prepare, stream);
    }

    /// [`Accel::occluded_bundle`] in plain Rust ([`Accel::stream8`] over [`lanes::F8`]).
    fn occluded_bundle_portable(&self, origin: Vec3, dirs: &[Vec3], tmax: f32, out: &mut [bool]) {
        // SAFETY: F8 needs no CPU feature.
        let stream = |o, rays: &_, range, st: &mut _| unsafe {
            self.stream8_any::<lanes::F8>(o, rays, range, tmax, st)
        };
        self.bundle(origin, dirs, tmax, out, GroupRays::prepare, stream);
    }
}
