//! The `tactool` binary: parses arguments and runs a command.
use clap::Parser;
use tactool::cli;

fn main() {
    let parsed = match cli::Cli::try_parse() {
        Ok(c) => c,
        // --help and --version print and succeed; a bad argument is invalid
        // input like any other.
        Err(e) => {
            let _ = e.print();
            std::process::exit(if e.use_stderr() { cli::EXIT_INVALID } else { 0 });
        }
    };
    match cli::run(parsed) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("tactool: {e:#}");
            std::process::exit(cli::exit_code(&e));
        }
    }
}
