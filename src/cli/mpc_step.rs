//! `tactool mpc-step`: the MPC cases M1 and M2.
use super::json::SolveJson;
use super::{ScenarioArg, SolverArgs};
use crate::model::mpc::run_cases;
use crate::model::plan::plan;
use crate::model::Outcome;
use crate::stats::median;
use serde::Serialize;

#[derive(Debug, clap::Args)]
pub struct MpcArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// The plan's knot t at which M1 steps in.
    #[arg(long, default_value_t = 20)]
    pub knot: usize,
    /// The grasp slip θ_S added to θ_T at knot t, degrees.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true,
          value_parser = super::ranges::slip_deg)]
    pub slip_deg: f64,
    /// M2's receding-horizon steps after M1.
    #[arg(long, default_value_t = 40, value_parser = super::ranges::steps)]
    pub steps: usize,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub solver: SolverArgs,
}

#[derive(Serialize)]
struct M2Json {
    steps: usize,
    median_ms: f64,
    median_iterations: f64,
    all_solved: bool,
    objectives: Vec<f64>,
    iterations: Vec<u32>,
    solve_ms: Vec<f64>,
}

#[derive(Serialize)]
struct MpcJson<'a> {
    m1: SolveJson<'a>,
    m2: M2Json,
}

pub fn run(a: &MpcArgs) -> anyhow::Result<i32> {
    let sc = a.scenario.load()?;
    if !a.slip_deg.is_finite() {
        return Err(super::InvalidArg(format!(
            "--slip-deg = {}: must be a finite number",
            a.slip_deg
        ))
        .into());
    }
    let opts = a.solver.options();
    let p = plan(&sc, &opts)?;
    if p.report.outcome != Outcome::Solved {
        eprintln!(
            "tactool mpc-step: the plan was not solved: {}",
            p.reason.as_deref().unwrap_or("")
        );
        return Ok(1);
    }
    let cases = run_cases(
        &sc,
        &p.report.trajectory,
        &p.report.x,
        a.knot,
        a.slip_deg.to_radians(),
        a.steps,
        &opts,
    )?;
    let ms: Vec<f64> = cases.m2.iter().map(|r| r.solve_ms).collect();
    let its: Vec<f64> = cases.m2.iter().map(|r| f64::from(r.iterations)).collect();
    let all_solved = cases.m2.iter().all(|r| r.outcome == Outcome::Solved);
    let m2 = M2Json {
        steps: cases.m2.len(),
        median_ms: median(&ms),
        median_iterations: median(&its),
        all_solved,
        objectives: cases.m2.iter().map(|r| r.objective).collect(),
        iterations: cases.m2.iter().map(|r| r.iterations).collect(),
        solve_ms: ms,
    };
    let m1_ok = cases.m1.outcome == Outcome::Solved;
    if a.json {
        let j = MpcJson {
            m1: SolveJson::new(&cases.m1, None),
            m2,
        };
        println!("{}", serde_json::to_string(&j)?);
    } else {
        println!(
            "M1 (knot {}, slip {}°): {} ({}) in {} iterations, {:.1} ms, objective {:.6}",
            a.knot,
            a.slip_deg,
            cases.m1.outcome.name(),
            cases.m1.ipopt_status,
            cases.m1.iterations,
            cases.m1.solve_ms,
            cases.m1.objective
        );
        println!(
            "M2 ({} steps): all solved: {}; median {:.2} ms, median {} iterations",
            m2.steps, m2.all_solved, m2.median_ms, m2.median_iterations
        );
    }
    if m1_ok && all_solved {
        Ok(0)
    } else {
        eprintln!("tactool mpc-step: not every step was solved");
        Ok(1)
    }
}
