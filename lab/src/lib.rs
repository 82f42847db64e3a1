//! The benchmark harness of shbake (not part of the published crate): BVH build time and
//! occlusion-ray throughput of `shbake::accel::Accel` for the rays a shadowed bake really
//! traces (per vertex: origin `Accel::offset_origin`, `k` cosine-weighted directions of the
//! default point set seeded per vertex, exactly as `transfer::bake`), on glTF files and on
//! generated torus knots, next to Intel Embree 3 traced by `shared/tools/embree_rays/run.sh` in
//! the same run; the whole bake and the whole command; scaling, memory and end-to-end tables.
//!
//! Timed region: only the visibility loop (rays are generated beforehand, in batches of at most
//! [`BATCH_RAYS`]), like the Embree harness; build time is reported separately. Every
//! configuration runs `reps` times and the median and best are reported. The bundle traversal
//! and Embree take turns: a first Embree run of every mode picks its best mode at 1 and at T
//! threads (and times its builds); then shbake at 1 and T threads and the Embree harness with
//! only `single` and those modes alternate, shbake first and last, so that each of the `reps`
//! Embree runs sits between two shbake runs. A round's ratio is the mean of those two over the
//! Embree run ([`round_ratios`]), and the table's ratios are medians of the rounds, so a slow
//! minute of a shared machine weighs on both sides of a ratio instead of on one. The table also
//! gives the ratio of the two sides' fastest runs ([`peak_ratio`]): interference only slows a
//! run down, so the fastest run of each side is its least disturbed.

mod embree;
mod end_to_end;
mod machine;
mod memory;
mod mesh;
mod scaling;
mod table;

pub use embree::*;
pub use end_to_end::*;
pub use machine::*;
pub use memory::*;
pub use mesh::*;
pub use scaling::*;
pub use table::*;
