//! `tactool bench realtime`: N closed-loop episodes with the planner, the
//! mock robot on a real-time clock and the daemon as three processes of this
//! binary on this machine, as on a robot PC.
use super::episode::ControllerArgs;
use crate::stats::{median, percentile};
use crate::tools::start_listening;
use ipopt_ffi::LinearSolver;
use serde::Serialize;
use std::process::{Command, Stdio};

#[derive(Debug, clap::Args)]
pub struct RealtimeBenchArgs {
    /// Episodes (a fresh mock robot each).
    #[arg(long, default_value_t = 10)]
    pub runs: usize,
    /// The grasp slip at t = 0 (degrees; 0: no disturbance).
    #[arg(long, default_value_t = 10.0)]
    pub slip_deg: f64,
    /// The daemon's controller, as `sim`'s.
    #[command(flatten)]
    pub control: ControllerArgs,
    /// The planner's KKT solver (its `serve --linear-solver`).
    #[arg(long, value_name = "mumps|ldl", default_value_t = LinearSolver::default())]
    pub linear_solver: LinearSolver,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Keep each episode's `steps.csv`, `episode.json` and plots in `DIR/<i>`
    /// (default: a temporary directory, removed at the end).
    #[arg(long, value_name = "DIR")]
    pub out: Option<std::path::PathBuf>,
}

#[derive(Debug, Serialize)]
struct Episode {
    success: bool,
    failure: Option<String>,
    final_theta_o_deg: f64,
    latency_p50_ms: f64,
    latency_p95_ms: f64,
    /// Answers dropped (late or failed), and of them late (past the step
    /// budget).
    misses: usize,
    late: usize,
    max_age_knots: f64,
    steps: usize,
}

#[derive(Debug, Serialize)]
struct Latency {
    p50: f64,
    p95: f64,
}

#[derive(Debug, Serialize)]
struct Output {
    runs: usize,
    linear_solver: &'static str,
    successes: usize,
    /// Per control step: the answer's latency (asynchronous MPC) or the
    /// solve (blocking), over all episodes.
    latency_ms: Latency,
    misses: usize,
    late: usize,
    episodes: Vec<Episode>,
}

pub fn run(a: &RealtimeBenchArgs) -> anyhow::Result<i32> {
    super::arg_ensure!(a.runs >= 1, "--runs = {}: must be at least 1", a.runs);
    super::check_out_dir(a.out.as_deref())?;
    let control = a.control.resolve()?.to_toml();
    if cfg!(debug_assertions) {
        eprintln!("tactool bench realtime: a debug build cannot keep a real-time robot's pace");
    }
    let ls = a.linear_solver.name();
    let (_server, planner) =
        start_listening(&["serve", "--listen", "127.0.0.1:0", "--linear-solver", ls])?;
    let out_dir = a.out.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("tactool-bench-rt-{}", std::process::id()))
    });
    let (mut episodes, mut latencies) = (Vec::new(), Vec::new());
    for i in 0..a.runs {
        let slip = a.slip_deg.to_string();
        let (robot, robot_addr) = start_listening(&[
            "mock-robot",
            "--listen",
            "127.0.0.1:0",
            "--clock",
            "realtime",
            "--slip-deg",
            &slip,
        ])?;
        let dir = out_dir.join(i.to_string());
        let mut cmd = Command::new(std::env::current_exe()?);
        cmd.args([
            "daemon",
            "--server",
            &planner,
            "--robot",
            &robot_addr,
            "--quiet",
            "--out",
        ])
        .arg(&dir)
        .args(["--config-toml", &control]);
        let status = cmd.stdout(Stdio::null()).status()?;
        drop(robot);
        let text = std::fs::read_to_string(dir.join("episode.json")).map_err(|e| {
            anyhow::anyhow!("episode {i}: no episode.json ({e}; daemon exit {status})")
        })?;
        // episode.json writes NaN as null: read it field by field.
        let r: serde_json::Value = serde_json::from_str(&text)?;
        let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
        let lat: Vec<f64> = r["log"]
            .as_array()
            .map(|log| {
                log.iter()
                    .map(|l| {
                        let a = num(&l["latency_ms"]);
                        if a.is_finite() {
                            a
                        } else {
                            num(&l["solve_ms"])
                        }
                    })
                    .filter(|v| v.is_finite() && *v > 0.0)
                    .collect()
            })
            .unwrap_or_default();
        latencies.extend(&lat);
        let e = Episode {
            success: r["success"].as_bool().unwrap_or(false),
            failure: r["failure"].as_str().map(str::to_owned),
            final_theta_o_deg: num(&r["final_theta_o"]).to_degrees(),
            latency_p50_ms: median(&lat),
            latency_p95_ms: percentile(&lat, 0.95),
            misses: r["mpc_misses"].as_u64().unwrap_or(0) as usize,
            late: r["mpc_late"].as_u64().unwrap_or(0) as usize,
            max_age_knots: num(&r["max_age_knots"]),
            steps: r["steps"].as_u64().unwrap_or(0) as usize,
        };
        eprintln!(
            "[{}/{}] {} θ_O {:.2}°, latency p50 {:.1} ms, {} missed ({} late){}",
            i + 1,
            a.runs,
            if e.success { "success" } else { "FAILED " },
            e.final_theta_o_deg,
            e.latency_p50_ms,
            e.misses,
            e.late,
            e.failure
                .as_ref()
                .map(|f| format!(": {f}"))
                .unwrap_or_default()
        );
        episodes.push(e);
    }
    if a.out.is_none() {
        let _ = std::fs::remove_dir_all(&out_dir);
    }
    let out = Output {
        runs: a.runs,
        linear_solver: ls,
        successes: episodes.iter().filter(|e| e.success).count(),
        latency_ms: Latency {
            p50: median(&latencies),
            p95: percentile(&latencies, 0.95),
        },
        misses: episodes.iter().map(|e| e.misses).sum(),
        late: episodes.iter().map(|e| e.late).sum(),
        episodes,
    };
    if a.json {
        println!("{}", serde_json::to_string(&out)?);
    } else {
        println!(
            "{} of {} episodes succeeded (slip {}°, {}); MPC latency p50 {:.1} ms, p95 {:.1} ms; {} answers missed, {} of them late",
            out.successes,
            out.runs,
            a.slip_deg,
            out.linear_solver,
            out.latency_ms.p50,
            out.latency_ms.p95,
            out.misses,
            out.late
        );
    }
    Ok(if out.successes == out.runs { 0 } else { 1 })
}
