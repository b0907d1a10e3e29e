//! The `regtrack` command line: `demo`, `track`, `synth`.
mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
