//! `render`: a CPU preview of a baked asset.

use super::{create_parent, RenderArgs};
use shbake::Result;

pub(super) fn run_render(args: &RenderArgs) -> Result<()> {
    create_parent(&args.output)?;
    let env = match (&args.env, args.source.first_given()) {
        (Some(p), _) => Some(args.source.input(Some(p))?),
        (None, None) => None,
        // Silently drawing the stored lighting would show something the user did not ask for.
        (None, Some(flag)) => {
            return Err(shbake::Error::Usage(format!(
                "{flag} applies to the map given by --env; without --env the asset's stored environment is drawn as baked"
            )))
        }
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
