//! The paper's experiments on a plant (`tactool bench paper`; [`plant`]):
//! Table I (a slip in the grasp, unexpected contacts), Table II (a wrong
//! believed mass), harder cells it did not try, and the estimator figure
//! and Fig. mpc_result. Each cell is a number of seeded, randomized trials
//! ([`trial::Draw`]), each run with the open and the closed loop.
pub mod cells;
pub mod figures;
pub mod library;
pub mod library_report;
pub mod plant;
mod readback;
pub mod report;
pub mod trial;

use crate::daemon::{ControllerKind, EpisodeResult, Planner};
use crate::model::Scenario;
pub use cells::{Cell, Group, Kind, PaperCell};
pub use plant::Plant;
use serde::{Deserialize, Serialize};
pub use trial::{Draw, Protocol, CONTACT_FORCE};

/// A failed trial: which controller, which contact broke, when, and where
/// θ_O ended.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrialFailure {
    pub controller: ControllerKind,
    /// 1-based, as the progress bar counts.
    pub trial: usize,
    pub seed: u64,
    /// "A" or "B" for a broken contact; `None` otherwise (the goal missed,
    /// or the episode could not run: `kind` "error").
    #[serde(deserialize_with = "readback::contact")]
    pub contact: Option<Name>,
    /// A [`CauseKind`](crate::daemon::CauseKind)'s name, "error" or "unknown".
    #[serde(deserialize_with = "readback::kind")]
    pub kind: Name,
    pub t: Option<f64>,
    #[serde(deserialize_with = "readback::nan_for_null")]
    pub final_theta_o_deg: f64,
    pub why: String,
}

/// A failure's `kind` when the episode could not run (its plan failed), and
/// when it failed without a cause.
pub const ERROR: Name = "error";
pub const UNKNOWN: Name = "unknown";

/// A name from a fixed set. (Spelt `&'static str`, the field would make
/// serde's derive borrow it from the input, which a child's answer, read
/// into a `String`, does not outlive.)
pub type Name = &'static str;

/// One cell's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct CellResult {
    #[serde(skip)]
    pub cell: Cell,
    pub open: usize,
    pub closed: usize,
    pub trials: usize,
    pub failures: Vec<TrialFailure>,
    /// The paper's successes out of 5 (open: null for "N/A").
    pub paper: Option<PaperCell>,
    /// Final θ_O of every trial (degrees), open and closed.
    pub final_theta_o_deg: PerLoop,
    /// The object's mass each trial's loop estimated at its end (kg; null:
    /// none, the open loop, a preset that does not estimate it).
    pub mass_estimate_kg: PerLoop,
}

/// One number per trial, of each loop.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct PerLoop {
    #[serde(deserialize_with = "readback::nans_for_nulls")]
    pub open: Vec<f64>,
    #[serde(deserialize_with = "readback::nans_for_nulls")]
    pub closed: Vec<f64>,
}

impl PerLoop {
    /// Loop `c`'s numbers.
    pub fn of(&mut self, c: ControllerKind) -> &mut Vec<f64> {
        match c {
            ControllerKind::Open => &mut self.open,
            ControllerKind::Closed => &mut self.closed,
        }
    }
}

impl CellResult {
    /// Successes of controller `c`.
    pub fn wins(&self, c: ControllerKind) -> usize {
        match c {
            ControllerKind::Open => self.open,
            ControllerKind::Closed => self.closed,
        }
    }
}

/// What happened in one episode, for a cell's tally.
pub struct Outcome {
    pub success: bool,
    pub failure: Option<TrialFailure>,
    pub final_theta_o_deg: f64,
    pub mass_estimate_kg: f64,
    pub episode: Option<EpisodeResult>,
}

/// Runs trial `i` of `cell` with `controller`: an episode that cannot run
/// (its plan fails) is a failure of kind "error", not an abort.
pub fn run_trial(
    cell: &Cell,
    i: usize,
    controller: ControllerKind,
    r1: &Scenario,
    p: &Protocol,
    planner: &mut (dyn Planner + Send),
) -> Outcome {
    let d = Draw::new(p.seed + i as u64);
    let fail = |kind, contact, t, final_deg: f64, why: String| TrialFailure {
        controller,
        trial: i + 1,
        seed: d.seed,
        contact,
        kind,
        t,
        final_theta_o_deg: final_deg,
        why,
    };
    match trial::run(cell, &d, controller, r1, p, planner) {
        Ok(r) => {
            let deg = r.summary.final_theta_o.to_degrees();
            let failure = (!r.summary.success).then(|| {
                let c = r.summary.cause;
                fail(
                    c.map_or(UNKNOWN, |c| c.kind.name()),
                    c.and_then(|c| c.contact),
                    c.and_then(|c| c.t),
                    deg,
                    r.summary.failure.clone().unwrap_or_default(),
                )
            });
            Outcome {
                success: r.summary.success,
                failure,
                final_theta_o_deg: deg,
                mass_estimate_kg: r.summary.mass_estimate_kg,
                episode: Some(r),
            }
        }
        Err(e) => Outcome {
            success: false,
            failure: Some(fail(ERROR, None, None, f64::NAN, format!("{e:#}"))),
            final_theta_o_deg: f64::NAN,
            mass_estimate_kg: f64::NAN,
            episode: None,
        },
    }
}

/// Runs `trials` trials of every cell, open and closed, calling `progress`
/// after each episode with (episodes done, episodes in all, what ran), and
/// `episode` with each episode that ran (its cell, trial from 0, controller).
pub fn run_cells(
    cells: &[Cell],
    trials: usize,
    r1: &Scenario,
    p: &Protocol,
    planner: &mut (dyn Planner + Send),
    progress: &mut dyn FnMut(usize, usize, &str),
    episode: &mut dyn FnMut(&Cell, usize, ControllerKind, &EpisodeResult),
) -> Vec<CellResult> {
    let total = cells.len() * trials * 2;
    let mut done = 0;
    cells
        .iter()
        .map(|cell| {
            let mut r = CellResult {
                cell: cell.clone(),
                open: 0,
                closed: 0,
                trials,
                failures: Vec::new(),
                paper: cell.paper,
                final_theta_o_deg: PerLoop::default(),
                mass_estimate_kg: PerLoop::default(),
            };
            for i in 0..trials {
                for c in [ControllerKind::Open, ControllerKind::Closed] {
                    let o = run_trial(cell, i, c, r1, p, planner);
                    let wins = match c {
                        ControllerKind::Open => &mut r.open,
                        ControllerKind::Closed => &mut r.closed,
                    };
                    *wins += usize::from(o.success);
                    r.final_theta_o_deg.of(c).push(o.final_theta_o_deg);
                    r.mass_estimate_kg.of(c).push(o.mass_estimate_kg);
                    r.failures.extend(o.failure);
                    if let Some(e) = &o.episode {
                        episode(cell, i, c, e);
                    }
                    done += 1;
                    progress(done, total, &format!("{} trial {} {c:?}", cell.id(), i + 1));
                }
            }
            r
        })
        .collect()
}
