//! The `tactool` binary: parses arguments and runs a command.
use clap::Parser;
use tactool::cli;

fn main() {
    stdout_errors_exit();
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

/// `println!` panics when stdout cannot be written (a closed pipe, as in
/// `tactool library | head -1`, or a full disk): such a panic ends the
/// program with a one-line message and exit status 1 instead; any other
/// panic is reported as before.
fn stdout_errors_exit() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if let Some(why) = msg.strip_prefix("failed printing to stdout: ") {
            eprintln!("tactool: cannot write to stdout: {why}");
            std::process::exit(cli::EXIT_FAILED);
        }
        default(info);
    }));
}
