//! The `tactool` binary: parses arguments and runs a command.
use clap::Parser;

fn main() {
    let cli = tactool::cli::Cli::parse();
    match tactool::cli::run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("tactool: {e:#}");
            std::process::exit(2);
        }
    }
}
