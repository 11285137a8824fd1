//! Re-acquiring contact B. When the tool tip seen through the robot is not on
//! the object's vertex (a slip in the grasp moved it), the controller brings
//! it back along the tool's axis from a stand-off, so that the tool's face
//! meets B with its centre rather than with an edge.
use crate::estimator::{EstimatorConfig, Observation};
use crate::model::geometry::{add, rot_c, sub};

/// How far back along the tool's axis the approach starts (m).
const STANDOFF: f64 = 0.01;
/// The longest move per knot towards the stand-off, and along the axis (m).
const TRAVEL: f64 = 0.01;
const ADVANCE: f64 = 0.001;
/// How far past B the last target lies, so that the face presses on it (m).
const PRESS: f64 = 0.001;

#[derive(Debug, Default, Clone, Copy)]
pub struct Approach {
    at_standoff: bool,
}

impl Approach {
    /// The next target for S, from where S is commanded now, the robot's
    /// view of the tool (`now`: encoders and tactile θ_S) and the object's
    /// angle believed last.
    pub fn next(
        &mut self,
        est: &EstimatorConfig,
        theta_o: f64,
        s_cmd: [f64; 2],
        now: &Observation,
    ) -> [f64; 2] {
        let theta_t = now.theta_g + now.theta_s + est.delta;
        let axis = rot_c(theta_t, [0.0, 1.0]);
        let angle = theta_o + est.beta;
        let p_b = add(est.p_a, [est.r_o * angle.cos(), est.r_o * angle.sin()]);
        let touch = sub(p_b, rot_c(theta_t, est.tool_tip));
        let standoff = sub(touch, [STANDOFF * axis[0], STANDOFF * axis[1]]);
        if !self.at_standoff {
            let next = toward(s_cmd, standoff, TRAVEL);
            self.at_standoff = dist(next, standoff) < 5e-4;
            next
        } else {
            toward(
                s_cmd,
                add(touch, [PRESS * axis[0], PRESS * axis[1]]),
                ADVANCE,
            )
        }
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
