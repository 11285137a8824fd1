//! `tactool plan`.
use super::json::SolveJson;
use super::{ScenarioArg, SolverArgs};
use crate::model::plan::plan;
use crate::model::Outcome;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// Knots after the start (overrides the scenario's task.horizon).
    #[arg(long, allow_negative_numbers = true)]
    pub horizon: Option<usize>,
    /// Goal angle θ_O,g in degrees (overrides task.goal_deg).
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub goal_deg: Option<f64>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write the trajectory (CSV) and plots (PNG, SVG) into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub solver: SolverArgs,
}

pub fn run(a: &PlanArgs) -> anyhow::Result<i32> {
    super::check_out_dir(a.out.as_deref())?;
    let mut sc = a.scenario.load()?;
    if let Some(h) = a.horizon {
        sc = sc.with_horizon(h)?;
    }
    if let Some(g) = a.goal_deg {
        sc = sc.with_goal_deg(g)?;
    }
    let opts = a.solver.options();
    let p = plan(&sc, &opts)?;
    let r = &p.report;
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&SolveJson::new(r, p.reason.as_deref()))?
        );
    } else {
        println!(
            "{}: {} ({}) in {} iterations, {:.1} ms; objective {:.6}; θ_O {:.2}° → {:.2}° over {} knots",
            sc.name,
            r.outcome.name(),
            r.ipopt_status,
            r.iterations,
            r.solve_ms,
            r.objective,
            r.trajectory.theta_o[0].to_degrees(),
            r.trajectory.theta_o[r.trajectory.knots() - 1].to_degrees(),
            r.trajectory.knots() - 1
        );
    }
    if let Some(dir) = &a.out {
        crate::report::write_plan(dir, &sc, &r.trajectory)?;
        if !a.json {
            println!("wrote {}", dir.display());
        }
    }
    if r.outcome != Outcome::Solved {
        eprintln!(
            "tactool plan: {}",
            p.reason.as_deref().unwrap_or(r.outcome.name())
        );
    }
    Ok(r.outcome.exit_code())
}
