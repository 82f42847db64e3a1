//! `shbake inspect`: a stable, human-readable (or JSON) summary of a baked asset, suitable as a
//! git textconv driver.
