//! # shbake
//!
//! Bakes spherical-harmonic precomputed radiance transfer (Sloan, Kautz & Snyder 2002) into glTF 2.0
//! assets. Two branches meet only at export:
//!
//! * transfer: glTF → [`scene`] (world-space triangles and vertices) → [`accel`] (BVH) →
//!   [`transfer`] (per-vertex SH transfer vectors) → [`pack`] (accessor layout);
//! * lighting: environment map → [`env::load`] → [`env::project`] (RGB SH coefficients).
//!
//! [`export`] edits the original glTF JSON, appends the coefficient accessors and the
//! `EXT_sh_radiance_transfer` extension ([`extension`]), and writes the result atomically.
//! The math ([`math`]) is pure and reads no files.
//!
//! ## Public API
//!
//! * The whole job: [`bake::bake`] with [`bake::BakeOptions`] (checked by
//!   [`bake::BakeOptions::validate`]) and [`bake::EnvInput`]; [`shard`] splits it across
//!   machines and merges the parts.
//! * The stages, each data in → data out: [`scene`] (read and import), [`accel`] (ray
//!   queries), [`transfer`] (transfer vectors), [`env`] (load and project environments),
//!   [`pack`] (layout and quantization), [`shading`] (Σ L_i g_i and its error), [`export`]
//!   (write), [`extension`] (the extension's types).
//! * Reading a bake back: [`inspect`], [`preview`], [`render`].
//! * Measuring: [`accuracy`] and, with the `charts` feature, [`chart`]; [`memory`] estimates a
//!   bake's peak before it allocates; [`report`] is `--report`'s JSON; [`samples`] generates
//!   the project's sample scene and meshes.
//! * [`Error`] with its [`ErrorClass`] (the command's exit code) for every failure; nothing in
//!   the library prints, exits or panics on bad input or options.

pub mod accel;
pub mod accuracy;
pub mod bake;
#[cfg(feature = "charts")]
pub mod chart;
pub mod env;
pub mod error;
pub mod export;
pub mod extension;
pub(crate) mod fsutil;
pub mod inspect;
pub mod math;
pub mod memory;
pub mod orphans;
pub mod pack;
pub mod preview;
pub mod render;
pub mod report;
pub mod samples;
pub mod scene;
pub mod shading;
pub mod shard;
pub mod transfer;

pub use error::{Error, ErrorClass, Result};
