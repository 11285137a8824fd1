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
