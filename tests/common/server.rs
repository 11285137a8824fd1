//! Starts `tactool serve` or `tactool mock-robot` on a free loopback port for
//! a test, stops it on drop (SIGTERM, as a supervisor would).
#![allow(dead_code)]
pub use rustix::process::Signal;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

pub struct Server {
    pub child: Child,
    pub addr: String,
}

impl Server {
    /// `tactool serve` with `extra` arguments.
    pub fn start(extra: &[&str]) -> Self {
        let mut args = vec!["serve", "--listen", "127.0.0.1:0"];
        args.extend_from_slice(extra);
        Self::spawn(&args)
    }

    /// `tactool mock-robot` with `extra` arguments.
    pub fn mock_robot(extra: &[&str]) -> Self {
        let mut args = vec!["mock-robot", "--listen", "127.0.0.1:0"];
        args.extend_from_slice(extra);
        Self::spawn(&args)
    }

    /// A tactool command that prints `listening on ADDR` first.
    fn spawn(args: &[&str]) -> Self {
        Self::spawn_exe(std::path::Path::new(env!("CARGO_BIN_EXE_tactool")), args)
    }

    /// `tactool serve` run from the binary at `exe` (a copy a test may
    /// remove, so that its workers cannot start).
    pub fn start_exe(exe: &std::path::Path, extra: &[&str]) -> Self {
        let mut args = vec!["serve", "--listen", "127.0.0.1:0"];
        args.extend_from_slice(extra);
        Self::spawn_exe(exe, &args)
    }

    /// Another program that prints `listening on ADDR` first (the MuJoCo
    /// robot server).
    pub fn command(program: &str, args: &[&str]) -> Self {
        Self::spawn_exe(std::path::Path::new(program), args)
    }

    fn spawn_exe(exe: &std::path::Path, args: &[&str]) -> Self {
        let mut child = Command::new(exe)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("start {}: {e}", exe.display()));
        let stdout = child.stdout.take().expect("stdout");
        let mut line = String::new();
        BufReader::new(stdout)
            .read_line(&mut line)
            .expect("read the listening line");
        let addr = line
            .trim()
            .strip_prefix("listening on ")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
            .to_owned();
        Server { child, addr }
    }

    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The server's worker processes.
    pub fn workers(&self) -> Vec<u32> {
        // Children hang off the thread that spawned them: read every task's.
        let mut pids: Vec<u32> = std::fs::read_dir(format!("/proc/{}/task", self.pid()))
            .into_iter()
            .flatten()
            .flatten()
            .flat_map(|t| {
                std::fs::read_to_string(t.path().join("children"))
                    .unwrap_or_default()
                    .split_whitespace()
                    .filter_map(|p| p.parse().ok())
                    .collect::<Vec<u32>>()
            })
            .collect();
        pids.sort_unstable();
        pids
    }

    pub fn signal(&self, sig: Signal) {
        signal(self.pid(), sig);
    }

    /// Waits for the server to exit; its exit code.
    pub fn wait(&mut self, limit: Duration) -> Option<i32> {
        let t0 = std::time::Instant::now();
        while t0.elapsed() < limit {
            if let Ok(Some(s)) = self.child.try_wait() {
                return s.code();
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        tactool::tools::stop(&mut self.child, tactool::tools::STOP_GRACE);
    }
}

/// Sends `sig` to process `pid` (a server or one of its workers).
pub fn signal(pid: u32, sig: Signal) {
    try_signal(pid, sig).unwrap_or_else(|e| panic!("{sig:?} to {pid}: {e}"));
}

/// [`signal`], for a process that may have exited.
pub fn try_signal(pid: u32, sig: Signal) -> std::io::Result<()> {
    let to = i32::try_from(pid)
        .ok()
        .and_then(rustix::process::Pid::from_raw)
        .ok_or_else(|| std::io::Error::other(format!("{pid} is no pid")))?;
    Ok(rustix::process::kill_process(to, sig)?)
}

/// grpcurl from PATH or Go's bin directory (`scripts/setup.sh` installs it).
pub fn grpcurl() -> std::path::PathBuf {
    tactool::tools::which("grpcurl")
        .expect("grpcurl not found: run scripts/setup.sh (go install github.com/fullstorydev/grpcurl/cmd/grpcurl@v1.9.3)")
}

/// A loopback address with a port free at the time of the call.
pub fn free_addr() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    format!("127.0.0.1:{port}")
}

/// A plan that takes seconds (N = 1200 with MUMPS: our LDLᵀ would finish it
/// before the tests' kills and deadlines land).
pub fn slow_plan() -> tactool::service::pb::PlanRequest {
    use tactool::service::{client, pb};
    pb::PlanRequest {
        solver: Some(pb::SolverOptions {
            linear_solver: pb::LinearSolver::Mumps as i32,
            ..Default::default()
        }),
        ..client::plan_request(pb::ScenarioRef {
            horizon: Some(1200),
            ..client::r1()
        })
    }
}

/// Runs `tactool daemon` against a planner and a robot; its JSON summary.
pub fn daemon(planner: &Server, robot: &Server, controller: &str) -> serde_json::Value {
    daemon_with(planner, robot, controller, &[])
}

/// [`daemon`] with `extra` arguments.
pub fn daemon_with(
    planner: &Server,
    robot: &Server,
    controller: &str,
    extra: &[&str],
) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_tactool"))
        .args(["daemon", "--server", &planner.url(), "--robot", &robot.addr])
        .args(["--controller", controller, "--json"])
        .args(extra)
        .output()
        .expect("run tactool daemon");
    let stdout = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "daemon output {stdout:?} ({e}); stderr {}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}
