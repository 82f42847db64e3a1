//! Which vector instructions the traversals use. Detected at run time; the environment variable
//! `SHBAKE_SIMD` overrides the choice, so that one machine can test and benchmark every path.
//! Every path answers every query bit for bit alike (the triangle test's operations and their
//! order are the same in all of them), so the choice changes speed, never a baked byte.

use crate::error::{Error, Result};

/// A traversal path, slowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Simd {
    /// No vector code: every ray alone through the wide BVH, box and triangle tests lane by
    /// lane in scalar code.
    Scalar,
    /// Ray streams for bundles ([`super::Accel::occluded_bundle`]) over 8-lane arrays in plain
    /// Rust, vectorised by the compiler for the target (SSE2, NEON, …); single rays as
    /// [`Simd::Scalar`]. Any target.
    Portable,
    /// Ray streams with AVX2 (one ray per 8-lane operation); single rays with AVX.
    Avx2,
    /// Ray streams with AVX-512 (two rays per 16-lane operation); single rays with AVX.
    Avx512,
}

/// The environment variable that overrides [`Simd::best`].
pub const SIMD_ENV: &str = "SHBAKE_SIMD";

impl Simd {
    /// Every path, fastest first.
    pub const ALL: [Simd; 4] = [Simd::Avx512, Simd::Avx2, Simd::Portable, Simd::Scalar];

    /// The name `SHBAKE_SIMD` takes: `avx512`, `avx2`, `portable` or `scalar`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Simd::Avx512 => "avx512",
            Simd::Avx2 => "avx2",
            Simd::Portable => "portable",
            Simd::Scalar => "scalar",
        }
    }

    /// True when this CPU can run the path: AVX-512F, AVX-512VL, AVX, POPCNT, BMI1 and BMI2
    /// for [`Simd::Avx512`]; AVX2, AVX, POPCNT, BMI1 and BMI2 for [`Simd::Avx2`] (without
    /// POPCNT and BMI the mask arithmetic compiles to longer sequences); always for the others.
    #[must_use]
    pub fn is_available(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            use std::is_x86_feature_detected as has;
            let base = has!("avx") && has!("popcnt") && has!("bmi1") && has!("bmi2");
            match self {
                Simd::Avx512 => base && has!("avx512f") && has!("avx512vl"),
                Simd::Avx2 => base && has!("avx2"),
                Simd::Portable | Simd::Scalar => true,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            matches!(self, Simd::Portable | Simd::Scalar)
        }
    }

    /// The paths this CPU can run, fastest first.
    #[must_use]
    pub fn available() -> Vec<Simd> {
        Simd::ALL.into_iter().filter(|s| s.is_available()).collect()
    }

    /// The fastest path this CPU can run.
    #[must_use]
    pub fn best() -> Simd {
        Simd::available()[0]
    }

    /// The path named by `SHBAKE_SIMD`, `None` when it is unset or empty; an error names an
    /// unknown value or a path this CPU cannot run.
    pub fn from_env() -> Result<Option<Simd>> {
        match std::env::var(SIMD_ENV) {
            Ok(v) if !v.trim().is_empty() => {
                let s: Simd = v.trim().parse()?;
                if s.is_available() {
                    Ok(Some(s))
                } else {
                    Err(Error::Usage(format!(
                        "{SIMD_ENV}={v}: this CPU cannot run the {v} path (available: {})",
                        names(&Simd::available())
                    )))
                }
            }
            _ => Ok(None),
        }
    }

    /// The path new [`super::Accel`]s use: `SHBAKE_SIMD` when it names one this CPU can run,
    /// else [`Simd::best`]. (The command line refuses an unusable `SHBAKE_SIMD` up front.)
    #[must_use]
    pub fn selected() -> Simd {
        Simd::from_env().ok().flatten().unwrap_or_else(Simd::best)
    }
}

fn names(v: &[Simd]) -> String {
    v.iter().map(|s| s.name()).collect::<Vec<_>>().join(", ")
}

impl std::fmt::Display for Simd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Simd {
    type Err = Error;

    fn from_str(s: &str) -> Result<Simd> {
        Simd::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                Error::Usage(format!(
                    "{SIMD_ENV}={s}: unknown path (one of {})",
                    names(&Simd::ALL)
                ))
            })
    }
}
