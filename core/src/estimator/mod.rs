//! The tactile estimator of MODEL.md: the object's angle from the tool tip.
//!
//! With sticking contacts at A and B, the tool tip seen through the robot,
//! p̄_B,k = p_S,k + R(θ_G,k + θ_S,k + δ) ^T r_B (encoders + tactile θ_S), must
//! lie on a circle about the pivot: p_B,k = p_A + r_O (cos(θ_O,k + β),
//! sin(θ_O,k + β)). The estimate is the least squares
//! `argmin Σ_k ‖p_B,k - p̄_B,k‖²` over {θ_O,k}, r_O and p_A (plus weak priors
//! on p_A, r_O and θ_O,0, which a short, nearly straight arc cannot fix on
//! its own), solved with Ipopt through the NLP layer. When A or B slips the
//! points leave the circle: the residual grows and the estimate says it is
//! invalid instead of returning a confident wrong angle.
mod mass;
mod sliding;

pub use mass::{sample as mass_sample, MassConfig, MassEstimate, MassEstimator};
pub use sliding::{SlidingEstimator, Update};

use crate::model::geometry::{add, rot_c};
use crate::model::Scenario;
use crate::nlp::{Block, NlpBuilder, Scalar};
use ipopt_ffi::{LinearSolver, Solver, StartingPoint};

/// One sample of the history: what the robot and the pads report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Grasp centre S (gripper position), frame W.
    pub p_s: [f64; 2],
    /// Gripper angle θ_G.
    pub theta_g: f64,
    /// Tool rotation in the grasp θ_S (from the pads; 0 at the start).
    pub theta_s: f64,
}

/// What the estimator knows of the setup.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorConfig {
    /// ^T r_B: the tool's contact point in its frame.
    pub tool_tip: [f64; 2],
    /// δ = θ_T,0 - θ_G,0, the grasp angle at the start.
    pub delta: f64,
    /// β: the angle of ^O r_B.
    pub beta: f64,
    /// Priors: the model's pivot position and |^O r_B|, and θ_O,0.
    pub p_a: [f64; 2],
    pub r_o: f64,
    pub theta_o0: f64,
    /// Weight of the priors relative to the data (per m² or rad²).
    pub prior_weight: f64,
    /// Largest residual of any sample (m) of a valid estimate: a slip shows
    /// first in the newest samples, which an RMS over the history dilutes.
    pub max_residual: f64,
    /// Largest distance (m) of the estimated pivot from the model's.
    pub max_pivot_shift: f64,
    /// The KKT solver of the fit.
    pub linear_solver: LinearSolver,
}

impl EstimatorConfig {
    /// The configuration for a scenario whose grasp starts at `x_s`.
    pub fn for_scenario(sc: &Scenario) -> Self {
        Self {
            tool_tip: sc.tool.tip,
            delta: sc.start.theta_t - sc.start.theta_g,
            beta: sc.r_b_o()[1].atan2(sc.r_b_o()[0]),
            p_a: sc.object.p_a,
            r_o: sc.r_b_o()[0].hypot(sc.r_b_o()[1]),
            theta_o0: sc.start.theta_o,
            prior_weight: 1.0,
            max_residual: 1.5e-3,
            max_pivot_shift: 5e-3,
            linear_solver: LinearSolver::default(),
        }
    }

    /// p̄_B: the tool tip seen through the robot.
    pub fn tip_from_robot(&self, o: &Observation) -> [f64; 2] {
        add(
            o.p_s,
            rot_c(o.theta_g + o.theta_s + self.delta, self.tool_tip),
        )
    }

    /// θ_O that puts B at the tool tip `tip` on the model's pivot circle
    /// (the angle of the tip about p_A, less β), in (−π, π].
    pub fn angle_of_tip(&self, tip: [f64; 2]) -> f64 {
        let a = (tip[1] - self.p_a[1]).atan2(tip[0] - self.p_a[0]) - self.beta;
        (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    }
}

/// The estimate over a history.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// θ_O,k for every sample.
    pub theta_o: Vec<f64>,
    pub r_o: f64,
    pub p_a: [f64; 2],
    /// Root mean square of ‖p_B,k - p̄_B,k‖ (m).
    pub rms: f64,
    /// False when the residual or the pivot shift says a contact slipped.
    pub valid: bool,
    /// Why it is invalid.
    pub reason: Option<String>,
}

impl Estimate {
    /// θ_O at the newest sample.
    pub fn current(&self) -> f64 {
        self.theta_o.last().copied().unwrap_or(f64::NAN)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EstimatorError {
    #[error("the history is empty")]
    Empty,
    #[error("observation {0} is not finite")]
    NotFinite(usize),
    #[error(transparent)]
    Solver(#[from] ipopt_ffi::SolveError),
    #[error("the least squares did not converge ({0})")]
    NotConverged(ipopt_ffi::Status),
}

/// ‖p_A + r_O (cos(θ + β), sin(θ + β)) - p̄_B‖² for one sample.
/// Variables: (θ_O,k, r_O, p_A,x, p_A,y).
#[derive(Debug, Clone, Copy, PartialEq)]
struct TipResidual {
    beta: f64,
    tip: [f64; 2],
}

impl Block<4> for TipResidual {
    fn outputs(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, z: &[D; 4], out: &mut [D]) {
        let (s, c) = (z[0] + self.beta).sin_cos();
        let ex = z[2] + z[1] * c - self.tip[0];
        let ey = z[3] + z[1] * s - self.tip[1];
        out[0] = ex * ex + ey * ey;
    }
    fn same_structure(&self, _: &Self) -> bool {
        true
    }
}

/// The priors: w (‖p_A - p̄_A‖² + (r_O - r̄_O)² + (θ_O,0 - θ̄_O,0)²).
/// Variables: (θ_O,0, r_O, p_A,x, p_A,y).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Prior {
    w: f64,
    p_a: [f64; 2],
    r_o: f64,
    theta_o0: f64,
}

impl Block<4> for Prior {
    fn outputs(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, z: &[D; 4], out: &mut [D]) {
        let d = [
            z[0] - self.theta_o0,
            z[1] - self.r_o,
            z[2] - self.p_a[0],
            z[3] - self.p_a[1],
        ];
        out[0] = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + d[3] * d[3]) * self.w;
    }
}

/// Estimates θ_O over `history` (oldest first).
pub fn estimate(
    cfg: &EstimatorConfig,
    history: &[Observation],
) -> Result<Estimate, EstimatorError> {
    if history.is_empty() {
        return Err(EstimatorError::Empty);
    }
    if let Some(i) = history.iter().position(|o| {
        !(o.p_s[0].is_finite()
            && o.p_s[1].is_finite()
            && o.theta_g.is_finite()
            && o.theta_s.is_finite())
    }) {
        return Err(EstimatorError::NotFinite(i));
    }
    let tips: Vec<[f64; 2]> = history.iter().map(|o| cfg.tip_from_robot(o)).collect();
    let nlp = problem(cfg, &tips);
    // Start: each sample's angle about the model's pivot.
    let mut x: Vec<f64> = tips.iter().map(|&t| cfg.angle_of_tip(t)).collect();
    x.extend([cfg.r_o, cfg.p_a[0], cfg.p_a[1]]);
    let sol = Solver::new()
        .linear_solver(cfg.linear_solver)
        .num_option("tol", 1e-12)
        .int_option("max_iter", 200)
        .solve(&nlp, &StartingPoint::primal(x))?;
    if !sol.status.is_success() {
        return Err(EstimatorError::NotConverged(sol.status));
    }
    Ok(judged(cfg, &tips, sol.x))
}

/// The least squares over the tips seen through the robot: θ_O,0..m-1,
/// then r_O and p_A (bounded), with the prior on the model's values.
fn problem(cfg: &EstimatorConfig, tips: &[[f64; 2]]) -> crate::nlp::Nlp {
    let m = tips.len();
    let (ir, ia) = (m, m + 1);
    let mut lo = vec![-std::f64::consts::PI; m + 3];
    let mut hi = vec![std::f64::consts::PI; m + 3];
    (lo[ir], hi[ir]) = (1e-4, 10.0);
    (lo[ia], hi[ia], lo[ia + 1], hi[ia + 1]) = (-1e3, 1e3, -1e3, 1e3);
    let mut b = NlpBuilder::new(lo, hi);
    b.cost(tips.iter().enumerate().map(|(k, &tip)| {
        (
            TipResidual {
                beta: cfg.beta,
                tip,
            },
            [k, ir, ia, ia + 1],
        )
    }));
    b.cost([(
        Prior {
            w: cfg.prior_weight,
            p_a: cfg.p_a,
            r_o: cfg.r_o,
            theta_o0: cfg.theta_o0,
        },
        [0, ir, ia, ia + 1],
    )]);
    b.build()
}

/// The estimate at the solution `x`, valid unless a residual or the
/// pivot's shift says a contact slipped.
fn judged(cfg: &EstimatorConfig, tips: &[[f64; 2]], x: Vec<f64>) -> Estimate {
    let m = tips.len();
    let (ir, ia) = (m, m + 1);
    let (r_o, p_a) = (x[ir], [x[ia], x[ia + 1]]);
    let residuals: Vec<f64> = tips
        .iter()
        .zip(&x[..m])
        .map(|(t, &th)| {
            let p = add(
                p_a,
                [r_o * (th + cfg.beta).cos(), r_o * (th + cfg.beta).sin()],
            );
            (p[0] - t[0]).hypot(p[1] - t[1])
        })
        .collect();
    let rms = (residuals.iter().map(|r| r * r).sum::<f64>() / m as f64).sqrt();
    let worst = residuals.iter().copied().fold(0.0, f64::max);
    let shift = (p_a[0] - cfg.p_a[0]).hypot(p_a[1] - cfg.p_a[1]);
    let reason = if worst > cfg.max_residual {
        Some(format!(
            "residual {:.2} mm > {:.2} mm: a contact slipped",
            worst * 1e3,
            cfg.max_residual * 1e3
        ))
    } else if shift > cfg.max_pivot_shift {
        Some(format!("pivot moved {:.1} mm: contact A slid", shift * 1e3))
    } else {
        None
    };
    Estimate {
        theta_o: x[..m].to_vec(),
        r_o,
        p_a,
        rms,
        valid: reason.is_none(),
        reason,
    }
}
