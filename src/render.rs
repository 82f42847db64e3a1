//! A small CPU preview rasterizer: Gouraud-interpolated per-vertex radiance (the shader snippet's
//! math), z-buffered, tone-mapped to sRGB.
