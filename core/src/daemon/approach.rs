//! Re-acquiring contact B. When the tool tip seen through the robot is not on
//! the object's vertex (a slip in the grasp moved it), the controller brings
//! it back along the tool's axis from a stand-off, so that the tool's face
//! meets B with its centre rather than with an edge, and hands over to the
//! MPC only once it has pressed the face onto B.
use crate::estimator::{EstimatorConfig, Observation};
use crate::model::geometry::{add, rot_c, sub};

/// How far back along the tool's axis the approach starts (m).
const STANDOFF: f64 = 0.01;
/// The longest move per knot towards the stand-off, and along the axis (m):
/// a loop faster than the knots moves its share of a knot per step. Moved
/// this far at every step of a 50 Hz loop (5 cm/s along the axis), the
/// tool's face met the object 0.3–0.4 s into the episode, 4–5 mm along the
/// face from B, while the slipped tool still swung in the grasp; the
/// estimate, seeded from the tip there, started up to 2.8° off, and in one
/// to four of ten real-time episodes the box never turned (`tactool bench
/// realtime --rate 50 --mpc-scheme rti`; at the knots' pace 2 mm and 1.2 s).
const TRAVEL: f64 = 0.01;
const ADVANCE: f64 = 0.001;
/// How far past B the last target lies, so that the face presses on it (m).
const PRESS: f64 = 0.001;

#[derive(Debug, Default, Clone, Copy)]
pub struct Approach {
    /// [`Approach::next`] was called: B was not touched at the start.
    started: bool,
    at_standoff: bool,
    /// S was last sent to the press target, past B.
    pressed: bool,
}

impl Approach {
    /// The next target for S, from where S is commanded now, the robot's
    /// view of the tool (`now`: encoders and tactile θ_S) and the object's
    /// angle believed last; `share` is the step's share of a knot (at most
    /// 1: a loop at the knot rate or slower moves a knot's way a step).
    pub fn next(
        &mut self,
        est: &EstimatorConfig,
        theta_o: f64,
        s_cmd: [f64; 2],
        now: &Observation,
        share: f64,
    ) -> [f64; 2] {
        let share = share.clamp(0.0, 1.0);
        let theta_t = now.theta_g + now.theta_s + est.delta;
        let axis = rot_c(theta_t, [0.0, 1.0]);
        let angle = theta_o + est.beta;
        let p_b = add(est.p_a, [est.r_o * angle.cos(), est.r_o * angle.sin()]);
        let touch = sub(p_b, rot_c(theta_t, est.tool_tip));
        let standoff = sub(touch, [STANDOFF * axis[0], STANDOFF * axis[1]]);
        self.started = true;
        if !self.at_standoff {
            let next = toward(s_cmd, standoff, TRAVEL * share);
            self.at_standoff = dist(next, standoff) < 5e-4;
            next
        } else {
            let target = add(touch, [PRESS * axis[0], PRESS * axis[1]]);
            // Within a knot's way of the target the step reaches it, as at
            // the knot rate: the target moves as the pressed tool turns in
            // the grasp, and a 50 Hz loop chased it at a fifth of that way
            // for 1.7 s, never handing over, until B was lost (MuJoCo's
            // pads, `bench realtime --plant mujoco --rate 50`, 1 of 6).
            let next = if dist(s_cmd, target) <= ADVANCE {
                target
            } else {
                toward(s_cmd, target, ADVANCE * share)
            };
            self.pressed = dist(next, target) < 1e-9;
            next
        }
    }

    /// Whether the loop may hand over to tracking (once the estimate is
    /// valid): the approach never began (B was touched from the start), or
    /// it has sent S to its press target. The estimator's fit is within its
    /// tolerance a few millimetres short of B (valid 2.5 mm short after a
    /// −10° slip on R1): handing over then let the pivot grip and the MPC's
    /// first step meet B with no force pressing on it, and B slid along the
    /// face past the judge's 5 mm.
    pub fn done(&self) -> bool {
        !self.started || self.pressed
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// `from` moved towards `to` by at most `step`.
fn toward(from: [f64; 2], to: [f64; 2], step: f64) -> [f64; 2] {
    let d = dist(from, to);
    if d <= step {
        return to;
    }
    let s = step / d;
    [
        from[0] + s * (to[0] - from[0]),
        from[1] + s * (to[1] - from[1]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pivot at the origin, B at 10 cm on the x axis (β = 0, θ_O = 0), a
    /// tool whose tip is 10 cm along its y axis, held at θ_T = 90° (δ = 90°,
    /// θ_G = θ_S = 0): the tool's axis is −x, so touching B puts S at
    /// (0.2, 0) and the stand-off 1 cm further out, at (0.21, 0).
    fn config() -> EstimatorConfig {
        EstimatorConfig {
            tool_tip: [0.0, 0.1],
            delta: std::f64::consts::FRAC_PI_2,
            beta: 0.0,
            p_a: [0.0, 0.0],
            r_o: 0.1,
            theta_o0: 0.0,
            prior_weight: 1.0,
            max_residual: 1e-3,
            max_pivot_shift: 1e-2,
            linear_solver: ipopt_ffi::LinearSolver::default(),
        }
    }

    const NOW: Observation = Observation {
        p_s: [0.0, 0.0],
        theta_g: 0.0,
        theta_s: 0.0,
    };

    fn close(a: [f64; 2], b: [f64; 2]) -> bool {
        dist(a, b) < 1e-12
    }

    #[test]
    fn far_from_the_standoff_it_moves_one_centimetre_towards_it() {
        let mut a = Approach::default();
        // From (0.21, 0.05): 5 cm above the stand-off, straight down.
        let p = a.next(&config(), 0.0, [0.21, 0.05], &NOW, 1.0);
        assert!(close(p, [0.21, 0.04]), "{p:?}");
        assert!(!a.at_standoff);
    }

    #[test]
    fn a_loop_five_times_the_knot_rate_moves_a_fifth_of_a_knots_way_a_step() {
        // As above, from 5 cm above the stand-off: 2 mm down, not 1 cm; at
        // the stand-off 0.2 mm along the axis.
        let mut a = Approach::default();
        let p = a.next(&config(), 0.0, [0.21, 0.05], &NOW, 0.2);
        assert!(close(p, [0.21, 0.048]), "{p:?}");
        let mut s = a.next(&config(), 0.0, [0.2101, 0.0], &NOW, 0.2);
        assert!(close(s, [0.21, 0.0]) && a.at_standoff, "{s:?}");
        s = a.next(&config(), 0.0, s, &NOW, 0.2);
        assert!(close(s, [0.2098, 0.0]), "{s:?}");
        // The 10.8 mm left take 49 steps to come within a knot's way (1 mm)
        // of the target, and one more reaches it, as the knot rate's last.
        let mut steps = 0;
        while !a.done() && steps < 100 {
            s = a.next(&config(), 0.0, s, &NOW, 0.2);
            steps += 1;
        }
        assert!((49..=51).contains(&steps), "{steps} steps");
        assert!(close(s, [0.199, 0.0]) && a.done(), "{s:?}");
        // A loop slower than the knots moves no more than a knot's way.
        let mut b = Approach::default();
        let p = b.next(&config(), 0.0, [0.21, 0.05], &NOW, 2.0);
        assert!(close(p, [0.21, 0.04]), "{p:?}");
    }

    #[test]
    fn at_the_standoff_it_advances_a_millimetre_along_the_axis_to_press_on_b() {
        let mut a = Approach::default();
        assert!(a.done(), "not begun: B touched from the start");
        let p = a.next(&config(), 0.0, [0.2104, 0.0], &NOW, 1.0);
        assert!(close(p, [0.21, 0.0]), "{p:?}");
        assert!(a.at_standoff && !a.done());
        // Now towards B and 1 mm past it (S at 0.199), 1 mm per step.
        let p = a.next(&config(), 0.0, p, &NOW, 1.0);
        assert!(close(p, [0.209, 0.0]), "{p:?}");
        // Ten more steps reach 0.199 (11 mm in all): only the last is done.
        let mut s = p;
        for i in 0..10 {
            assert!(!a.done(), "step {i}");
            s = a.next(&config(), 0.0, s, &NOW, 1.0);
        }
        assert!(close(s, [0.199, 0.0]) && a.done(), "{s:?}");
        let s = a.next(&config(), 0.0, s, &NOW, 1.0);
        assert!(close(s, [0.199, 0.0]) && a.done(), "{s:?}");
    }
}
