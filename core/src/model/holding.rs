//! What the model can hold at rest. At fixed angles x = (θ_O, θ_T, θ_G) the
//! statics E1–E6 have one solution (w_G, w_E, w_TO); x holds when those
//! forces are inside the four cones and F_max, and the angles inside their
//! bounds. A step pinned to an x̂ that does not hold (SolveMpcStep's knot 0)
//! is infeasible, and a plan cannot start or end at such an x.
use super::blocks::{KnotStatics, N_CONE, N_EQ};
use super::scenario::Scenario;
use super::transcription::{knot_vector, statics_forces};
use crate::model::State;
use crate::nlp::Block;

/// One of knot 0's inequalities, by MODEL.md's names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Inequality {
    /// Friction at A (table), B (tool tip), C (the pads), and the vertex
    /// cone V at B; either side of the cone.
    ConeA,
    ConeB,
    ConeC,
    ConeV,
    /// |force| ≤ F_max on one of the six force components.
    ForceLimit,
    /// An angle outside its bounds.
    Bound,
    /// E3 and E6 are singular at x: no forces hold it.
    Statics,
}

impl Inequality {
    /// The name the CSV and the docs use.
    pub fn name(self) -> &'static str {
        match self {
            Self::ConeA => "cone A",
            Self::ConeB => "cone B",
            Self::ConeC => "cone C",
            Self::ConeV => "cone V",
            Self::ForceLimit => "F_max",
            Self::Bound => "bounds",
            Self::Statics => "statics",
        }
    }
}

/// How x sits against what the model can hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Holding {
    /// The least slack of the cones and of F_max − |force| at the forces the
    /// statics fix (N); −∞ when the statics are singular.
    pub margin: f64,
    /// The inequality with that slack, or [`Inequality::Bound`] when an angle
    /// is out of bounds (which a step's knot 0 cannot be either).
    pub binding: Inequality,
    /// Every angle within its bounds.
    pub within_bounds: bool,
}

impl Holding {
    /// The model holds x: within bounds, and the margin non-negative up to
    /// rounding (closer to 0 than 1e-9 N holds).
    pub fn holds(&self) -> bool {
        self.within_bounds && self.margin >= -1e-9
    }
}

/// [`Holding`] of the angles `x` on `sc` (for an object with several pivots,
/// the segment's scenario).
pub fn holding(sc: &Scenario, x: State) -> Holding {
    let angles = x.to_array();
    let within_bounds = (0..3).all(|i| (sc.bounds[i].lo..=sc.bounds[i].hi).contains(&angles[i]));
    let (margin, binding) = match statics_forces(sc, x) {
        Some(forces) => least_slack(sc, x, forces),
        None => (f64::NEG_INFINITY, Inequality::Statics),
    };
    Holding {
        margin,
        binding: if within_bounds {
            binding
        } else {
            Inequality::Bound
        },
        within_bounds,
    }
}

/// The least slack of the cones and F_max at `forces`, and its inequality.
fn least_slack(sc: &Scenario, x: State, forces: [[f64; 2]; 3]) -> (f64, Inequality) {
    let z = knot_vector(x, forces);
    let mut out = [0.0; N_EQ + N_CONE];
    KnotStatics::new(sc).eval(&z, &mut out);
    // KnotStatics' cone rows come in pairs: A, B, C, V.
    const CONES: [Inequality; 4] = [
        Inequality::ConeA,
        Inequality::ConeB,
        Inequality::ConeC,
        Inequality::ConeV,
    ];
    let cones = out[N_EQ..]
        .iter()
        .enumerate()
        .map(|(i, &c)| (c, CONES[i / 2]));
    let limits = z[3..]
        .iter()
        .map(|f| (sc.f_max - f.abs(), Inequality::ForceLimit));
    cones
        .chain(limits)
        .fold((f64::INFINITY, Inequality::Statics), |m, c| {
            if c.0 < m.0 {
                c
            } else {
                m
            }
        })
}
