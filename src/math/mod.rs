//! Pure math: the SH basis and its convention, sphere sampling warps, sample sequences and
//! quadrature. Nothing here reads files or knows about glTF; everything depends only on `glam`
//! and `std`.

pub mod quadrature;
pub mod sampling;
pub mod sequence;
pub mod sh;
