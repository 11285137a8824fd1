//! `tactool sim`: one episode on the simulated robot, in one process.
use super::ScenarioArg;
use crate::report::{line_chart, Series};
use crate::sim::episode::{run, Controller, EpisodeConfig, EpisodeResult, Grpc, InProcess};
use crate::sim::Push;
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// open: replay the plan; closed: tactile estimator + MPC every knot.
    #[arg(long, value_enum, default_value_t = Controller::Closed)]
    pub controller: Controller,
    /// The tool's slip in the grasp at t = 0, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub slip_deg: f64,
    /// Push the object at these times (s), for --push-duration with --push-force.
    #[arg(long = "push-at", value_name = "SECONDS")]
    pub push_at: Vec<f64>,
    /// How long each push lasts (s).
    #[arg(long, default_value_t = 0.2)]
    pub push_duration: f64,
    /// Push force (N, world x) at the object's centre of mass.
    #[arg(long, default_value_t = -0.5, allow_negative_numbers = true)]
    pub push_force: f64,
    /// The object mass the planner believes (the plant keeps the scenario's).
    #[arg(long, value_name = "M")]
    pub planner_mass_kg: Option<f64>,
    /// Seed of the tactile noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Write the step log (CSV, JSON) and plots into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Ask this Planner service (e.g. http://127.0.0.1:50051) instead of
    /// solving in this process.
    #[arg(long, value_name = "URL")]
    pub server: Option<String>,
}

#[derive(Serialize)]
struct Summary<'a> {
    controller: Controller,
    success: bool,
    failure: &'a Option<String>,
    final_theta_o: f64,
    max_estimator_error_deg: f64,
    mpc_median_ms: f64,
    mpc_rate_hz: f64,
    steps: usize,
}

pub fn run_cli(a: &SimArgs) -> anyhow::Result<i32> {
    let plant = a.scenario.load()?;
    anyhow::ensure!(
        a.slip_deg.is_finite() && a.slip_deg.abs() <= 30.0,
        "--slip-deg = {}: must be within ±30",
        a.slip_deg
    );
    let mut planner_sc = plant.clone();
    if let Some(m) = a.planner_mass_kg {
        anyhow::ensure!(
            m.is_finite() && m > 0.0,
            "--planner-mass-kg = {m}: must be > 0"
        );
        planner_sc.object.mass = m;
    }
    for &t in &a.push_at {
        anyhow::ensure!(t.is_finite() && t >= 0.0, "--push-at = {t}: must be >= 0");
    }
    anyhow::ensure!(
        a.push_duration.is_finite() && a.push_duration > 0.0,
        "--push-duration = {}: must be > 0",
        a.push_duration
    );
    anyhow::ensure!(
        a.push_force.is_finite(),
        "--push-force = {}: must be finite",
        a.push_force
    );
    let cfg = EpisodeConfig {
        controller: a.controller,
        slip: a.slip_deg.to_radians(),
        pushes: a
            .push_at
            .iter()
            .map(|&at| Push {
                at,
                duration: a.push_duration,
                force: [a.push_force, 0.0],
            })
            .collect(),
        plant_mass: a.planner_mass_kg.map(|_| plant.object.mass),
        seed: a.seed,
        ..EpisodeConfig::default()
    };
    let r = match &a.server {
        Some(url) => run(&planner_sc, &cfg, &mut Grpc::connect(url)?)?,
        None => run(&planner_sc, &cfg, &mut InProcess)?,
    };
    let s = Summary {
        controller: r.controller,
        success: r.success,
        failure: &r.failure,
        final_theta_o: r.final_theta_o,
        max_estimator_error_deg: r.max_estimator_error_deg,
        mpc_median_ms: r.mpc_median_ms,
        mpc_rate_hz: r.mpc_rate_hz,
        steps: r.steps,
    };
    if a.json {
        println!("{}", serde_json::to_string(&s)?);
    } else {
        println!(
            "{:?} loop: {} — θ_O {:.2}° (goal {:.2}°), estimator error ≤ {:.2}°, MPC median {:.1} ms, {} steps{}",
            r.controller,
            if r.success { "success" } else { "FAILED" },
            r.final_theta_o.to_degrees(),
            r.goal.to_degrees(),
            r.max_estimator_error_deg,
            r.mpc_median_ms,
            r.steps,
            r.failure.as_ref().map(|f| format!(": {f}")).unwrap_or_default()
        );
    }
    if let Some(dir) = &a.out {
        write(dir, &r)?;
    }
    Ok(if r.success { 0 } else { 1 })
}

/// The step log as CSV and JSON, and the plots.
pub fn write(dir: &Path, r: &EpisodeResult) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut csv = String::from("t,knot,theta_o_true,theta_o_est,theta_o_ref,theta_s_true,theta_s_est,theta_g_cmd,w_g_x,w_g_y,estimator_valid,solve_ms,iterations\n");
    for l in &r.log {
        csv += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            l.t,
            l.knot,
            l.theta_o_true,
            l.theta_o_est,
            l.theta_o_ref,
            l.theta_s_true,
            l.theta_s_est,
            l.theta_g_cmd,
            l.w_g[0],
            l.w_g[1],
            l.estimator_valid,
            l.solve_ms,
            l.iterations
        );
    }
    std::fs::write(dir.join("steps.csv"), csv)?;
    std::fs::write(dir.join("episode.json"), serde_json::to_string(r)?)?;
    let deg = |name: &'static str, f: &dyn Fn(&crate::sim::episode::StepLog) -> f64| Series {
        name,
        points: r.log.iter().map(|l| (l.t, f(l).to_degrees())).collect(),
    };
    line_chart(
        dir,
        "theta_o",
        "θ_O: estimate, ground truth, reference",
        "degrees",
        &[
            deg("estimate", &|l| l.theta_o_est),
            deg("ground truth", &|l| l.theta_o_true),
            deg("reference (plan)", &|l| l.theta_o_ref),
        ],
    )?;
    line_chart(
        dir,
        "theta_g",
        "Gripper angle θ_G (commanded)",
        "degrees",
        &[deg("θ_G", &|l| l.theta_g_cmd)],
    )?;
    line_chart(
        dir,
        "theta_s",
        "Tool rotation in the grasp θ_S: tactile vs ground truth",
        "degrees",
        &[
            deg("tactile", &|l| l.theta_s_est),
            deg("ground truth", &|l| l.theta_s_true),
        ],
    )?;
    line_chart(
        dir,
        "forces",
        "Gripper force w_G (commanded)",
        "newtons",
        &[
            Series {
                name: "w_G x",
                points: r.log.iter().map(|l| (l.t, l.w_g[0])).collect(),
            },
            Series {
                name: "w_G y",
                points: r.log.iter().map(|l| (l.t, l.w_g[1])).collect(),
            },
        ],
    )?;
    Ok(())
}
