//! Pure math: the SH basis and its convention, sphere sampling warps, piecewise-constant
//! distributions, sample sequences and quadrature, SH rotation, windowing and analytic lights.
//! Nothing here reads files or knows about glTF; everything depends only on `glam` and `std`.

pub mod distribution;
pub mod lights;
pub mod quadrature;
pub mod rotate;
pub mod sampling;
pub mod sequence;
pub mod sh;
pub mod window;
