//! `tactool bench realtime`: N closed-loop episodes with the planner, a
//! robot on a real-time clock (the mock robot or the MuJoCo server) and the
//! daemon as three processes on this machine, as on a robot PC.
use super::episode::ControllerArgs;
use crate::realtime_bench::{self, RealtimeBench};
use ipopt_ffi::LinearSolver;

#[derive(Debug, clap::Args)]
pub struct RealtimeBenchArgs {
    /// Episodes (a fresh mock robot each).
    #[arg(long, default_value_t = 10, value_parser = super::ranges::runs)]
    pub runs: usize,
    /// The grasp slip at t = 0 (degrees; 0: no disturbance).
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true,
          value_parser = super::ranges::slip_deg)]
    pub slip_deg: f64,
    /// The daemon's controller, as `sim`'s.
    #[command(flatten)]
    pub control: ControllerArgs,
    /// The planner's KKT solver (its `serve --linear-solver`).
    #[arg(long, value_name = "mumps|ldl", default_value_t = LinearSolver::default())]
    pub linear_solver: LinearSolver,
    /// The robot: rapier (`tactool mock-robot`) or mujoco
    /// (robots/mujoco/server.py, the daemon given a θ_S regression fitted
    /// on its pads).
    #[arg(long, value_name = "rapier|mujoco", default_value_t = crate::paper::Plant::Rapier)]
    pub plant: crate::paper::Plant,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Keep each episode's `steps.csv`, `episode.json` and plots in `DIR/<i>`
    /// (default: a temporary directory, removed at the end).
    #[arg(long, value_name = "DIR")]
    pub out: Option<std::path::PathBuf>,
}

pub fn run(a: &RealtimeBenchArgs) -> anyhow::Result<i32> {
    super::check_out_dir(a.out.as_deref())?;
    if cfg!(debug_assertions) {
        eprintln!("tactool bench realtime: a debug build cannot keep a real-time robot's pace");
    }
    let out = realtime_bench::run(&RealtimeBench {
        runs: a.runs,
        slip_deg: a.slip_deg,
        control_toml: a.control.resolve()?.to_toml(),
        linear_solver: a.linear_solver,
        plant: a.plant,
        out: a.out.clone(),
    })?;
    if a.json {
        println!("{}", serde_json::to_string(&out)?);
    } else {
        println!(
            "{} of {} episodes succeeded ({}, slip {}°, {}); MPC latency p50 {:.1} ms, p95 {:.1} ms; {} answers missed, {} of them late",
            out.successes,
            out.runs,
            out.plant,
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
