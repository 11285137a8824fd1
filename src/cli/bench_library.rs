//! `tactool bench library`: every library object × tool × surface planned
//! with R1's task, then run open and closed loop on the plant (the paper's
//! Fig. openTO sweep), with the failure case per combination.
use crate::daemon::{calibrated_regression, ControllerKind, InProcess};
use crate::model::SolveOptions;
use crate::paper::library::{combos, run_combo, GOAL_DEG};
use crate::paper::library_report::{print_table, write_scenes};
use crate::progress::Progress;
use ipopt_ffi::LinearSolver;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct LibraryBenchArgs {
    /// Objects to run, comma-separated (default: all of `tactool library`).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub objects: Vec<String>,
    /// Tools to run, comma-separated (default: all).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub tools: Vec<String>,
    /// Surfaces to run, comma-separated (default: all).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub surfaces: Vec<String>,
    /// The loops to run on each plan.
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        default_value = "open,closed"
    )]
    pub controllers: Vec<LoopArg>,
    /// Print one JSON object: {"goal_deg", "combinations": [one record per combination]}.
    #[arg(long)]
    pub json: bool,
    /// Write results.json and each episode's final scenes (DIR/OBJECT-TOOL-SURFACE/LOOP/scene.png, .svg).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The KKT solver.
    #[arg(long, value_name = "mumps|ldl", default_value_t = LinearSolver::default())]
    pub linear_solver: LinearSolver,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LoopArg {
    Open,
    Closed,
}

pub fn run(a: &LibraryBenchArgs) -> anyhow::Result<i32> {
    let list =
        combos(&a.objects, &a.tools, &a.surfaces).map_err(|e| super::InvalidArg(e.to_string()))?;
    super::check_out_dir(a.out.as_deref())?;
    let loops: Vec<ControllerKind> = a
        .controllers
        .iter()
        .map(|l| match l {
            LoopArg::Open => ControllerKind::Open,
            LoopArg::Closed => ControllerKind::Closed,
        })
        .collect();
    let regression = calibrated_regression(1)?;
    let mut planner = InProcess {
        linear_solver: a.linear_solver,
        ..InProcess::default()
    };
    let opts = SolveOptions {
        linear_solver: a.linear_solver,
        ..SolveOptions::default()
    };
    let mut progress = Progress::new(list.len() * loops.len());
    let mut results = Vec::new();
    for c in &list {
        let mut tick = |what: &str| progress.step(what);
        let r = run_combo(c, &loops, &regression, &mut planner, &opts, &mut tick)?;
        // A combination without a plan runs no episode: count its slots.
        if !r.planned {
            for _ in 1..loops.len() {
                progress.step(&c.name());
            }
        }
        results.push(r);
    }
    if let Some(dir) = &a.out {
        write_scenes(dir, &results)?;
    }
    let out = serde_json::json!({ "goal_deg": GOAL_DEG, "combinations": results });
    super::emit_results(a.out.as_deref(), a.json, &out)?;
    if !a.json {
        print_table(&results);
    }
    let errors: Vec<String> = results
        .iter()
        .filter(|r| r.errored())
        .map(|r| r.combo.name())
        .collect();
    if errors.is_empty() {
        return Ok(0);
    }
    eprintln!(
        "error: {} combination(s) did not run to a result: {}",
        errors.len(),
        errors.join(", ")
    );
    Ok(1)
}
