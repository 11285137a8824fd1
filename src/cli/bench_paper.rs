//! `tactool bench paper`: the paper's Tables I and II (and harder cells)
//! from seeded, randomized trials on a plant (rapier2d or MuJoCo), the
//! paper's numbers beside ours, and its estimator figure and Fig.
//! mpc_result.
use crate::daemon::{ControllerConfig, ControllerKind, InProcess};
use crate::model::Scenario;
use crate::paper::{cells, figures, report, run_cells, CellResult, Plant, Protocol};
use crate::progress::Progress;
use ipopt_ffi::LinearSolver;
use serde_json::Value;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct PaperBenchArgs {
    /// Trials per cell (the paper ran 5), each with the open and the closed loop.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub trials: u32,
    /// Cells to run, comma-separated: d1:5, d1:10, d1:15 (Table I,
    /// disturbance 1), d2:40, d2:150 (disturbance 2), mass:0.015, mass:0.2,
    /// mass:1.0 (Table II), x:slip20, x:before10, x:every30, x:mu-30,
    /// x:mu+30, x:trapezoid, x:spatula (harder); a prefix (d1, d2, mass, x)
    /// takes its group. Default: all.
    #[arg(long, value_name = "LIST", default_value = "all")]
    pub cells: String,
    /// The unexpected contact's force (N; disturbance 2: the object's left
    /// face at mid-height pressed towards the tool for 0.3 s). The default
    /// is where the contact at knot 40 breaks the open loop's contact B
    /// (README, "The paper's experiments").
    #[arg(long, default_value_t = crate::paper::CONTACT_FORCE, value_name = "N")]
    pub contact_force: f64,
    /// The plant: rapier (the rapier2d simulator, in this process) or
    /// mujoco (robots/mujoco/server.py over the robot interface, a process
    /// per trial; `pip install -r robots/mujoco/requirements.txt`).
    #[arg(long, value_name = "rapier|mujoco", default_value_t = Plant::Rapier)]
    pub plant: Plant,
    /// Trial i is seeded with SEED + i (the same in every cell).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// Also run the figures' episodes and write the estimator figure,
    /// Fig. mpc_result (PNG, SVG, CSV) and results.json into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Also write each trial's step log into `DIR/<cell>/<open|closed>-<trial>`
    /// (`steps.csv` and `episode.json`, with the ground truth, as `sim
    /// --out` writes them; the cell's ':' as '_', e.g. DIR/mass_0.2/closed-1).
    #[arg(long, value_name = "DIR")]
    pub episodes: Option<PathBuf>,
    /// Seconds per knot: R1's 0.1 by default; the paper's robot ran 1 s
    /// knots (160 s trajectories, contacts at 40 s and 150 s). The knots,
    /// the rate limits per knot and the disturbances' knots stay the same.
    #[arg(long, value_name = "S", value_parser = knot_seconds)]
    pub knot_seconds: Option<f64>,
    /// The KKT solver.
    #[arg(long, value_name = "mumps|ldl", default_value_t = LinearSolver::default())]
    pub linear_solver: LinearSolver,
    /// Processes to run the cells in, a cell at a time each (Ipopt solves
    /// one problem at a time per process); the figures run in this one
    /// after. Default: the machine's cores. The results do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub jobs: Option<u32>,
    /// The controller, as `sim`'s (default: the product's; `--preset paper`:
    /// the paper's).
    #[command(flatten)]
    pub control: super::episode::ControllerArgs,
}

pub fn run(a: &PaperBenchArgs) -> anyhow::Result<i32> {
    let selected = cells::select(&a.cells).map_err(super::InvalidArg)?;
    super::arg_ensure!(
        a.contact_force.is_finite() && (0.0..=20.0).contains(&a.contact_force),
        "--contact-force = {}: must be within [0, 20] N",
        a.contact_force
    );
    super::check_out_dir(a.out.as_deref())?;
    super::check_dir("--episodes", a.episodes.as_deref())?;
    let trials = a.trials as usize;
    let r1 = match a.knot_seconds {
        Some(dt) => Scenario::r1()?.with_dt(dt)?,
        None => Scenario::r1()?,
    };
    let control = a.control.resolve()?;
    let protocol = Protocol {
        control,
        ..Protocol::on(a.plant, a.contact_force, a.seed)?
    };
    let mut planner = InProcess::new(a.linear_solver, &control.mpc);
    let figure_episodes = if a.out.is_some() { 3 * trials } else { 0 };
    let mut progress = Progress::new(selected.len() * trials * 2 + figure_episodes);
    let mut tick = |_: usize, _: usize, what: &str| progress.step(what);
    let mut unwritten = None;
    let mut keep = |cell: &cells::Cell, i: usize, c: ControllerKind, e: &_| {
        let Some(root) = &a.episodes else { return };
        let name = format!("{}-{}", c.name(), i + 1);
        let dir = root.join(cell.id().replace(':', "_")).join(name);
        if let Err(err) = super::episode::write_log(&dir, e) {
            unwritten.get_or_insert(err);
        }
    };
    let jobs = a.jobs.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |j| j as usize,
    );
    let results = if jobs > 1 && selected.len() > 1 {
        in_children(&selected, jobs, a, &control, &mut |what| tick(0, 0, what))?
    } else {
        run_cells(
            &selected,
            trials,
            &r1,
            &protocol,
            &mut planner,
            &mut tick,
            &mut keep,
        )
    };
    if let Some(err) = unwritten {
        return Err(err.context("--episodes: cannot write a trial's log"));
    }
    let figures = match &a.out {
        Some(dir) => figures::write(dir, trials, &r1, &protocol, &mut planner, &mut tick)?,
        None => Vec::new(),
    };
    let out = report::output(&results, &figures, trials, &protocol, &r1);
    super::emit_results(a.out.as_deref(), a.json, &out)?;
    if !a.json {
        report::print_tables(&results, trials, &protocol, &r1);
        for f in &figures {
            println!("wrote {}", f.display());
        }
    }
    // 0 when every closed-loop trial succeeded (the paper's claim).
    Ok(if results.iter().all(|r| r.closed == r.trials) {
        0
    } else {
        1
    })
}

/// Runs each cell in a child process (`bench paper --cells ID --jobs 1
/// --json`, the other settings as given, the controller's serialised),
/// `jobs` at a time; its trials' logs go to `--episodes` as in one process.
fn in_children(
    cells: &[cells::Cell],
    jobs: usize,
    a: &PaperBenchArgs,
    control: &ControllerConfig,
    progress: &mut dyn FnMut(&str),
) -> anyhow::Result<Vec<CellResult>> {
    let exe = std::env::current_exe()?;
    let commands = cells
        .iter()
        .map(|c| {
            let mut cmd = std::process::Command::new(&exe);
            cmd.args([
                "bench",
                "paper",
                "--json",
                "--jobs",
                "1",
                "--cells",
                &c.id(),
            ])
            .args(["--trials", &a.trials.to_string()])
            .args(["--seed", &a.seed.to_string()])
            .args(["--contact-force", &a.contact_force.to_string()])
            .args(["--plant", a.plant.name()])
            .args(["--linear-solver", &a.linear_solver.to_string()])
            .args(["--config-toml", &control.to_toml()]);
            if let Some(s) = a.knot_seconds {
                cmd.args(["--knot-seconds", &s.to_string()]);
            }
            if let Some(d) = &a.episodes {
                cmd.arg("--episodes").arg(d);
            }
            cmd
        })
        .collect();
    let answers = crate::children::run(jobs, commands, progress);
    cells
        .iter()
        .zip(answers)
        .map(|(cell, answer)| {
            let id = cell.id();
            let answer = answer.map_err(|e| anyhow::anyhow!("cell {id}: its process: {e}"))?;
            let cell_json = serde_json::from_str::<Value>(&answer.stdout)
                .ok()
                .and_then(|v| v.get(cell.group.json_key())?.get(cell.key).cloned());
            let Some(v) = cell_json else {
                anyhow::bail!(
                    "cell {id}: its process gave no result ({}): {}",
                    answer.status,
                    answer.stderr.join("\n")
                );
            };
            CellResult::from_json(cell.clone(), v).map_err(|e| anyhow::anyhow!("cell {id}: {e}"))
        })
        .collect()
}

/// `--knot-seconds`, within the knot time's range.
fn knot_seconds(v: &str) -> Result<f64, String> {
    super::ranges::within(&crate::model::limits::DT, "--knot-seconds", v)
}
