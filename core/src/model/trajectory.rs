//! A solved horizon, knot by knot.
use super::blocks::{z, NZ};
use crate::model::State;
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
        let col = |i: usize| knots.iter().map(|v| v[i]).collect();
        let pair = |i: usize| knots.iter().map(|v| [v[i], v[i + 1]]).collect();
        Self {
            theta_o: col(z::THETA_O),
            theta_t: col(z::THETA_T),
            theta_g: col(z::THETA_G),
            w_g: pair(z::W_G),
            w_e: pair(z::W_E),
            w_to: pair(z::W_TO),
        }
    }

    pub fn knots(&self) -> usize {
        self.theta_o.len()
    }

    /// Knot k's variables z = (θ_O, θ_T, θ_G, w_G, w_E, w_TO) (blocks' order).
    pub fn knot(&self, k: usize) -> [f64; NZ] {
        let mut v = [0.0; NZ];
        v[z::THETA_O] = self.theta_o[k];
        v[z::THETA_T] = self.theta_t[k];
        v[z::THETA_G] = self.theta_g[k];
        for (at, f) in [
            (z::W_G, self.w_g[k]),
            (z::W_E, self.w_e[k]),
            (z::W_TO, self.w_to[k]),
        ] {
            v[at..at + 2].copy_from_slice(&f);
        }
        v
    }

    /// x_k = (θ_O, θ_T, θ_G).
    pub fn state(&self, k: usize) -> State {
        State::new(self.theta_o[k], self.theta_t[k], self.theta_g[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn knots_read_back_as_they_were_written() {
        let x: Vec<f64> = (0..3 * NZ).map(|i| i as f64).collect();
        let t = Trajectory::from_x(&x);
        assert_eq!(t.knots(), 3);
        assert_eq!(t.state(1), State::new(9.0, 10.0, 11.0));
        assert_eq!(t.w_g[1], [12.0, 13.0]);
        assert_eq!(t.w_e[2], [23.0, 24.0]);
        assert_eq!(t.w_to[0], [7.0, 8.0]);
        for k in 0..3 {
            assert_eq!(&t.knot(k)[..], &x[NZ * k..NZ * (k + 1)]);
        }
    }
}
