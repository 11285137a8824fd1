//! The `tactool` command line: argument parsing and one module per command.
pub mod json;
pub mod mpc_step;
pub mod plan;

use crate::model::Scenario;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "tactool",
    version,
    about = "Tactile tool manipulation: plan and run tool-pivoting (MODEL.md)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Solve PlanTrajectory: pivot the object from the start to the goal angle.
    Plan(plan::PlanArgs),
    /// Solve the MPC cases M1 (one step after a grasp slip) and M2 (receding horizon).
    MpcStep(mpc_step::MpcArgs),
}

/// `--scenario FILE`, or the embedded R1 when absent.
#[derive(Debug, clap::Args)]
pub struct ScenarioArg {
    /// Scenario file (TOML); default: the embedded reference scenario R1.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
}

impl ScenarioArg {
    pub fn load(&self) -> Result<Scenario, crate::model::ScenarioError> {
        match &self.scenario {
            Some(p) => Scenario::load(p),
            None => Scenario::r1(),
        }
    }
}

/// Runs the command; returns the process exit code.
pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Plan(a) => plan::run(&a),
        Command::MpcStep(a) => mpc_step::run(&a),
    }
}
