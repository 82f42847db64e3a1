//! The `shbake` binary: parse arguments, run, map the result to an exit code. Nothing else.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    // A panic is a bug: say so, and exit with the internal-error code rather than Rust's 101.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("shbake: internal error (this is a bug, please report it): {info}");
    }));
    match std::panic::catch_unwind(cli::run) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(err)) => {
            eprintln!("shbake: error: {err}");
            ExitCode::from(err.class().exit_code() as u8)
        }
        Err(_) => ExitCode::from(shbake::ErrorClass::Internal.exit_code() as u8),
    }
}
