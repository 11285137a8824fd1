//! The `tactool` command line: argument parsing and one module per command.
pub mod bench;
pub mod bench_grpc;
pub mod bench_library;
pub mod bench_paper;
mod bench_realtime;
pub mod calibrate;
pub mod config;
pub mod daemon;
pub mod episode;
pub mod health;
pub mod json;
pub mod mock_robot;
pub mod mpc_step;
pub mod plan;
mod ranges;
pub mod serve;
pub mod sim;

use crate::model::{ModelError, Scenario, ScenarioError, SolveOptions};
use clap::{Parser, Subcommand};
use ipopt_ffi::{LinearSolver, OptionValue};
use std::path::PathBuf;

/// A command-line value that cannot be used (exit status
/// [`EXIT_INVALID`], like a scenario value out of its range).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InvalidArg(pub String);

/// Returns [`InvalidArg`] from the function unless `cond` holds.
macro_rules! arg_ensure {
    ($cond:expr, $($fmt:tt)+) => {
        if !$cond {
            return Err($crate::cli::InvalidArg(format!($($fmt)+)).into());
        }
    };
}
pub(crate) use arg_ensure;

/// A text file named by flag `flag` ([`crate::model::limits::read_file`]:
/// a regular file, read with a limit).
pub fn read_limited(path: &std::path::Path, flag: &str) -> Result<String, InvalidArg> {
    crate::model::limits::read_file(path)
        .map_err(|e| InvalidArg(format!("{flag} {}: {e}", path.display())))
}

/// `--out DIR`, checked before any work: an existing path must be a
/// directory (it is created otherwise).
pub fn check_out_dir(dir: Option<&std::path::Path>) -> Result<(), InvalidArg> {
    check_dir("--out", dir)
}

/// [`check_out_dir`] for a directory flag of another name.
pub fn check_dir(flag: &str, dir: Option<&std::path::Path>) -> Result<(), InvalidArg> {
    match dir {
        Some(d) if d.exists() && !d.is_dir() => Err(InvalidArg(format!(
            "{flag} {}: exists and is not a directory",
            d.display()
        ))),
        _ => Ok(()),
    }
}

/// A bench's JSON: `results.json` in `--out DIR` if given, and on stdout
/// with `--json`.
pub fn emit_results(
    dir: Option<&std::path::Path>,
    json: bool,
    out: &serde_json::Value,
) -> anyhow::Result<()> {
    if let Some(dir) = dir {
        std::fs::write(dir.join("results.json"), serde_json::to_string_pretty(out)?)?;
    }
    if json {
        println!("{}", serde_json::to_string(out)?);
    }
    Ok(())
}

/// Exit statuses (README, "Commands"): 0 success, 1 a failed solve or
/// episode or any other failure, 2 infeasible, 3 invalid input.
pub const EXIT_FAILED: i32 = 1;
pub const EXIT_INVALID: i32 = 3;

/// The exit status for an error: [`EXIT_INVALID`] when the input was at
/// fault (an argument, a scenario file or value, an MPC input).
pub fn exit_code(e: &anyhow::Error) -> i32 {
    let invalid = e.chain().any(|c| {
        c.is::<InvalidArg>()
            || c.is::<crate::daemon::config::ConfigError>()
            || c.is::<ScenarioError>()
            || c.is::<crate::model::limits::OutOfRange>()
            || matches!(
                c.downcast_ref::<ModelError>(),
                Some(
                    ModelError::Scenario(_)
                        | ModelError::Input(_)
                        | ModelError::Solver(
                            ipopt_ffi::SolveError::InvalidOption { .. }
                                | ipopt_ffi::SolveError::OptionsRejected(_)
                        )
                )
            )
    });
    if invalid {
        EXIT_INVALID
    } else {
        EXIT_FAILED
    }
}

#[derive(Debug, Parser)]
#[command(
    name = "tactool",
    version,
    about = "Tactile tool manipulation: plan and run tool-pivoting (MODEL.md)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: CliCommand,
}

#[derive(Debug, Subcommand)]
pub enum CliCommand {
    /// Solve PlanTrajectory: pivot the object from the start to the goal angle.
    Plan(plan::PlanArgs),
    /// Solve the MPC cases M1 (one step after a grasp slip) and M2 (receding horizon).
    MpcStep(mpc_step::MpcArgs),
    /// List the embedded library of objects, tools and surfaces.
    Library,
    /// Benchmarks (release builds): `bench solver` (R1, M1, M2 beside the CasADi peers), `bench realtime` (three-process episodes).
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Time SolveMpcStep over gRPC against the in-process solve, and ghz throughput.
    BenchGrpc(bench_grpc::BenchGrpcArgs),
    /// Record tactile calibration data, fit the θ_S regression, save it.
    Calibrate(calibrate::CalibrateArgs),
    /// One episode on the simulated robot (open or closed loop; planning in process or via --server).
    Sim(sim::SimArgs),
    /// The robot-side control loop: plan via the server, then open or closed loop on a robot.
    Daemon(daemon::DaemonArgs),
    /// Serve the simulated robot over gRPC (tactool.robot.v1), as a hardware driver would.
    MockRobot(mock_robot::MockRobotArgs),
    /// Serve tactool.v1.Planner over gRPC (solves run in worker processes).
    Serve(serve::ServeArgs),
    /// The controller's configuration: `config show` prints the effective one as TOML.
    #[command(subcommand)]
    Config(config::ConfigCommand),
    /// Ask a running server's health service (exit status 0: SERVING).
    Health(health::HealthArgs),
    /// A solver process of `serve` (started by the server, not by hand).
    #[command(hide = true)]
    Worker(serve::WorkerArgs),
}

/// `--scenario FILE`, or the embedded R1 when absent.
#[derive(Debug, clap::Args)]
pub struct ScenarioArg {
    /// Scenario file (TOML); default: the embedded reference scenario R1.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Swap in a library object (see `tactool library`).
    #[arg(long, value_name = "NAME")]
    pub object: Option<String>,
    /// Swap in a library tool.
    #[arg(long, value_name = "NAME")]
    pub tool: Option<String>,
    /// Swap in a library surface (friction set).
    #[arg(long, value_name = "NAME")]
    pub surface: Option<String>,
    /// Start the tool and the gripper at this angle, degrees (θ_T,s = θ_G,s;
    /// R1: 135). An object R1's angle cannot hold needs another (`tactool
    /// library` prints one that holds each object).
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub start_tool_deg: Option<f64>,
}

impl ScenarioArg {
    pub fn load(&self) -> Result<Scenario, crate::model::ScenarioError> {
        let sc = match &self.scenario {
            Some(p) => Scenario::load(p)?,
            None => Scenario::r1()?,
        };
        let sc = sc.with_parts(
            self.object.as_deref(),
            self.tool.as_deref(),
            self.surface.as_deref(),
        )?;
        match self.start_tool_deg {
            Some(d) => sc.with_start_tool(d.to_radians()),
            None => Ok(sc),
        }
    }
}

/// Solver settings shared by the solving commands.
#[derive(Debug, Clone, clap::Args)]
pub struct SolverArgs {
    /// Ipopt's print_level (0 silent .. 12); Ipopt's log goes to stderr, so
    /// that stdout keeps only tactool's own output (`--json`).
    #[arg(long, default_value_t = 0, value_parser = ranges::print_level)]
    pub print_level: i32,
    /// A raw Ipopt option NAME=VALUE (repeatable); integers are passed as
    /// Ipopt integers (write 0.0 for a Number option), other numbers as
    /// numbers, the rest as strings.
    #[arg(long = "ipopt", value_name = "NAME=VALUE", value_parser = parse_ipopt_option)]
    pub ipopt: Vec<(String, OptionValue)>,
    /// The KKT solver: `ldl` (ours, crate kkt) or Debian's `mumps`.
    #[arg(long, value_name = "mumps|ldl", default_value_t = LinearSolver::default())]
    pub linear_solver: LinearSolver,
}

impl SolverArgs {
    pub fn options(&self) -> SolveOptions {
        let mut extra = self.ipopt.clone();
        if self.print_level > 0 {
            extra.push(("output_file".into(), OptionValue::Str("/dev/stderr".into())));
            extra.push((
                "file_print_level".into(),
                OptionValue::Int(self.print_level),
            ));
        }
        SolveOptions {
            print_level: 0,
            extra,
            linear_solver: self.linear_solver,
            ..SolveOptions::default()
        }
    }
}

fn parse_ipopt_option(s: &str) -> Result<(String, OptionValue), String> {
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| format!("{s:?}: expected NAME=VALUE"))?;
    let value = if let Ok(i) = v.parse::<i32>() {
        OptionValue::Int(i)
    } else if let Ok(x) = v.parse::<f64>() {
        // Ipopt takes no NaN or infinity for a Number option ("inf" as a
        // word is a string: some options take it).
        if !x.is_finite() {
            return Err(format!("{s:?}: {v} is not a finite number"));
        }
        OptionValue::Num(x)
    } else {
        OptionValue::Str(v.to_owned())
    };
    Ok((k.trim().to_owned(), value))
}

/// Runs the command; returns the process exit code.
pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        CliCommand::Plan(a) => plan::run(&a),
        CliCommand::MpcStep(a) => mpc_step::run(&a),
        CliCommand::Library => library(),
        CliCommand::Bench(a) => bench::run(&a),
        CliCommand::Serve(a) => serve::run(&a),
        CliCommand::Config(c) => config::run(&c),
        CliCommand::Health(a) => health::run(&a),
        CliCommand::BenchGrpc(a) => bench_grpc::run(&a),
        CliCommand::Calibrate(a) => calibrate::run(&a),
        CliCommand::Sim(a) => sim::run_cli(&a),
        CliCommand::Daemon(a) => daemon::run(&a),
        CliCommand::MockRobot(a) => mock_robot::run(&a),
        CliCommand::Worker(a) => serve::worker(&a),
    }
}

fn library() -> anyhow::Result<i32> {
    use crate::model::plan::{hold_margin, holding_tool_angle};
    let lib = crate::model::scenario::Library::embedded()?;
    let task = Scenario::r1()?.with_goal_deg(LIBRARY_GOAL_DEG)?;
    println!("objects (with R1's stick, wood and task at a {LIBRARY_GOAL_DEG}° goal: the pivot sequence; the start tool angle that holds it):");
    for o in lib.objects.keys() {
        let sc = task.clone().with_parts(Some(o), None, None)?;
        let seq: Vec<String> = sc
            .pivots()
            .iter()
            .map(|p| format!("{} from {:.2}°", p.vertex, p.from.to_degrees()))
            .collect();
        let start = if hold_margin(&sc, sc.start) > 0.0 {
            "R1's 135°".to_owned()
        } else {
            holding_tool_angle(&sc).map_or("none".into(), |a| format!("{:.1}°", a.to_degrees()))
        };
        println!(
            "  {o:<13} {}\n                pivots {}; start tool {start}",
            lib.describe("object", o),
            seq.join(", then ")
        );
    }
    println!("tools:");
    for t in lib.tools.keys() {
        println!("  {t:<13} {}", lib.describe("tool", t));
    }
    println!("surfaces (mu_a, mu_b, mu_c):");
    for (name, f) in &lib.surfaces {
        println!(
            "  {name:<13} {} ({}, {}, {})",
            lib.describe("surface", name),
            f.mu_a,
            f.mu_b,
            f.mu_c
        );
    }
    println!("use: tactool plan --object NAME --tool NAME --surface NAME [--goal-deg 15] [--start-tool-deg D]");
    Ok(0)
}

/// The goal `tactool library` and `bench library` pivot the library's
/// objects to (tall ones tip over their pivot before R1's 20°).
pub const LIBRARY_GOAL_DEG: f64 = 15.0;
