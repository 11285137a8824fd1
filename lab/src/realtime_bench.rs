//! `bench realtime`: N closed-loop episodes with the planner, a robot on a
//! real-time clock (the mock robot, or the MuJoCo server) and the daemon as
//! three processes on this machine, as on a robot PC.
use crate::paper::plant::{saved_regression, start_mujoco, Plant};
use crate::stats::{median, percentile};
use crate::tools::start_listening;
use ipopt_ffi::LinearSolver;
use serde::Serialize;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// What `bench realtime` runs.
#[derive(Debug, Clone)]
pub struct RealtimeBench {
    /// Episodes (a fresh mock robot each).
    pub runs: usize,
    /// The grasp slip at t = 0 (degrees; 0: no disturbance).
    pub slip_deg: f64,
    /// The daemon's controller configuration, as TOML (`--config-toml`).
    pub control_toml: String,
    /// The planner's KKT solver.
    pub linear_solver: LinearSolver,
    /// The robot: the mock robot (rapier) or the MuJoCo server, with the
    /// daemon's θ_S regression fitted on its pads.
    pub plant: Plant,
    /// Where each episode's files go (`DIR/<i>`); `None`: a temporary
    /// directory, removed at the end.
    pub out: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
pub struct Episode {
    pub success: bool,
    pub failure: Option<String>,
    pub final_theta_o_deg: f64,
    pub latency_p50_ms: f64,
    pub latency_p95_ms: f64,
    /// Answers dropped (late or failed), and of them late (past the step
    /// budget).
    pub misses: usize,
    pub late: usize,
    pub max_age_knots: f64,
    pub steps: usize,
}

#[derive(Debug, Serialize)]
pub struct Latency {
    pub p50: f64,
    pub p95: f64,
}

#[derive(Debug, Serialize)]
pub struct Output {
    pub runs: usize,
    pub plant: &'static str,
    pub linear_solver: &'static str,
    pub successes: usize,
    /// Per control step: the answer's latency (asynchronous MPC) or the
    /// solve (blocking), over all episodes.
    pub latency_ms: Latency,
    pub misses: usize,
    pub late: usize,
    pub episodes: Vec<Episode>,
}

/// Runs the episodes, one line each on stderr.
pub fn run(b: &RealtimeBench) -> anyhow::Result<Output> {
    let ls = b.linear_solver.name();
    let (_server, planner) =
        start_listening(&["serve", "--listen", "127.0.0.1:0", "--linear-solver", ls])?;
    let out_dir = b.out.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("tactool-bench-rt-{}", std::process::id()))
    });
    // The daemon fits the rapier plant's pads itself; another plant's, saved.
    let model = match b.plant {
        Plant::Rapier => None,
        other => Some(saved_regression(other, 1)?),
    };
    let (mut episodes, mut latencies) = (Vec::new(), Vec::new());
    for i in 0..b.runs {
        let dir = out_dir.join(i.to_string());
        let (e, lat) = episode(b, &planner, model.as_ref().map(|m| m.path()), &dir)
            .map_err(|e| e.context(format!("episode {i}")))?;
        eprintln!("[{}/{}] {}", i + 1, b.runs, line(&e));
        latencies.extend(lat);
        episodes.push(e);
    }
    if b.out.is_none() {
        let _ = std::fs::remove_dir_all(&out_dir);
    }
    Ok(Output {
        runs: b.runs,
        plant: b.plant.name(),
        linear_solver: ls,
        successes: episodes.iter().filter(|e| e.success).count(),
        latency_ms: Latency {
            p50: median(&latencies),
            p95: percentile(&latencies, 0.95),
        },
        misses: episodes.iter().map(|e| e.misses).sum(),
        late: episodes.iter().map(|e| e.late).sum(),
        episodes,
    })
}

/// One episode against a fresh real-time robot: its record and its steps'
/// latencies (ms).
fn episode(
    b: &RealtimeBench,
    planner: &str,
    model: Option<&Path>,
    dir: &Path,
) -> anyhow::Result<(Episode, Vec<f64>)> {
    let slip = b.slip_deg.to_string();
    let args = [
        "--listen",
        "127.0.0.1:0",
        "--clock",
        "realtime",
        "--slip-deg",
        &slip,
    ];
    let (robot, robot_addr) = match b.plant {
        Plant::Rapier => start_listening(&[&["mock-robot"], &args[..]].concat())?,
        Plant::Mujoco => start_mujoco(&args.map(str::to_owned))?,
    };
    let mut daemon = Command::new(std::env::current_exe()?);
    daemon
        .args(["daemon", "--server", planner, "--robot", &robot_addr])
        .args(["--quiet", "--out"])
        .arg(dir)
        .args(["--config-toml", &b.control_toml]);
    if let Some(m) = model {
        daemon.arg("--tactile-model").arg(m);
    }
    let status = daemon.stdout(Stdio::null()).status()?;
    drop(robot);
    let text = std::fs::read_to_string(dir.join("episode.json"))
        .map_err(|e| anyhow::anyhow!("no episode.json ({e}; daemon exit {status})"))?;
    Ok(read_episode(&serde_json::from_str(&text)?))
}

/// An episode's record from its `episode.json` (which writes NaN as null:
/// read field by field), and each step's latency: the asynchronous answer's,
/// else the blocking solve's.
fn read_episode(r: &Value) -> (Episode, Vec<f64>) {
    let num = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let count = |v: &Value| v.as_u64().unwrap_or(0) as usize;
    let latency = |l: &Value| {
        let a = num(&l["latency_ms"]);
        if a.is_finite() {
            a
        } else {
            num(&l["solve_ms"])
        }
    };
    let lat: Vec<f64> = r["log"]
        .as_array()
        .map(|log| {
            log.iter()
                .map(latency)
                .filter(|v| v.is_finite() && *v > 0.0)
                .collect()
        })
        .unwrap_or_default();
    let e = Episode {
        success: r["success"].as_bool().unwrap_or(false),
        failure: r["failure"].as_str().map(str::to_owned),
        final_theta_o_deg: num(&r["final_theta_o"]).to_degrees(),
        latency_p50_ms: median(&lat),
        latency_p95_ms: percentile(&lat, 0.95),
        misses: count(&r["mpc_misses"]),
        late: count(&r["mpc_late"]),
        max_age_knots: num(&r["max_age_knots"]),
        steps: count(&r["steps"]),
    };
    (e, lat)
}

/// An episode's progress line.
fn line(e: &Episode) -> String {
    format!(
        "{} θ_O {:.2}°, latency p50 {:.1} ms, {} missed ({} late){}",
        if e.success { "success" } else { "FAILED " },
        e.final_theta_o_deg,
        e.latency_p50_ms,
        e.misses,
        e.late,
        e.failure
            .as_ref()
            .map(|f| format!(": {f}"))
            .unwrap_or_default()
    )
}
