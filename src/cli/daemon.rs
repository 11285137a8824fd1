//! `tactool daemon`: the robot-side control loop. It plans with the Planner
//! service, then replays the plan or runs the tactile closed loop on a
//! robot: the simulator in this process (`--robot sim`) or one served over
//! gRPC (`--robot ADDR`, e.g. `tactool mock-robot`).
use super::episode::{report, OutputArgs, SimRobotArgs};
use super::episode::{ControllerArg, ControllerArgs};
use super::ScenarioArg;
use crate::daemon::{run_episode_with, ControllerConfig, EpisodeConfig, StepLog};
use crate::robot::Robot;
use crate::service::client::GrpcPlanner;
use crate::service::robot::RemoteRobot;
use crate::tactile::SlipRegression;
use anyhow::Context;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct DaemonArgs {
    /// The Planner service (`tactool serve`), e.g. 127.0.0.1:50051; several
    /// replicas comma-separated, or a name that resolves to several (calls
    /// go round-robin, a step is retried on another replica when one is
    /// unavailable).
    #[arg(long, value_name = "ADDR[,ADDR…]")]
    pub server: String,
    /// `sim`: the simulator in this process; otherwise a robot's gRPC
    /// address (host:port or URL), e.g. a `tactool mock-robot`.
    #[arg(long, value_name = "sim|ADDR", default_value = "sim")]
    pub robot: String,
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// open: replay the plan; closed: tactile estimator + MPC every step.
    #[arg(long, value_enum, default_value_t = ControllerArg::Closed)]
    pub controller: ControllerArg,
    /// The θ_S regression (from `tactool calibrate`); default: fitted at
    /// start on a simulated calibration run.
    #[arg(long, value_name = "FILE")]
    pub tactile_model: Option<PathBuf>,
    /// With `--robot sim` only: the simulated robot's settings.
    #[command(flatten)]
    pub sim: SimRobotArgs,
    #[command(flatten)]
    pub control: ControllerArgs,
    /// No progress lines (one per second of robot time, on stderr).
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub output: OutputArgs,
}

pub fn run(a: &DaemonArgs) -> anyhow::Result<i32> {
    super::check_out_dir(a.output.out.as_deref())?;
    let sc = a.scenario.load()?;
    let control = a.control.resolve()?;
    let mut robot: Box<dyn Robot> = if a.robot == "sim" {
        Box::new(a.sim.robot(&sc, None)?)
    } else {
        let d = a.sim.disturbances(None)?;
        super::arg_ensure!(
            d == crate::robot::Disturbances::default(),
            "--slip-deg and --push-at are for --robot sim; a served robot has its own (tactool mock-robot --slip-deg …)"
        );
        let mut r = RemoteRobot::connect(&crate::service::url(&a.robot))?;
        r.timeout = ControllerConfig::ms(control.safety.robot_timeout_ms);
        Box::new(r)
    };
    let tactile_model = match &a.tactile_model {
        Some(p) => Some(SlipRegression::load(p)?),
        None => None,
    };
    let cfg = EpisodeConfig {
        controller: a.controller.into(),
        tactile_model,
        seed: a.sim.seed,
        ..EpisodeConfig::with(control)
    };
    let mut planner = GrpcPlanner::connect(&a.server)
        .with_context(|| format!("cannot reach the planner at {}", a.server))?;
    planner.configure(&control);
    let quiet = a.quiet || a.output.json;
    let mut last = f64::NEG_INFINITY;
    let mut progress = |l: &StepLog| {
        if !quiet && l.t - last >= 1.0 - 1e-9 {
            last = l.t;
            // Blocking steps report their solve; asynchronous ones the
            // applied answer's age and the misses.
            let mpc = if l.holding && !l.age_knots.is_finite() {
                format!("MPC: no answer, HOLDING ({} missed)", l.misses)
            } else if l.age_knots.is_finite() || l.misses > 0 || l.holding {
                format!(
                    "MPC answer {:.1} knots old, {} missed ({} late){}",
                    l.age_knots,
                    l.misses,
                    l.late,
                    if l.holding { ", HOLDING" } else { "" }
                )
            } else {
                format!("MPC {:6.1} ms, {} it", l.solve_ms, l.iterations)
            };
            eprintln!(
                "t = {:5.1} s  θ_O {:6.2}° (reference {:6.2}°)  θ_S {:6.2}°  {}  {mpc}",
                l.t,
                l.theta_o_est.to_degrees(),
                l.theta_o_ref.to_degrees(),
                l.theta_s_est.to_degrees(),
                if l.contact { "contact" } else { "approaching" },
            );
        }
    };
    let r = run_episode_with(&sc, &cfg, &mut planner, robot.as_mut(), &mut progress)?;
    report(&sc, &r, &a.output)
}
