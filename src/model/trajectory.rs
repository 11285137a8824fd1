//! A solved horizon, knot by knot.
use super::blocks::NZ;
use serde::Serialize;

/// Angles (radians) and forces (newtons, frames of MODEL.md) at knots 0..=N.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trajectory {
    pub theta_o: Vec<f64>,
    pub theta_t: Vec<f64>,
    pub theta_g: Vec<f64>,
    /// Gripper force on the tool, frame G.
    pub w_g: Vec<[f64; 2]>,
    /// Table force on the object at A, frame W.
    pub w_e: Vec<[f64; 2]>,
    /// Tool force on the object at B, frame T.
    pub w_to: Vec<[f64; 2]>,
}

impl Trajectory {
    /// Reads the knots out of an NLP solution vector.
    pub fn from_x(x: &[f64]) -> Self {
        let knots: Vec<&[f64]> = x.chunks_exact(NZ).collect();
        let col = |i: usize| knots.iter().map(|z| z[i]).collect();
        let pair = |i: usize| knots.iter().map(|z| [z[i], z[i + 1]]).collect();
        Self {
            theta_o: col(0),
            theta_t: col(1),
            theta_g: col(2),
            w_g: pair(3),
            w_e: pair(5),
            w_to: pair(7),
        }
    }

    pub fn knots(&self) -> usize {
        self.theta_o.len()
    }

    /// Knot k's variables z = (θ_O, θ_T, θ_G, w_G, w_E, w_TO) (blocks' order).
    pub fn knot(&self, k: usize) -> [f64; NZ] {
        let (g, e, t) = (self.w_g[k], self.w_e[k], self.w_to[k]);
        [
            self.theta_o[k],
            self.theta_t[k],
            self.theta_g[k],
            g[0],
            g[1],
            e[0],
            e[1],
            t[0],
            t[1],
        ]
    }

    /// x_k = (θ_O, θ_T, θ_G).
    pub fn state(&self, k: usize) -> [f64; 3] {
        [self.theta_o[k], self.theta_t[k], self.theta_g[k]]
    }
}
