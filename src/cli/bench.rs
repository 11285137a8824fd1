//! `tactool bench`: solve times of R1 (PlanTrajectory) and M2 (SolveMpcStep).
//! Build with `--release`; timings belong here, not in tests.
use super::{ScenarioArg, SolverArgs};
use crate::model::mpc::run_cases;
use crate::model::plan::plan;
use crate::model::{Outcome, Report};
use crate::stats::{median, percentile};
use ipopt_ffi::OptionValue;
use serde::Serialize;

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// Repetitions of each case (medians are reported).
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// M2's receding-horizon steps.
    #[arg(long, default_value_t = 40)]
    pub steps: usize,
    /// Also print Ipopt's own timing statistics for one R1 solve.
    #[arg(long)]
    pub ipopt_timing: bool,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub solver: SolverArgs,
}

#[derive(Debug, Serialize)]
struct Case {
    name: &'static str,
    solves: usize,
    median_ms: f64,
    p90_ms: f64,
    median_iterations: f64,
    /// Share of solve time in the model's callbacks (f, ∇f, g, J, H).
    callback_share: f64,
}

fn case(name: &'static str, reports: &[&Report]) -> Case {
    let ms: Vec<f64> = reports.iter().map(|r| r.solve_ms).collect();
    let p90 = percentile(&ms, 0.9);
    let total: f64 = ms.iter().sum();
    let cb: f64 = reports.iter().map(|r| r.callback_ms).sum();
    Case {
        name,
        solves: reports.len(),
        median_ms: median(&ms),
        p90_ms: p90,
        median_iterations: median(
            &reports
                .iter()
                .map(|r| f64::from(r.iterations))
                .collect::<Vec<_>>(),
        ),
        callback_share: cb / total,
    }
}

pub fn run(a: &BenchArgs) -> anyhow::Result<i32> {
    if cfg!(debug_assertions) {
        eprintln!(
            "tactool bench: this is a debug build; build with --release for meaningful times"
        );
    }
    anyhow::ensure!(a.runs >= 1, "--runs = {}: must be at least 1", a.runs);
    let sc = a.scenario.load()?;
    let opts = a.solver.options();
    let mut plans = Vec::new();
    let mut m1 = Vec::new();
    let mut m2 = Vec::new();
    for _ in 0..a.runs {
        let p = plan(&sc, &opts)?.report;
        anyhow::ensure!(
            p.outcome == Outcome::Solved,
            "R1 plan not solved: {}",
            p.ipopt_status
        );
        let cases = run_cases(
            &sc,
            &p.trajectory,
            &p.x,
            20,
            10f64.to_radians(),
            a.steps,
            &opts,
        )?;
        anyhow::ensure!(
            cases.m2.iter().all(|r| r.outcome == Outcome::Solved),
            "an M2 step was not solved"
        );
        m1.push(cases.m1);
        m2.extend(cases.m2);
        plans.push(p);
    }
    let cases = [
        case("R1 plan (N=160)", &plans.iter().collect::<Vec<_>>()),
        case("M1 step (cold duals)", &m1.iter().collect::<Vec<_>>()),
        case("M2 steps (warm)", &m2.iter().collect::<Vec<_>>()),
    ];
    if a.json {
        println!("{}", serde_json::to_string(&cases)?);
    } else {
        println!(
            "{:<22} {:>6} {:>10} {:>10} {:>10} {:>10}",
            "case", "solves", "median ms", "p90 ms", "med. iter", "callbacks"
        );
        for c in &cases {
            println!(
                "{:<22} {:>6} {:>10.2} {:>10.2} {:>10} {:>9.1}%",
                c.name,
                c.solves,
                c.median_ms,
                c.p90_ms,
                c.median_iterations,
                100.0 * c.callback_share
            );
        }
    }
    if a.ipopt_timing {
        let mut o = opts.clone();
        o.print_level = o.print_level.max(3);
        o.extra.push((
            "print_timing_statistics".into(),
            OptionValue::Str("yes".into()),
        ));
        println!("\nIpopt's timing statistics for one R1 plan:");
        plan(&sc, &o)?;
    }
    Ok(0)
}
