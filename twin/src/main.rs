//! The `twin` binary: see `twin --help`.

use std::process::ExitCode;

/// mimalloc in place of the system allocator: the contact twin's steps across a friction
/// reversal copy the Rapier world (84 allocations a copy, 112 a step across a reversal on
/// flat ground: `cargo run --release -p sphere-twin-tests --bin alloc-count`), and a
/// calibration fit takes many. Results are
/// bit-identical; on the four-field contact fit of a 3 s log, both binaries run at once on
/// one thread each, the process took 8 % less CPU time (the 20 s log's: 113-115 MB at most
/// against 71-76 MB).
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
