//! The `twin` binary: see `twin --help`.

use std::process::ExitCode;

fn main() -> ExitCode {
    let code = twin::cli::run(
        std::env::args_os(),
        &mut std::io::stdout(),
        &mut std::io::stderr(),
    );
    ExitCode::from(code)
}
