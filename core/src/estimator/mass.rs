//! The object's mass from the force the robot reports (docs/MODEL.md, X5).
//!
//! With B pressed and A the only table contact (the object turned off its
//! face), the tool's force balance E4, E5 gives the tool's force on the
//! object from the gripper's, F_TO = F_G + G_T, and the object's moment about
//! A, E3, is then linear in m_O:
//!
//! ```text
//!     b = (p_B − p_A) × F_TO  =  m_O g (p_O − p_A)_x  = m_O a
//! ```
//!
//! Each sample gives m_k = b_k / a_k; the estimate is their median over a
//! sliding window (a short push on the object moves a few samples, not the
//! median), its standard error from their spread. Not observable: while the
//! object rests on its face (the table's support is spread under it, and
//! only m_O ≥ b / a holds), and near the balance angle, where a → 0. The
//! centre of mass is taken from the scenario: b / a fixes m_O times the
//! centre's horizontal arm, not the two apart at one angle.
use crate::model::pivots;
use crate::model::transcription::kinematics;
use crate::model::Scenario;

/// The mass estimator's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassConfig {
    /// Samples in the window.
    pub window: usize,
    /// Samples needed before the estimate can be confident.
    pub min_samples: usize,
    /// θ_O above the start from which the object counts as off its face
    /// (rad).
    pub min_turn: f64,
    /// The smallest horizontal arm of the centre of mass about A (m): below
    /// it the sample says little (the balance angle).
    pub min_arm: f64,
    /// Confident when the standard error is at most this share of the
    /// estimate.
    pub max_rel_error: f64,
}

impl Default for MassConfig {
    fn default() -> Self {
        Self {
            window: 20,
            min_samples: 5,
            min_turn: 1f64.to_radians(),
            min_arm: 4e-3,
            max_rel_error: 0.05,
        }
    }
}

/// An estimate of m_O.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassEstimate {
    /// m_O (kg).
    pub kg: f64,
    /// Its standard error (kg).
    pub std_error: f64,
    /// Samples it rests on.
    pub samples: usize,
    pub confident: bool,
}

/// The sliding-window estimator of m_O.
#[derive(Debug, Clone)]
pub struct MassEstimator {
    config: MassConfig,
    samples: std::collections::VecDeque<f64>,
    last: Option<MassEstimate>,
    /// The newest confident estimate.
    held: Option<MassEstimate>,
}

/// One sample's m_k from the object's angle θ_O and the gripper's force on
/// the tool `f_g` (W, N), or `None` where the moment equation says nothing
/// of m_O (the centre of mass over A, or B not pressed). Only p_B and p_O
/// enter, so the tool's and the gripper's angles do not.
pub fn sample(sc: &Scenario, theta_o: f64, f_g: [f64; 2], min_arm: f64) -> Option<f64> {
    let p = kinematics(sc, sc.start.with_theta_o(theta_o));
    let p_a = sc.pivots()[pivots::segment_at(sc.pivots(), theta_o)].p_a;
    let f_to = [f_g[0], f_g[1] - sc.tool.mass * sc.g];
    let r_b = [p.p_b[0] - p_a[0], p.p_b[1] - p_a[1]];
    let b = r_b[0] * f_to[1] - r_b[1] * f_to[0];
    let arm = p.p_o[0] - p_a[0];
    (arm.abs() >= min_arm && b.is_finite()).then(|| b / (sc.g * arm))
}

impl MassEstimator {
    pub fn new(config: MassConfig) -> Self {
        Self {
            config,
            samples: Default::default(),
            last: None,
            held: None,
        }
    }

    /// Takes a step's θ̂_O (when the estimate is valid) and the robot's
    /// wrench; returns the estimate to use (`None` before any sample): the
    /// window's when it is confident, else the newest confident one (later
    /// windows say less near the balance angle, e.g. at R1's goal, where
    /// the arm (p_O − p_A)_x is 7.7 mm), else the window's, not confident.
    pub fn update(
        &mut self,
        sc: &Scenario,
        theta_o: Option<f64>,
        wrench: Option<[f64; 2]>,
    ) -> Option<MassEstimate> {
        let c = self.config;
        let m = match (theta_o, wrench) {
            (Some(o), Some(f)) if o - sc.start.theta_o >= c.min_turn => sample(sc, o, f, c.min_arm),
            _ => None,
        };
        if let Some(m) = m.filter(|m| *m > 0.0) {
            if self.samples.len() == c.window {
                self.samples.pop_front();
            }
            self.samples.push_back(m);
            let e = self.estimate();
            self.last = Some(e);
            if e.confident {
                self.held = Some(e);
            }
        }
        self.held.or(self.last)
    }

    /// The median of the window; its standard error from the median
    /// absolute deviation (1.4826 MAD estimates σ for normal scatter; the
    /// median's error is about 1.25 σ / √n).
    fn estimate(&self) -> MassEstimate {
        let v: Vec<f64> = self.samples.iter().copied().collect();
        let kg = crate::stats::median(&v);
        let dev: Vec<f64> = v.iter().map(|m| (m - kg).abs()).collect();
        let sigma = 1.4826 * crate::stats::median(&dev);
        let std_error = 1.25 * sigma / (v.len() as f64).sqrt();
        MassEstimate {
            kg,
            std_error,
            samples: v.len(),
            confident: v.len() >= self.config.min_samples
                && std_error <= self.config.max_rel_error * kg,
        }
    }
}
