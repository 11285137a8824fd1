//! The tactile closed loop's phases: the approach to B, then tracking.
use super::blocking::Blocking;
use super::tracker::Tracker;
use super::{
    Action, AsyncMpc, Controller, ControllerKind, MpcLink, MpcStats, RealTimeLog, Setup, Tick,
};
use crate::daemon::approach::Approach;
use crate::daemon::planner::Planner;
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

/// The tracking phase's MPC loop: the blocking or the asynchronous, each
/// with its own state, both applying answers by one rule
/// ([`Tracker::take`]).
enum MpcLoop<'p> {
    Blocking(&'p mut dyn Planner, Box<Blocking>),
    Async(Box<AsyncMpc>),
}

impl MpcLoop<'_> {
    /// The tracking phase's action `since` s after B was touched (the
    /// closed loop's clock starts then).
    fn act(&mut self, t: &mut Tracker, s: &Setup, tick: &Tick, since: f64) -> Action {
        match self {
            Self::Blocking(planner, b) => {
                let elapsed = tick.t - since;
                match b.between(s, &t.stats, elapsed) {
                    Some(a) => a,
                    None => b.track(t, s, tick, elapsed, &mut **planner),
                }
            }
            Self::Async(link) => link.track(t, s, tick, since),
        }
    }

    /// The command sent, through the force gate (the blocking loop fades
    /// its next answer in from it; the asynchronous needs nothing).
    fn sent(&mut self, a: Action) {
        if let Self::Blocking(_, b) = self {
            b.sent(a);
        }
    }

    /// [`Controller::bridge`] while tracking (the blocking loop only: the
    /// asynchronous never waits).
    fn bridge(&self, s: &Setup, tick: &Tick, since: f64) -> Option<(Action, f64)> {
        match self {
            Self::Blocking(_, b) => b.bridge(s, tick.t - since, tick.command_until - since),
            Self::Async(_) => None,
        }
    }
}

/// The tactile closed loop: estimator → MPC → command.
pub struct ClosedLoop<'p> {
    mpc: MpcLoop<'p>,
    phase: Phase,
    tracker: Tracker,
}

impl<'p> ClosedLoop<'p> {
    pub fn new(s: &Setup, mpc: MpcLink<'p>) -> Self {
        let mpc = match mpc {
            MpcLink::Blocking(planner) => MpcLoop::Blocking(planner, Box::default()),
            MpcLink::Async(link) => MpcLoop::Async(link),
        };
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
                p_g: approach.next(
                    tick.estimator,
                    tick.theta_o,
                    tick.command.0,
                    &tick.obs,
                    s.per_step(1.0),
                ),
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
            Phase::Tracking { since } => {
                self.tracker.adapt.observe(s, tick);
                let a = self.mpc.act(&mut self.tracker, s, tick, since);
                let a = self.tracker.adapt.gate(s, tick, a);
                self.mpc.sent(a);
                a
            }
        }
    }

    fn bridge(&self, s: &Setup, tick: &Tick) -> Option<(Action, f64)> {
        match self.phase {
            Phase::Tracking { since } => self
                .mpc
                .bridge(s, tick, since)
                .map(|(a, ahead)| (self.tracker.adapt.limit(s, a), ahead)),
            Phase::Approaching(_) => None,
        }
    }

    fn mpc_stats(&self) -> MpcStats {
        self.tracker.stats.clone()
    }
}
