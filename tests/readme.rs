//! The README's commands run as written: every `tactool …` line of its `sh`
//! blocks that finishes in seconds (not the servers, the daemon or the
//! benches), with `out/` in a temporary directory. The open loop's episode
//! is the README's example of a failure (exit status 1); every other
//! command succeeds.
use std::path::Path;
use std::process::Command;

/// The `tactool` lines of the README's `sh` blocks, comments stripped.
fn commands(readme: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_sh = false;
    for line in readme.lines() {
        match line.trim() {
            "```sh" => in_sh = true,
            "```" => in_sh = false,
            l if in_sh && l.starts_with("tactool ") => {
                out.push(l.split(" #").next().unwrap_or(l).trim().to_owned())
            }
            _ => {}
        }
    }
    out
}

/// Commands that serve, run for minutes, or start in the background.
fn slow(cmd: &str) -> bool {
    cmd.ends_with('&')
        || ["serve", "daemon", "mock-robot", "bench"]
            .iter()
            .any(|c| cmd.split_whitespace().nth(1) == Some(c))
}

#[test]
fn the_readmes_fast_commands_run_as_written() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    let out = std::env::temp_dir().join(format!("tactool-readme-{}", std::process::id()));
    let fast: Vec<String> = commands(&readme).into_iter().filter(|c| !slow(c)).collect();
    assert!(fast.len() >= 6, "the README lost its commands: {fast:?}");
    for cmd in &fast {
        assert!(
            !cmd.contains(['\'', '"', '|', '>']),
            "not a plain command: {cmd}"
        );
        let args: Vec<String> = cmd
            .split_whitespace()
            .skip(1)
            .map(|a| match a.strip_prefix("out/") {
                Some(rest) => out.join(rest).display().to_string(),
                None => a.to_owned(),
            })
            .collect();
        let run = Command::new(env!("CARGO_BIN_EXE_tactool"))
            .args(&args)
            .current_dir(root)
            .output()
            .expect("tactool runs");
        let want = if cmd.contains("--controller open") {
            1
        } else {
            0
        };
        assert_eq!(
            run.status.code(),
            Some(want),
            "{cmd}: {}{}",
            String::from_utf8_lossy(&run.stdout),
            String::from_utf8_lossy(&run.stderr)
        );
    }
    // What the commands wrote where the README says.
    for f in ["plan", "closed/scene.png"] {
        assert!(out.join(f).exists(), "{f} not written");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_command_reader_takes_sh_blocks_only_and_drops_comments() {
    let text = "```sh\ntactool plan --out out/p   # a plan\nls\n```\ntactool sim\n```text\ntactool x\n```\n";
    assert_eq!(commands(text), vec!["tactool plan --out out/p"]);
    assert!(slow("tactool serve --listen 127.0.0.1:1 &") && slow("tactool bench paper"));
    assert!(!slow("tactool sim --slip-deg 10"));
}
