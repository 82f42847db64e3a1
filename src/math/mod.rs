//! Pure math: the SH basis and its convention, sphere sampling warps and sample sequences.
//! Nothing here reads files or knows about glTF; everything depends only on `glam` and `std`.

pub mod sampling;
pub mod sequence;
pub mod sh;
