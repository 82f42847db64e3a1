//! `render`: a CPU preview of a baked asset.

use super::{create_parent, RenderArgs};
use shbake::Result;

pub(super) fn run_render(args: &RenderArgs) -> Result<()> {
    create_parent(&args.output)?;
    let env = match &args.env {
        Some(p) => Some(args.source.input(Some(p))?),
        None => None,
    };
    let opts = shbake::render::Options {
        width: args.width,
        height: args.height,
        exposure: args.exposure,
        ..Default::default()
    };
    shbake::preview::render_file(&args.file, env.as_ref(), &opts, &args.output)?;
    eprintln!("wrote {}", args.output.display());
    Ok(())
}
