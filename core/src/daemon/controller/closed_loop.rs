//! The tactile closed loop's phases: the approach to B, then tracking.
use super::tracker::Tracker;
use super::{Action, Controller, ControllerKind, MpcLink, MpcStats, RealTimeLog, Setup, Tick};
use crate::daemon::approach::Approach;
use crate::sim::Grip;

/// Where the closed loop is.
#[derive(Debug, Clone, Copy)]
pub enum Phase {
    /// B is not (yet) touched: re-approach along the tool's axis with a firm
    /// grip, the plan's reference held at its start, until the estimate is
    /// valid and the face presses on B ([`Approach::done`]).
    Approaching(Approach),
    /// B was touched at `since` (s): the MPC tracks the plan from then on.
    Tracking { since: f64 },
}

/// The tactile closed loop: estimator → MPC → command.
pub struct ClosedLoop<'p> {
    mpc: MpcLink<'p>,
    phase: Phase,
    tracker: Tracker,
}

impl<'p> ClosedLoop<'p> {
    pub fn new(s: &Setup, mpc: MpcLink<'p>) -> Self {
        Self {
            mpc,
            phase: Phase::Approaching(Approach::default()),
            tracker: Tracker::new(s),
        }
    }
}

impl Controller for ClosedLoop<'_> {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Closed
    }

    fn act(&mut self, s: &Setup, tick: &Tick) -> Action {
        if tick.estimate_valid && matches!(self.phase, Phase::Approaching(a) if a.done()) {
            self.phase = Phase::Tracking { since: tick.t };
        }
        match self.phase {
            // Only the approach grips firmly: the plan and the MPC assume a
            // pivoting grasp.
            Phase::Approaching(ref mut approach) => Action {
                p_g: approach.next(tick.estimator, tick.theta_o, tick.command.0, &tick.obs),
                theta_g: tick.command.1,
                w_g: [0.0; 2],
                grip: Grip::Firm,
                ref_knot: 0,
                contact: false,
                solve_ms: 0.0,
                iterations: 0,
                asked: None,
                rt: RealTimeLog::default(),
            },
            // The closed loop's clock starts when B is touched.
            Phase::Tracking { since } => match &mut self.mpc {
                MpcLink::Blocking(planner) => {
                    let elapsed = tick.t - since;
                    match self.tracker.between(s, elapsed) {
                        Some(a) => a,
                        None => self.tracker.track(s, tick, elapsed, &mut **planner),
                    }
                }
                MpcLink::Async(link) => self.tracker.track_async(s, tick, since, link),
            },
        }
    }

    fn bridge(&self, s: &Setup, tick: &Tick) -> Option<(Action, f64)> {
        match (&self.mpc, &self.phase) {
            (MpcLink::Blocking(_), Phase::Tracking { since }) => {
                self.tracker
                    .bridge(s, tick.t - since, tick.command_until - since)
            }
            _ => None,
        }
    }

    fn mpc_stats(&self) -> MpcStats {
        self.tracker.stats.clone()
    }
}
