//! External programs the benchmarks and tests use.

/// A Go tool (grpcurl, ghz) on PATH, in `$(go env GOPATH)/bin` or in
/// `~/go/bin`, where `scripts/setup.sh` installs them.
pub fn which(name: &str) -> Option<std::path::PathBuf> {
    let mut dirs: Vec<std::path::PathBuf> = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).collect())
        .unwrap_or_default();
    if let Ok(out) = std::process::Command::new("go")
        .args(["env", "GOPATH"])
        .output()
    {
        let gopath = String::from_utf8_lossy(&out.stdout).trim().to_string();
        if !gopath.is_empty() {
            dirs.push(std::path::PathBuf::from(gopath).join("bin"));
        }
    }
    if let Some(h) = std::env::var_os("HOME") {
        dirs.push(std::path::PathBuf::from(h).join("go/bin"));
    }
    dirs.into_iter().map(|d| d.join(name)).find(|p| p.is_file())
}

/// A child process of this binary, stopped when dropped ([`stop`]).
pub struct Child(std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        stop(&mut self.0, STOP_GRACE);
    }
}

/// How long [`stop`] waits after SIGTERM before it kills.
pub const STOP_GRACE: std::time::Duration = std::time::Duration::from_secs(5);

/// Stops `child` as a supervisor would: SIGTERM, so that a server drains and
/// removes its workers' socket directory (killed outright, `serve` left one
/// in /tmp per `bench realtime` run), then SIGKILL if it has not exited
/// within `grace`.
pub fn stop(child: &mut std::process::Child, grace: std::time::Duration) {
    use rustix::process::{kill_process, Pid, Signal};
    // Not yet reaped, so its pid cannot have been reused.
    if !matches!(child.try_wait(), Ok(None)) {
        return;
    }
    let _ = kill_process(Pid::from_child(child), Signal::TERM);
    let t0 = std::time::Instant::now();
    while t0.elapsed() < grace {
        if !matches!(child.try_wait(), Ok(None)) {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// Starts `tactool ARGS` (this binary) and reads the address from its first
/// line, "listening on ADDR" (what `serve` and `mock-robot` print).
pub fn start_listening(args: &[&str]) -> anyhow::Result<(Child, String)> {
    let mut cmd = std::process::Command::new(std::env::current_exe()?);
    cmd.args(args).stderr(std::process::Stdio::null());
    listening(cmd)
}

/// Starts `cmd`, a server that prints "listening on ADDR" first, and reads
/// the address (its stderr as `cmd` sets it).
pub fn listening(mut cmd: std::process::Command) -> anyhow::Result<(Child, String)> {
    use std::io::BufRead;
    let what = format!("{:?}", cmd.get_program());
    let mut child = cmd.stdout(std::process::Stdio::piped()).spawn()?;
    let mut line = String::new();
    if let Some(out) = child.stdout.take() {
        std::io::BufReader::new(out).read_line(&mut line)?;
    }
    let child = Child(child);
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap_or_default()
        .to_owned();
    anyhow::ensure!(!addr.is_empty(), "{what} did not start");
    Ok((child, addr))
}
