//! SolveMpcStep and the reference cases M1 and M2 (MODEL.md).
use super::blocks::{KnotCost, NZ};
use super::limits;
use super::scenario::Scenario;
use super::solve::{solve, ModelError, Report, SolveOptions};
use super::trajectory::Trajectory;
use super::transcription::{build, knot_guess, Ends, Layout};
use crate::model::State;
use ipopt_ffi::{Multipliers, StartingPoint};

/// MODEL.md's M1: the step at this knot of the plan ...
pub const M1_KNOT: usize = 20;
/// ... with the tool slipped by this many degrees in the grasp.
pub const M1_SLIP_DEG: f64 = 10.0;

/// Where an MPC step starts: a previous solution (x, and its multipliers
/// when it has them) moved to this step. Knot 0 is replaced by x̂ and its
/// statics forces when the step is solved.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WarmStart(pub StartingPoint);

impl WarmStart {
    /// `x` and, if given, its multipliers moved `by` knots earlier (the last
    /// knot repeated). Sizes as [`Layout::fits`] checks.
    pub fn shifted(
        layout: Layout,
        x: &[f64],
        multipliers: Option<&Multipliers>,
        by: usize,
    ) -> Self {
        Self(match multipliers {
            Some(m) => {
                let (x, m) = layout.shift(x, m, by);
                StartingPoint {
                    x,
                    multipliers: Some(m),
                }
            }
            None => StartingPoint::primal(layout.shift_x(x, by)),
        })
    }

    /// A solution as it is (already at this step's knot).
    pub fn at(x: Vec<f64>, multipliers: Option<Multipliers>) -> Self {
        Self(StartingPoint { x, multipliers })
    }

    pub fn x(&self) -> &[f64] {
        &self.0.x
    }
    pub fn multipliers(&self) -> Option<&Multipliers> {
        self.0.multipliers.as_ref()
    }
}

/// One MPC step's problem: from x̂ track θ̄_{O,k}, k = 1..=N.
pub struct MpcStep<'a> {
    pub scenario: &'a Scenario,
    pub x_hat: State,
    /// θ̄_{O,1..=N} (length N).
    pub reference: &'a [f64],
    /// A previous solution moved to this step.
    pub warm: Option<WarmStart>,
    /// Not MODEL.md's (0: its problem): w of the term
    /// w Σ_{k=1..N} (θ_T,k − θ_G,k − (θ̂_T − θ̂_G))², which holds the grasp
    /// angle the step starts from instead of leaving θ_G free.
    pub grasp_weight: f64,
}

/// The MPC's costs: (θ_{O,k} - θ̄_{O,k})² on knots 1..=N, R on inputs 0..N-1
/// (and the step's grasp term on knots 1..=N).
fn mpc_costs(step: &MpcStep) -> Vec<KnotCost> {
    let (sc, reference, x_hat) = (step.scenario, step.reference, step.x_hat);
    let n = reference.len();
    (0..=n)
        .map(|k| KnotCost {
            q: if k == 0 { [0.0; 3] } else { [1.0, 0.0, 0.0] },
            target: [if k == 0 { 0.0 } else { reference[k - 1] }, 0.0, 0.0],
            r: if k == n { [0.0; 2] } else { sc.r },
            grasp: if k == 0 {
                [0.0; 2]
            } else {
                [step.grasp_weight, x_hat.theta_t - x_hat.theta_g]
            },
        })
        .collect()
}

/// The reference θ̄_{O,k} = plan θ_O at knot t + k, k = 1..=N, held at the
/// plan's last value past its end.
pub fn reference_from_plan(plan_theta_o: &[f64], t: usize, horizon: usize) -> Vec<f64> {
    let last = plan_theta_o.len().saturating_sub(1);
    (1..=horizon)
        .map(|k| plan_theta_o[(t + k).min(last)])
        .collect()
}

/// Solves one MPC step: to convergence, or with `opts.scheme` one real-time
/// iteration ([`super::rti::step`]).
pub fn solve_step(step: &MpcStep, opts: &SolveOptions) -> Result<Report, ModelError> {
    match opts.scheme {
        super::rti::Scheme::Full => solve_full(step, opts),
        super::rti::Scheme::Rti => super::rti::step(step, opts),
    }
}

/// A step's request checks (the same for every scheme).
pub(crate) fn check(step: &MpcStep) -> Result<(), ModelError> {
    if step.reference.is_empty() {
        return Err(ModelError::Input(
            "reference: must have at least one knot".into(),
        ));
    }
    limits::ANGLE.check_all("reference", step.reference)?;
    limits::ANGLE.check_all("x_hat", &step.x_hat.to_array())?;
    limits::GRASP_WEIGHT.check("grasp_weight", step.grasp_weight)?;
    if let Some(WarmStart(w)) = &step.warm {
        limits::WARM.check_all("warm_start.x", &w.x)?;
    }
    Ok(())
}

/// The step's NLP: x_0 = x̂, the tracking costs.
pub(crate) fn step_nlp(step: &MpcStep) -> crate::nlp::Nlp {
    let ends = Ends {
        x0: Some(step.x_hat),
        theta_o_final: None,
    };
    let layout = Layout::new(step.reference.len());
    build(step.scenario, layout, ends, &mpc_costs(step), None)
}

/// Solves one MPC step to convergence (MODEL.md's SolveMpcStep).
pub fn solve_full(step: &MpcStep, opts: &SolveOptions) -> Result<Report, ModelError> {
    let started = std::time::Instant::now();
    check(step)?;
    let sc = step.scenario;
    let n = step.reference.len();
    let layout = Layout::new(n);
    let nlp = step_nlp(step);
    let (mut x, multipliers) = match &step.warm {
        Some(WarmStart(w)) if w.x.len() == layout.num_variables() => {
            (w.x.clone(), w.multipliers.clone())
        }
        Some(WarmStart(w)) => {
            return Err(ModelError::Input(format!(
                "warm start: {} values, expected {} for a horizon of {n}",
                w.x.len(),
                layout.num_variables()
            )))
        }
        None => (
            (0..=n).flat_map(|_| knot_guess(sc, step.x_hat)).collect(),
            None,
        ),
    };
    x[..NZ].copy_from_slice(&knot_guess(sc, step.x_hat));
    let warm = multipliers.is_some();
    solve(started, &nlp, &StartingPoint { x, multipliers }, opts, warm)
}

/// The state nearest `x_hat` (in radians, all three angles alike) that the
/// model can hold at rest: knot 0's statics and cones with x_0 free within
/// the bounds. `None` when there is none (the solve fails).
///
/// Not part of MODEL.md's SolveMpcStep: a controller asks for it when x̂
/// does not hold ([`super::holding`]), because a step is infeasible whenever
/// x̂ is (its knot 0 is pinned to x̂), and an estimate just outside the model's feasible set
/// (R1 with its tool slipped 15° at the start: holding it would take more than
/// F_max at A) then gets no command at all.
pub fn nearest_holdable(
    sc: &Scenario,
    x_hat: State,
    opts: &SolveOptions,
) -> Result<Option<State>, ModelError> {
    let started = std::time::Instant::now();
    limits::ANGLE.check_all("x_hat", &x_hat.to_array())?;
    let ends = Ends {
        x0: None,
        theta_o_final: None,
    };
    let cost = KnotCost {
        q: [1.0; 3],
        target: x_hat.to_array(),
        r: [0.0; 2],
        grasp: [0.0; 2],
    };
    let nlp = build(sc, Layout::new(0), ends, &[cost], None);
    let start = StartingPoint::primal(knot_guess(sc, x_hat.clamped(&sc.bounds)).to_vec());
    let r = solve(started, &nlp, &start, opts, false)?;
    Ok((r.outcome == super::Outcome::Solved).then(|| r.trajectory.state(0)))
}

/// M1 and M2 of MODEL.md on a solved plan.
pub struct MpcCases {
    pub m1: Report,
    pub m2: Vec<Report>,
}

/// Runs M1 (the step at knot `t` with the tool slipped by `slip` radians)
/// and then `steps` receding-horizon steps of M2 on a perfect plant.
pub fn run_cases(
    sc: &Scenario,
    plan: &Trajectory,
    plan_x: &[f64],
    t: usize,
    slip: f64,
    steps: usize,
    opts: &SolveOptions,
) -> Result<MpcCases, ModelError> {
    let n = sc.horizon;
    if t > n {
        return Err(ModelError::Input(format!(
            "knot = {t}: must be within the plan (0..={n})"
        )));
    }
    let layout = Layout::new(n);
    let on_plan = plan.state(t);
    let x_hat = State {
        theta_t: on_plan.theta_t + slip,
        ..on_plan
    };
    let reference = reference_from_plan(&plan.theta_o, t, n);
    let m1 = solve_step(
        &MpcStep {
            scenario: sc,
            x_hat,
            reference: &reference,
            warm: Some(WarmStart::shifted(layout, plan_x, None, t)),
            grasp_weight: 0.0,
        },
        opts,
    )?;
    let mut m2: Vec<Report> = Vec::with_capacity(steps);
    for j in 1..=steps {
        let prev = m2.last().unwrap_or(&m1);
        let x_hat = prev.trajectory.state(1);
        let reference = reference_from_plan(&plan.theta_o, t + j, n);
        let r = solve_step(
            &MpcStep {
                scenario: sc,
                x_hat,
                reference: &reference,
                warm: Some(WarmStart::shifted(
                    layout,
                    &prev.x,
                    Some(&prev.multipliers),
                    1,
                )),
                grasp_weight: 0.0,
            },
            opts,
        )?;
        m2.push(r);
    }
    Ok(MpcCases { m1, m2 })
}
