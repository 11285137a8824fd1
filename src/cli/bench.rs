//! `tactool bench solver`: R1, M1, M2 and R1 at other horizons, with MUMPS
//! and with our LDLᵀ, beside the CasADi peers (`bench/peers/`), in one run.
//! Build with `--release`; timings belong here, not in tests.
use super::{ScenarioArg, SolverArgs};
use crate::solver_bench::{self, SolverBench};

#[derive(Debug, clap::Subcommand)]
pub enum BenchCommand {
    /// Solve times against CasADi + Ipopt and CasADi + FATROP (R1, M1, M2, R1 at N = 80..640).
    Solver(SolverBenchArgs),
    /// Closed-loop episodes with planner, real-time mock robot and daemon as three processes.
    Realtime(super::bench_realtime::RealtimeBenchArgs),
    /// The paper's Tables I and II and its estimator figure, from randomized trials on the plant.
    Paper(super::bench_paper::PaperBenchArgs),
    /// Every library object × tool × surface: plan, then open and closed loop on the plant.
    #[command(
        after_help = "Exit status: 0 when every combination ran to a result (a failed loop or an \
                      infeasible plan is a result); 1 when the planner or a loop returned an error \
                      (case \"error\"); 3 for invalid arguments."
    )]
    Library(super::bench_library::LibraryBenchArgs),
}

#[derive(Debug, clap::Args)]
pub struct SolverBenchArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// Repetitions of each case (medians are reported).
    #[arg(long, default_value_t = 5, value_parser = super::ranges::runs)]
    pub runs: usize,
    /// M2's receding-horizon steps.
    #[arg(long, default_value_t = 40, value_parser = super::ranges::steps)]
    pub steps: usize,
    /// Horizons N at which R1 is also planned (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "80,160,320,640")]
    pub horizons: Vec<usize>,
    /// Leave out the CasADi peers.
    #[arg(long)]
    pub no_peers: bool,
    /// Also print Ipopt's own timing statistics for one R1 solve per linear solver.
    #[arg(long)]
    pub ipopt_timing: bool,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub solver: SolverArgs,
}

pub fn run(cmd: &BenchCommand) -> anyhow::Result<i32> {
    match cmd {
        BenchCommand::Solver(a) => solver(a),
        BenchCommand::Realtime(a) => super::bench_realtime::run(a),
        BenchCommand::Paper(a) => super::bench_paper::run(a),
        BenchCommand::Library(a) => super::bench_library::run(a),
    }
}

fn solver(a: &SolverBenchArgs) -> anyhow::Result<i32> {
    if cfg!(debug_assertions) {
        eprintln!(
            "tactool bench: this is a debug build; build with --release for meaningful times"
        );
    }
    let sc = a.scenario.load()?;
    let base = a.solver.options();
    let bench = SolverBench {
        runs: a.runs,
        steps: a.steps,
        horizons: a.horizons.clone(),
        peers: !a.no_peers,
    };
    let out = solver_bench::measure(&sc, &bench, &base)?;
    if a.json {
        println!("{}", serde_json::to_string(&out)?);
    } else {
        solver_bench::print_table(&out);
    }
    if a.ipopt_timing {
        solver_bench::ipopt_timing(&sc, &base)?;
    }
    Ok(0)
}
