//! The open loop: the plan replayed.
use super::{Action, Controller, ControllerKind, Setup, Tick};
use crate::model::geometry::{add, sub};
use crate::model::transcription::kinematics;

/// Replays the plan with the pivot grip, commanding the knot
/// `command.lead_knots` ahead (as the closed loop commands its MPC's), from where
/// the gripper starts: the plan's gripper motion is offset by where the
/// encoders put S at t = 0 against the plan's start (a robot replaying a
/// trajectory does not re-localise; after a slip in the grasp this offset
/// is the slipped tool's).
#[derive(Default)]
pub struct OpenLoop {
    anchor: Option<[f64; 2]>,
}

impl Controller for OpenLoop {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Open
    }

    fn act(&mut self, s: &Setup, tick: &Tick) -> Action {
        let knot = s.knot(tick.t);
        let next = (knot + s.lead_knots()).min(s.last());
        let x = s.plan.state(next);
        let anchor = *self
            .anchor
            .get_or_insert_with(|| sub(tick.reading.p_s, kinematics(s.sc, s.plan.state(0)).p_s));
        let w = s.plan.w_g[s.force_knot(knot, next)];
        Action {
            solve_ms: 0.0,
            ..Action::pivot(add(s.gripper_position(x, w), anchor), x.theta_g, w, knot)
        }
    }
}
