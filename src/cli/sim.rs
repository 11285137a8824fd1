//! `tactool sim`: one episode on the simulated robot, in one process
//! (planning in process, or via `--server`).
use super::episode::{report, OutputArgs, SimRobotArgs};
use super::episode::{ControllerArg, ControllerArgs};
use super::ScenarioArg;
use crate::daemon::{run_episode, EpisodeConfig, InProcess};
use crate::model::Scenario;
use crate::service::client::GrpcPlanner;
use ipopt_ffi::LinearSolver;

#[derive(Debug, clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// open: replay the plan; closed: tactile estimator + MPC every knot.
    #[arg(long, value_enum, default_value_t = ControllerArg::Closed)]
    pub controller: ControllerArg,
    #[command(flatten)]
    pub robot: SimRobotArgs,
    /// The object mass the planner believes (the plant keeps the scenario's).
    #[arg(long, value_name = "M", value_parser = super::ranges::mass_kg)]
    pub planner_mass_kg: Option<f64>,
    #[command(flatten)]
    pub output: OutputArgs,
    /// Ask this Planner service (e.g. 127.0.0.1:50051; several replicas
    /// comma-separated, as for `daemon`) instead of solving in this process.
    #[arg(long, value_name = "ADDR[,ADDR…]")]
    pub server: Option<String>,
    #[command(flatten)]
    pub control: ControllerArgs,
    /// The KKT solver when planning in this process (with --server: the server's).
    #[arg(long, value_name = "mumps|ldl", default_value_t = LinearSolver::default())]
    pub linear_solver: LinearSolver,
}

pub fn run_cli(a: &SimArgs) -> anyhow::Result<i32> {
    super::check_out_dir(a.output.out.as_deref())?;
    let plant = a.scenario.load()?;
    let planner_sc = match a.planner_mass_kg {
        // What the planner believes, checked like any scenario.
        Some(m) => {
            let mut spec = plant.spec().clone();
            spec.object.mass = m;
            Scenario::try_from(spec).map_err(|e| anyhow::anyhow!("--planner-mass-kg = {m}: {e}"))?
        }
        None => plant.clone(),
    };
    let mut robot = a
        .robot
        .robot(&plant, a.planner_mass_kg.map(|_| plant.object.mass))?;
    let control = a.control.resolve()?;
    let cfg = EpisodeConfig {
        controller: a.controller.into(),
        seed: a.robot.seed,
        ..EpisodeConfig::with(control)
    };
    let r = match &a.server {
        Some(url) => {
            let mut planner = GrpcPlanner::connect(url)?;
            planner.configure(&control);
            run_episode(&planner_sc, &cfg, &mut planner, &mut robot)?
        }
        None => {
            let mut planner = InProcess::new(a.linear_solver, &control.mpc);
            run_episode(&planner_sc, &cfg, &mut planner, &mut robot)?
        }
    };
    report(&plant, &r, &a.output)
}
