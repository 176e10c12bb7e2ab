//! The `twin` CLI as a binary of the test crate, so that a test can run it as a child
//! process (and kill it: `sweep::an_interrupted_sweep_completes_to_the_same_csv`).

fn main() -> std::process::ExitCode {
    let code = twin::cli::run(
        std::env::args_os(),
        &mut std::io::stdout(),
        &mut std::io::stderr(),
    );
    std::process::ExitCode::from(code)
}
