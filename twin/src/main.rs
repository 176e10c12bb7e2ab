//! The `twin` binary: see `twin --help`.

use std::process::ExitCode;

/// mimalloc in place of the system allocator: the contact twin's steps across a friction
/// reversal copy the Rapier world (about 126 allocations a copy, `cargo run --release -p
/// sphere-twin-tests --bin alloc-count`), and a calibration fit takes many. Results are
/// bit-identical; on the README's four-field contact fit the process took about 10 % less
/// CPU time (and 112 MB at most against 76 MB).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    let code = twin::cli::run(
        std::env::args_os(),
        &mut std::io::stdout(),
        &mut std::io::stderr(),
    );
    ExitCode::from(code)
}
