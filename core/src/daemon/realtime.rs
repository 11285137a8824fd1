//! The MPC off the control loop: on a robot whose clock runs on its own, the
//! loop posts a step to a solver thread and goes on commanding at its rate;
//! each answer comes back stamped with the knot its knot 0 stands for,
//! and the loop applies the newest one at the knot that matches the time.
//!
//! - **Delay compensation**: a step is posted for the knot at which its
//!   answer is expected (now + the measured solve latency), from the state
//!   predicted for then: the estimate plus the motion the newest solution
//!   (or the plan) makes between the two knots; its reference starts there.
//! - **Age**: an answer is applied at `knot_now − its knot` (+ the lead), so
//!   a late one is never applied to the wrong knot; one older than
//!   `safety.max_age_knots` is not applied at all.
//! - **Pace**: at most one step per `mpc.every_knots`
//!   knots (the blocking loop too); a loop faster than the knots commands
//!   the newest answer, interpolated, in between. Re-solving at every step
//!   of a 20 Hz loop fed each solve the estimator's newest swing: after a
//!   slip the push oscillated and lost B (4 and 5 of 10 episodes).
//! - **Misses**: an answer later than the step budget, or failed, is dropped
//!   and counted; after `safety.max_misses` in a row the loop
//!   holds as the blocking loop does at each miss (the gripper where it was
//!   sent, the grasp turned back towards the plan's angle) and says so.
use super::planner::{Planner, Step};
use crate::model::mpc::MpcStep;
use crate::model::{Scenario, State, Trajectory};
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::time::{Duration, Instant};

/// A step posted to the solver thread (owned: it crosses threads).
pub struct Job {
    pub x_hat: State,
    pub reference: Vec<f64>,
    pub warm: Option<crate::model::mpc::WarmStart>,
    /// The knot the step's knot 0 stands for, counted on past the plan's
    /// end (its age is the time since).
    pub knot: usize,
    pub budget: Option<Duration>,
    /// The segment's scenario when the object hands its pivot over (`None`:
    /// the episode's).
    pub segment: Option<Scenario>,
    /// W_S of the step's cost (`mpc.grasp_weight`).
    pub grasp_weight: f64,
    /// Step from the nearest holdable state, not from `x_hat`
    /// ([`from_nearest`](super::planner::from_nearest)).
    pub nearest: bool,
}

/// An answer of the solver thread.
pub struct Answer {
    pub knot: usize,
    /// The object's mass the step was solved on (the force gate opens on
    /// an answer solved on the estimate, `controller::adapt`).
    pub mass: f64,
    pub latency: Duration,
    pub result: anyhow::Result<Step>,
}

/// Solves every job it receives (for scenario `sc`) until the sender is
/// dropped.
pub fn solver_thread(
    planner: &mut dyn Planner,
    sc: &Scenario,
    jobs: Receiver<(Job, Instant)>,
    answers: Sender<Answer>,
) {
    for (job, posted) in jobs {
        let scenario = job.segment.as_ref().unwrap_or(sc);
        let step = MpcStep {
            scenario,
            x_hat: job.x_hat,
            reference: &job.reference,
            warm: job.warm,
            grasp_weight: job.grasp_weight,
        };
        let result = super::planner::mpc_step(planner, step, job.budget, job.nearest);
        let answer = Answer {
            knot: job.knot,
            mass: scenario.object.mass,
            latency: posted.elapsed(),
            result,
        };
        if answers.send(answer).is_err() {
            break;
        }
    }
}

/// The newest answers that arrived, without waiting.
pub fn arrived(answers: &Receiver<Answer>) -> (Vec<Answer>, bool) {
    let mut out = Vec::new();
    loop {
        match answers.try_recv() {
            Ok(a) => out.push(a),
            Err(TryRecvError::Empty) => return (out, false),
            Err(TryRecvError::Disconnected) => return (out, true),
        }
    }
}

/// The state predicted for `knot_then`: the estimate `x_hat` (at
/// `knot_now`) plus the motion `trajectory` makes between the two knots,
/// its knot 0 standing for knot `knot0` (held at its ends).
pub fn predict(
    x_hat: State,
    trajectory: &Trajectory,
    knot0: usize,
    knot_now: usize,
    knot_then: usize,
) -> State {
    let last = trajectory.knots().saturating_sub(1);
    let at = |k: usize| trajectory.state(k.saturating_sub(knot0).min(last));
    let (a, b) = (at(knot_now), at(knot_then));
    x_hat + (b - a)
}

/// Where in an answer whose knot 0 stands for knot `knot0` the loop is
/// at fractional knot `knot_now` (plus `lead` knots): `None` when the
/// answer is older than `max_age` knots.
pub fn index_in(knot0: usize, knot_now: f64, lead: usize, max_age: usize) -> Option<f64> {
    let age = knot_now - knot0 as f64;
    if age > max_age as f64 {
        return None;
    }
    Some(age.max(0.0) + lead as f64)
}

/// The trajectory's state at fractional knot `j` (linear between knots,
/// held at the last).
pub fn interpolate(t: &Trajectory, j: f64) -> (State, [f64; 2]) {
    let last = t.knots().saturating_sub(1);
    let j = j.clamp(0.0, last as f64);
    let (k0, f) = (j.floor() as usize, j.fract());
    let k1 = (k0 + 1).min(last);
    let (a, b) = (t.state(k0), t.state(k1));
    let x = a + (b - a) * f;
    // The force of the interval the state lies in (u_k is constant on it).
    (x, t.w_g[k0])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// θ_O = k (degrees as plain numbers), θ_T = 100 + 2k, θ_G = 50.
    fn line(knots: usize) -> Trajectory {
        let k = |f: fn(f64) -> f64| (0..knots).map(|k| f(k as f64)).collect();
        Trajectory {
            theta_o: k(|k| k),
            theta_t: k(|k| 100.0 + 2.0 * k),
            theta_g: k(|_| 50.0),
            w_g: (0..knots).map(|k| [k as f64, 0.0]).collect(),
            w_e: vec![[0.0; 2]; knots],
            w_to: vec![[0.0; 2]; knots],
        }
    }

    #[test]
    fn the_start_state_is_the_estimate_moved_as_the_solution_moves_over_the_latency() {
        // A solution made for plan knot 30; now at knot 32, the answer is
        // expected at knot 35: 3 knots of its motion (θ_O +3, θ_T +6).
        let x = predict([10.0, 20.0, 30.0].into(), &line(161), 30, 32, 35).to_array();
        assert_eq!(x, [13.0, 26.0, 30.0]);
        // No latency, no change; past the solution's end it holds still.
        assert_eq!(
            predict([1.0, 2.0, 3.0].into(), &line(161), 30, 32, 32).to_array(),
            [1.0, 2.0, 3.0]
        );
        assert_eq!(
            predict([1.0, 2.0, 3.0].into(), &line(11), 0, 10, 14).to_array(),
            [1.0, 2.0, 3.0]
        );
    }

    #[test]
    fn a_late_answer_is_applied_at_its_own_age_not_at_knot_zero() {
        // Made for knot 30, arriving at knot 33.4 with a lead of 4: index 7.4.
        let j = index_in(30, 33.4, 4, 5).expect("not too old");
        assert!((j - 7.4).abs() < 1e-12);
        // An early answer (made for knot 35, now 33) starts at its knot 0.
        assert_eq!(index_in(35, 33.0, 4, 5), Some(4.0));
        // Older than the limit: not applied.
        assert_eq!(index_in(30, 35.5, 4, 5), None);
        assert_eq!(index_in(30, 35.0, 4, 5), Some(9.0));
    }

    #[test]
    fn interpolation_is_linear_between_knots_and_holds_at_the_end() {
        let t = line(11);
        let (x, w) = interpolate(&t, 2.25);
        assert_eq!(x.to_array(), [2.25, 104.5, 50.0]);
        assert_eq!(w, [2.0, 0.0]);
        assert_eq!(interpolate(&t, 99.0).0.to_array(), [10.0, 120.0, 50.0]);
        assert_eq!(interpolate(&t, -1.0).0.to_array(), [0.0, 100.0, 50.0]);
    }
}
