//! `tactool sim`: one episode on the simulated robot, in one process
//! (planning in process, or via `--server`).
use super::episode::{report, DisturbanceArgs, OutputArgs};
use super::ScenarioArg;
use crate::daemon::{run, Controller, EpisodeConfig, Grpc, InProcess};
use crate::robot::SimRobot;

#[derive(Debug, clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// open: replay the plan; closed: tactile estimator + MPC every knot.
    #[arg(long, value_enum, default_value_t = Controller::Closed)]
    pub controller: Controller,
    #[command(flatten)]
    pub disturbances: DisturbanceArgs,
    /// The object mass the planner believes (the plant keeps the scenario's).
    #[arg(long, value_name = "M")]
    pub planner_mass_kg: Option<f64>,
    /// Tactile frames per second.
    #[arg(long, default_value_t = 30.0)]
    pub tactile_hz: f64,
    #[command(flatten)]
    pub output: OutputArgs,
    /// Ask this Planner service (e.g. http://127.0.0.1:50051) instead of
    /// solving in this process.
    #[arg(long, value_name = "URL")]
    pub server: Option<String>,
}

pub fn run_cli(a: &SimArgs) -> anyhow::Result<i32> {
    let plant = a.scenario.load()?;
    let mut planner_sc = plant.clone();
    if let Some(m) = a.planner_mass_kg {
        anyhow::ensure!(
            m.is_finite() && m > 0.0,
            "--planner-mass-kg = {m}: must be > 0"
        );
        planner_sc.object.mass = m;
    }
    anyhow::ensure!(
        a.tactile_hz.is_finite() && a.tactile_hz >= 1.0,
        "--tactile-hz = {}: must be >= 1",
        a.tactile_hz
    );
    let d = a
        .disturbances
        .disturbances(a.planner_mass_kg.map(|_| plant.object.mass))?;
    let mut robot = SimRobot::new(&plant, &d, a.disturbances.seed, a.tactile_hz);
    let cfg = EpisodeConfig {
        controller: a.controller,
        seed: a.disturbances.seed,
        ..EpisodeConfig::default()
    };
    let r = match &a.server {
        Some(url) => run(&planner_sc, &cfg, &mut Grpc::connect(url)?, &mut robot)?,
        None => run(&planner_sc, &cfg, &mut InProcess, &mut robot)?,
    };
    report(&plant, &r, &a.output)
}
