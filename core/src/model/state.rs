//! The state x = (θ_O, θ_T, θ_G): the object's angle about its pivot A, the
//! tool's and the gripper's, all in the world frame (rad). θ_S = θ_T − θ_G
//! is the tool's turn in the grasp, what the pads read.
use super::scenario::Range;
use serde::{Deserialize, Serialize};

/// x = (θ_O, θ_T, θ_G) (rad). Files and messages write it as the array
/// `[θ_O, θ_T, θ_G]`, MODEL.md's order.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(from = "[f64; 3]", into = "[f64; 3]")]
pub struct State {
    pub theta_o: f64,
    pub theta_t: f64,
    pub theta_g: f64,
}

impl State {
    pub const fn new(theta_o: f64, theta_t: f64, theta_g: f64) -> Self {
        Self {
            theta_o,
            theta_t,
            theta_g,
        }
    }

    /// In MODEL.md's order, as the knot vector z holds it.
    pub const fn to_array(self) -> [f64; 3] {
        [self.theta_o, self.theta_t, self.theta_g]
    }

    /// Each angle clamped into its bound (θ_O, θ_T, θ_G alike).
    pub fn clamped(self, bounds: &[Range; 3]) -> Self {
        let x = self.to_array();
        Self::from(std::array::from_fn(|i| {
            x[i].clamp(bounds[i].lo, bounds[i].hi)
        }))
    }

    /// The same state with θ_O replaced.
    pub const fn with_theta_o(self, theta_o: f64) -> Self {
        Self { theta_o, ..self }
    }
}

/// Differences and steps between states, angle by angle (prediction and
/// interpolation along a trajectory).
impl std::ops::Add for State {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(
            self.theta_o + o.theta_o,
            self.theta_t + o.theta_t,
            self.theta_g + o.theta_g,
        )
    }
}

impl std::ops::Sub for State {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(
            self.theta_o - o.theta_o,
            self.theta_t - o.theta_t,
            self.theta_g - o.theta_g,
        )
    }
}

impl std::ops::Mul<f64> for State {
    type Output = Self;
    fn mul(self, f: f64) -> Self {
        Self::new(self.theta_o * f, self.theta_t * f, self.theta_g * f)
    }
}

impl From<[f64; 3]> for State {
    fn from([theta_o, theta_t, theta_g]: [f64; 3]) -> Self {
        Self::new(theta_o, theta_t, theta_g)
    }
}

impl From<State> for [f64; 3] {
    fn from(x: State) -> Self {
        x.to_array()
    }
}
