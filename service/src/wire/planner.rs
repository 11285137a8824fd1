//! `tactool.v1` ↔ the model: requests are checked here (every error names
//! the request field) and answers built from solve reports. The worker
//! processes convert each request once ([`plan_input`], [`mpc_input`]),
//! solve, and answer with [`plan_response`], [`mpc_response`].
use super::pb;
use crate::daemon::Step;
use crate::model::blocks::NZ;
use crate::model::limits::{self, Limit};
use crate::model::mpc::{reference_from_plan, MpcStep, WarmStart};
use crate::model::plan;
use crate::model::rti::Scheme;
use crate::model::scenario::{Friction, ObjectSpec, Range, ScenarioSpec, ToolSpec, MAX_HORIZON};
use crate::model::solve::{ModelError, Outcome, Report, SolveOptions};
use crate::model::transcription::{kinematics, Layout};
use crate::model::{Scenario, State, Trajectory};
use ipopt_ffi::{LinearSolver, Multipliers, StartingPoint, StopReason};
use tonic::{Code, Status};

/// Largest polygon accepted (vertices).
pub const MAX_POLYGON: usize = 64;

fn bad(field: &str, what: impl std::fmt::Display) -> Status {
    Status::invalid_argument(format!("{field}: {what}"))
}

fn need<'a, T>(v: &'a Option<T>, field: &str) -> Result<&'a T, Status> {
    v.as_ref().ok_or_else(|| bad(field, "missing"))
}

fn vec2(v: &Option<pb::Vec2>, field: &str) -> Result<[f64; 2], Status> {
    let v = need(v, field)?;
    Ok([v.x, v.y])
}

fn state(v: &Option<pb::State>, field: &str) -> Result<State, Status> {
    let v = need(v, field)?;
    Ok(State::new(v.theta_o, v.theta_t, v.theta_g))
}

fn range(v: &Option<pb::Range>, field: &str) -> Result<Range, Status> {
    let v = need(v, field)?;
    Ok(Range { lo: v.lo, hi: v.hi })
}

/// A scenario error as INVALID_ARGUMENT naming the request field under
/// `prefix` (`scenario` or `scenario.spec`).
fn scenario_error(prefix: &str, e: crate::model::ScenarioError) -> Status {
    match e {
        crate::model::ScenarioError::Invalid {
            field,
            value,
            reason,
        } => bad(&format!("{prefix}.{field}"), format!("{value}: {reason}")),
        other => Status::invalid_argument(format!("{prefix}: {other}")),
    }
}

/// The scenario a request names, with its overrides, validated.
pub fn scenario(r: &Option<pb::ScenarioRef>) -> Result<Scenario, Status> {
    let r = need(r, "scenario")?;
    let invalid = |e| scenario_error("scenario", e);
    let mut sc = match &r.source {
        Some(pb::scenario_ref::Source::Name(n)) => match n.as_str() {
            "box_stick" | "box-stick" | "r1" | "R1" => Scenario::r1().map_err(invalid)?,
            other => {
                return Err(bad(
                    "scenario.name",
                    format!(
                        "{:?} is not shipped (known: box_stick)",
                        limits::echo(other)
                    ),
                ))
            }
        },
        Some(pb::scenario_ref::Source::Spec(s)) => spec(s)?,
        None => return Err(bad("scenario.source", "give a name or a spec")),
    };
    let part = |s: &str| (!s.is_empty()).then_some(s.to_owned());
    sc = sc
        .with_parts(
            part(&r.object).as_deref(),
            part(&r.tool).as_deref(),
            part(&r.surface).as_deref(),
        )
        .map_err(invalid)?;
    // An override's error names the request's own field.
    let named = |field: &'static str| {
        move |e| match e {
            crate::model::ScenarioError::Invalid { value, reason, .. } => {
                bad(field, format!("{value}: {reason}"))
            }
            other => scenario_error("scenario", other),
        }
    };
    if let Some(h) = r.horizon {
        sc = sc
            .with_horizon(h as usize)
            .map_err(named("scenario.horizon"))?;
    }
    if let Some(g) = r.goal {
        sc = sc.with_goal(g).map_err(named("scenario.goal"))?;
    }
    Ok(sc)
}

fn spec(s: &pb::ScenarioSpec) -> Result<Scenario, Status> {
    let o = need(&s.object, "scenario.spec.object")?;
    if o.polygon.len() > MAX_POLYGON {
        return Err(bad(
            "scenario.spec.object.polygon",
            format!("{} vertices: at most {MAX_POLYGON}", o.polygon.len()),
        ));
    }
    // φ_V is checked in radians, before a conversion that could overflow.
    if let Some(p) = o.phi_v {
        in_range(&limits::ANGLE, &[p], "scenario.spec.object.phi_v")?;
    }
    let object = ObjectSpec {
        polygon: o.polygon.iter().map(|v| [v.x, v.y]).collect(),
        pivot: o.pivot as usize,
        contact: o.contact as usize,
        com: vec2(&o.com, "scenario.spec.object.com")?,
        mass: o.mass,
        p_a: o.p_a.as_ref().map_or([0.0; 2], |v| [v.x, v.y]),
        phi_v_deg: o.phi_v.map(f64::to_degrees),
        rho: o.rho,
    };
    let t = need(&s.tool, "scenario.spec.tool")?;
    let tool = ToolSpec {
        tip: vec2(&t.tip, "scenario.spec.tool.tip")?,
        com: vec2(&t.com, "scenario.spec.tool.com")?,
        mass: t.mass,
    };
    let f = need(&s.friction, "scenario.spec.friction")?;
    let task = need(&s.task, "scenario.spec.task")?;
    let b = need(&s.bounds, "scenario.spec.bounds")?;
    let w = need(&s.weights, "scenario.spec.weights")?;
    let spec = ScenarioSpec {
        name: if s.name.is_empty() {
            "request".into()
        } else {
            s.name.clone()
        },
        g: if s.g == 0.0 {
            ScenarioSpec::DEFAULT_G
        } else {
            s.g
        },
        object,
        tool,
        friction: Friction {
            mu_a: f.mu_a,
            mu_b: f.mu_b,
            mu_c: f.mu_c,
        },
        start: state(&task.start, "scenario.spec.task.start")?,
        goal: task.goal,
        horizon: task.horizon as usize,
        rate: state(&task.rate, "scenario.spec.task.rate")?.to_array(),
        dt: if task.dt == 0.0 {
            ScenarioSpec::DEFAULT_DT
        } else {
            task.dt
        },
        bounds: [
            range(&b.theta_o, "scenario.spec.bounds.theta_o")?,
            range(&b.theta_t, "scenario.spec.bounds.theta_t")?,
            range(&b.theta_g, "scenario.spec.bounds.theta_g")?,
        ],
        f_max: b.f_max,
        q: state(&w.q, "scenario.spec.weights.q")?.to_array(),
        r: vec2(&w.r, "scenario.spec.weights.r")?,
    };
    Scenario::try_from(spec).map_err(|e| scenario_error("scenario.spec", e))
}

/// x = (θ_O, θ_T, θ_G) as a message.
pub fn state_msg(x: State) -> pb::State {
    pb::State {
        theta_o: x.theta_o,
        theta_t: x.theta_t,
        theta_g: x.theta_g,
    }
}

/// A scenario as the wire's full specification (for a client that holds
/// its own scenario).
pub fn spec_of(sc: &Scenario) -> pb::ScenarioSpec {
    let v = |a: [f64; 2]| Some(pb::Vec2 { x: a[0], y: a[1] });
    let st = |a: State| Some(state_msg(a));
    let rg = |r: Range| Some(pb::Range { lo: r.lo, hi: r.hi });
    let o = &sc.object;
    pb::ScenarioSpec {
        name: sc.name.clone(),
        g: sc.g,
        object: Some(pb::Object {
            polygon: o
                .polygon
                .iter()
                .map(|p| pb::Vec2 { x: p[0], y: p[1] })
                .collect(),
            pivot: o.pivot as u32,
            contact: o.contact as u32,
            com: v(o.com),
            mass: o.mass,
            p_a: v(o.p_a),
            phi_v: Some(sc.phi_v()),
            rho: Some(sc.rho()),
        }),
        tool: Some(pb::Tool {
            tip: v(sc.tool.tip),
            com: v(sc.tool.com),
            mass: sc.tool.mass,
        }),
        friction: Some(pb::Friction {
            mu_a: sc.friction.mu_a,
            mu_b: sc.friction.mu_b,
            mu_c: sc.friction.mu_c,
        }),
        task: Some(pb::Task {
            start: st(sc.start),
            goal: sc.goal,
            horizon: sc.horizon as u32,
            rate: st(sc.rate.into()),
            dt: sc.dt,
        }),
        bounds: Some(pb::Bounds {
            theta_o: rg(sc.bounds[0]),
            theta_t: rg(sc.bounds[1]),
            theta_g: rg(sc.bounds[2]),
            f_max: sc.f_max,
        }),
        weights: Some(pb::Weights {
            q: st(sc.q.into()),
            r: v(sc.r),
        }),
    }
}

/// `base` with the solver settings a request may set.
fn solver_options(
    s: &Option<pb::SolverOptions>,
    base: SolveOptions,
) -> Result<SolveOptions, Status> {
    let mut o = base;
    if let Some(ls) = requested_linear_solver(s)? {
        o.linear_solver = ls;
    }
    if let Some(s) = s {
        if let Some(t) = s.tol {
            if !(t.is_finite() && t > 0.0 && t < 1.0) {
                return Err(bad("solver.tol", format!("{t}: must be in (0, 1)")));
            }
            o.tol = t;
        }
        if let Some(m) = s.max_iter {
            if !(1..=10_000).contains(&m) {
                return Err(bad("solver.max_iter", format!("{m}: must be in 1..=10000")));
            }
            o.max_iter = Some(m as i32);
        }
    }
    Ok(o)
}

/// The KKT solver a request asks for (`None`: the server's default).
fn requested_linear_solver(s: &Option<pb::SolverOptions>) -> Result<Option<LinearSolver>, Status> {
    let raw = s.as_ref().map_or(0, |s| s.linear_solver);
    match pb::LinearSolver::try_from(raw) {
        Ok(pb::LinearSolver::Unspecified) => Ok(None),
        Ok(pb::LinearSolver::Mumps) => Ok(Some(LinearSolver::Mumps)),
        Ok(pb::LinearSolver::Ldl) => Ok(Some(LinearSolver::Ldl)),
        Err(_) => Err(bad(
            "solver.linear_solver",
            format!("{raw}: not a LinearSolver"),
        )),
    }
}

/// Every value of `v` within `limit` (INVALID_ARGUMENT naming `field[i]`).
fn in_range(limit: &Limit, v: &[f64], field: &str) -> Result<(), Status> {
    limit.check_all(field, v).map_err(out_of_range)
}

/// INVALID_ARGUMENT naming the field a value is out of range in.
fn out_of_range(e: limits::OutOfRange) -> Status {
    bad(&e.field, format!("{}: {}", e.value, e.reason))
}

/// A checked MPC request: everything `model::mpc::solve_step` needs.
pub struct MpcInput {
    pub scenario: Scenario,
    pub x_hat: State,
    pub reference: Vec<f64>,
    pub warm: Option<WarmStart>,
    pub options: SolveOptions,
    pub grasp_weight: f64,
}

impl MpcInput {
    pub fn step(&self) -> MpcStep<'_> {
        MpcStep {
            scenario: &self.scenario,
            x_hat: self.x_hat,
            reference: &self.reference,
            warm: self.warm.clone(),
            grasp_weight: self.grasp_weight,
        }
    }
}

/// Checks an MPC request (the error names the field); `base` as in
/// [`plan_input`].
pub fn mpc_input(r: &pb::MpcRequest, base: SolveOptions) -> Result<MpcInput, Status> {
    let scenario = scenario(&r.scenario)?;
    let x_hat = state(&r.x_hat, "x_hat")?;
    in_range(&limits::ANGLE, &x_hat.to_array(), "x_hat")?;
    let reference = reference(r, scenario.horizon)?;
    let layout = Layout::new(reference.len());
    let warm = match &r.warm_start {
        None => None,
        Some(w) => Some(warm_start(w, layout, r.warm_start_shift)?),
    };
    let grasp_weight = limits::GRASP_WEIGHT
        .check("grasp_weight", r.grasp_weight.unwrap_or(0.0))
        .map_err(out_of_range)?;
    Ok(MpcInput {
        scenario,
        x_hat,
        reference,
        warm,
        options: SolveOptions {
            scheme: scheme(r.scheme)?,
            ..solver_options(&r.solver, base)?
        },
        grasp_weight,
    })
}

/// The request's MPC scheme (unspecified: the full solve).
fn scheme(raw: i32) -> Result<Scheme, Status> {
    match pb::MpcScheme::try_from(raw) {
        Ok(pb::MpcScheme::Unspecified | pb::MpcScheme::Full) => Ok(Scheme::Full),
        Ok(pb::MpcScheme::Rti) => Ok(Scheme::Rti),
        Err(_) => Err(bad("scheme", format!("{raw}: not an MpcScheme"))),
    }
}

/// The request's reference over the horizon: given, held at its last value,
/// or the plan's from a knot (the error names the field).
fn reference(r: &pb::MpcRequest, horizon: usize) -> Result<Vec<f64>, Status> {
    Ok(match &r.reference_source {
        Some(pb::mpc_request::ReferenceSource::Reference(re)) => {
            let n = re.theta_o.len();
            if n == 0 || n > horizon {
                return Err(bad(
                    "reference.theta_o",
                    format!("{n} values: must be 1..={horizon} (the horizon)"),
                ));
            }
            in_range(&limits::ANGLE, &re.theta_o, "reference.theta_o")?;
            // Held at its last value up to the horizon.
            (0..horizon).map(|k| re.theta_o[k.min(n - 1)]).collect()
        }
        Some(pb::mpc_request::ReferenceSource::Plan(p)) => {
            let n = p.plan_theta_o.len();
            if n == 0 || n > MAX_HORIZON + 1 {
                return Err(bad(
                    "plan.plan_theta_o",
                    format!("{n} values: must be 1..={}", MAX_HORIZON + 1),
                ));
            }
            in_range(&limits::ANGLE, &p.plan_theta_o, "plan.plan_theta_o")?;
            if p.knot as usize >= n {
                return Err(bad(
                    "plan.knot",
                    format!("{}: the plan has {n} knots", p.knot),
                ));
            }
            reference_from_plan(&p.plan_theta_o, p.knot as usize, horizon)
        }
        None => return Err(bad("reference_source", "give reference or plan")),
    })
}

/// A warm start from the previous step's solution, checked against this
/// step's layout and shifted by `shift` knots (default 1).
fn warm_start(w: &pb::Solution, layout: Layout, shift: Option<u32>) -> Result<WarmStart, Status> {
    let prev = Layout::new(w.horizon as usize);
    if w.horizon as usize != layout.horizon() {
        return Err(bad(
            "warm_start.horizon",
            format!("{}: this step's horizon is {}", w.horizon, layout.horizon()),
        ));
    }
    if w.x.len() != prev.num_variables() {
        return Err(bad(
            "warm_start.x",
            format!("{} values, expected {}", w.x.len(), prev.num_variables()),
        ));
    }
    in_range(&limits::WARM, &w.x, "warm_start.x")?;
    let shift = shift.unwrap_or(1) as usize;
    if shift > layout.horizon() {
        return Err(bad(
            "warm_start_shift",
            format!("{shift}: at most the horizon {}", layout.horizon()),
        ));
    }
    let has_duals = !(w.z_l.is_empty() && w.z_u.is_empty() && w.lambda.is_empty());
    let mult = if has_duals {
        for (v, n, f) in [
            (&w.z_l, prev.num_variables(), "warm_start.z_l"),
            (&w.z_u, prev.num_variables(), "warm_start.z_u"),
            (&w.lambda, prev.num_constraints(), "warm_start.lambda"),
        ] {
            if v.len() != n {
                return Err(bad(f, format!("{} values, expected {n}", v.len())));
            }
            in_range(&limits::WARM, v, f)?;
        }
        Some(Multipliers {
            z_l: w.z_l.clone(),
            z_u: w.z_u.clone(),
            lambda: w.lambda.clone(),
        })
    } else {
        None
    };
    Ok(WarmStart::shifted(layout, &w.x, mult.as_ref(), shift))
}

/// A checked plan request.
pub struct PlanInput {
    pub scenario: Scenario,
    pub options: SolveOptions,
}

/// Checks a plan request; `base` holds what the server sets (deadline,
/// cancel flag, default linear solver).
pub fn plan_input(r: &pb::PlanRequest, base: SolveOptions) -> Result<PlanInput, Status> {
    Ok(PlanInput {
        scenario: scenario(&r.scenario)?,
        options: solver_options(&r.solver, base)?,
    })
}

/// The knots of a solve; `pivot[k]` is knot k's pivot vertex.
fn knots(sc: &Scenario, rep: &Report, pivot: &[usize]) -> Vec<pb::Knot> {
    let t = &rep.trajectory;
    let v = |a: [f64; 2]| Some(pb::Vec2 { x: a[0], y: a[1] });
    let at = |k: usize| pivot.get(k).copied().unwrap_or(sc.object.pivot);
    let p_a = |vertex: usize| {
        sc.pivots()
            .iter()
            .find(|p| p.vertex == vertex)
            .map_or(sc.object.p_a, |p| p.p_a)
    };
    (0..t.knots())
        .map(|k| pb::Knot {
            pivot: at(k) as u32,
            p_a: v(p_a(at(k))),
            theta_o: t.theta_o[k],
            theta_t: t.theta_t[k],
            theta_g: t.theta_g[k],
            w_g: v(t.w_g[k]),
            w_e: v(t.w_e[k]),
            w_to: v(t.w_to[k]),
            p_s: v(kinematics(sc, t.state(k)).p_s),
        })
        .collect()
}

fn summary(rep: &Report, reason: Option<String>) -> pb::SolveSummary {
    let status = match (rep.outcome, &rep.stop) {
        (Outcome::Solved, _) => pb::SolveStatus::Solved,
        (Outcome::Infeasible, _) => pb::SolveStatus::Infeasible,
        (Outcome::Stopped, Some(StopReason::Deadline)) => pb::SolveStatus::DeadlineExceeded,
        (Outcome::Stopped, _) => pb::SolveStatus::Stopped,
        (Outcome::Failed, _) => pb::SolveStatus::Failed,
        (Outcome::IterationLimit, _) => pb::SolveStatus::IterationLimit,
    };
    // Why the wrapper stopped it says more than the model's reason.
    let reason = match &rep.stop {
        Some(StopReason::Deadline) => Some(format!(
            "stopped at the deadline after {:.0} ms",
            rep.solve_ms
        )),
        Some(StopReason::Cancelled) => Some("cancelled by the client".into()),
        Some(StopReason::Panic(m)) => Some(format!("solver callback panicked: {m}")),
        Some(StopReason::LinearSolver(m)) => Some(m.clone()),
        Some(StopReason::Callback) => Some("stopped".into()),
        None => reason.or_else(|| {
            let why = match rep.outcome {
                Outcome::Solved => return None,
                Outcome::Infeasible => "no trajectory satisfies the constraints from this state",
                Outcome::Failed => "Ipopt ended without a solution",
                Outcome::IterationLimit => "the iteration limit was reached",
                Outcome::Stopped => "stopped",
            };
            Some(why.into())
        }),
    };
    pb::SolveSummary {
        status: status as i32,
        ipopt_status: rep.ipopt_status.name().into(),
        iterations: rep.iterations,
        objective: rep.objective,
        solve_ms: rep.solve_ms,
        reason: reason.unwrap_or_default(),
    }
}

fn solution(rep: &Report) -> pb::Solution {
    pb::Solution {
        horizon: (rep.x.len() / NZ).saturating_sub(1) as u32,
        x: rep.x.clone(),
        z_l: rep.multipliers.z_l.clone(),
        z_u: rep.multipliers.z_u.clone(),
        lambda: rep.multipliers.lambda.clone(),
    }
}

/// A model error as a gRPC status.
pub fn model_error(e: ModelError) -> Status {
    match e {
        ModelError::Scenario(e) => Status::invalid_argument(e.to_string()),
        ModelError::Input(m) => Status::invalid_argument(m),
        ModelError::Solver(e) => Status::internal(format!("solver setup: {e}")),
    }
}

/// The answer to a plan request.
pub fn plan_response(sc: &Scenario, p: &plan::Plan) -> pb::PlanResponse {
    pb::PlanResponse {
        summary: Some(summary(&p.report, p.reason.clone())),
        knots: knots(sc, &p.report, &p.pivot),
        solution: Some(solution(&p.report)),
    }
}

/// The answer to an MPC request: the step's command (x_1 and u_0) and its
/// horizon.
pub fn mpc_response(sc: &Scenario, rep: &Report) -> pb::MpcResponse {
    let t = &rep.trajectory;
    let x1 = t.state(1.min(t.knots() - 1));
    let command = pb::Command {
        p_s: Some({
            let p = kinematics(sc, x1).p_s;
            pb::Vec2 { x: p[0], y: p[1] }
        }),
        theta_g: x1.theta_g,
        w_g: Some(pb::Vec2 {
            x: t.w_g[0][0],
            y: t.w_g[0][1],
        }),
        x_1: Some(state_msg(x1)),
    };
    pb::MpcResponse {
        summary: Some(summary(rep, None)),
        command: Some(command),
        knots: knots(sc, rep, &[]),
        solution: Some(solution(rep)),
        rti: rep.rti.as_ref().map(|r| pb::RtiStats {
            preparation_ms: r.preparation_ms,
            feedback_ms: r.feedback_ms,
            qp_iterations: r.qp_iterations.min(u32::MAX as usize) as u32,
            resolved: r.resolved,
            fallback: r.fallback.clone().unwrap_or_default(),
        }),
    }
}

/// The gRPC status for a finished solve: OK only when solved.
pub fn status_of(s: &pb::SolveSummary) -> Result<(), Status> {
    let msg = format!(
        "{}[Ipopt: {}, {} iterations]",
        if s.reason.is_empty() {
            String::new()
        } else {
            format!("{} ", s.reason)
        },
        s.ipopt_status,
        s.iterations
    );
    match pb::SolveStatus::try_from(s.status) {
        Ok(pb::SolveStatus::Solved | pb::SolveStatus::IterationLimit) => Ok(()),
        Ok(pb::SolveStatus::Infeasible) => Err(Status::failed_precondition(msg)),
        Ok(pb::SolveStatus::DeadlineExceeded) => Err(Status::deadline_exceeded(msg)),
        Ok(pb::SolveStatus::Stopped) => Err(Status::cancelled(msg)),
        _ => Err(Status::new(Code::Aborted, format!("solver failed: {msg}"))),
    }
}

/// A scenario sent whole (for a client that holds its own scenario).
pub fn spec_ref(sc: &Scenario) -> pb::ScenarioRef {
    pb::ScenarioRef {
        source: Some(pb::scenario_ref::Source::Spec(spec_of(sc))),
        ..Default::default()
    }
}

/// Knots 0..=N as a trajectory.
pub fn trajectory(knots: &[pb::Knot]) -> Trajectory {
    let v = |p: &Option<pb::Vec2>| p.as_ref().map_or([0.0; 2], |p| [p.x, p.y]);
    Trajectory {
        theta_o: knots.iter().map(|k| k.theta_o).collect(),
        theta_t: knots.iter().map(|k| k.theta_t).collect(),
        theta_g: knots.iter().map(|k| k.theta_g).collect(),
        w_g: knots.iter().map(|k| v(&k.w_g)).collect(),
        w_e: knots.iter().map(|k| v(&k.w_e)).collect(),
        w_to: knots.iter().map(|k| v(&k.w_to)).collect(),
    }
}

/// A warm start already at this step's knot, as a request's solution.
pub fn warm_solution(horizon: usize, w: WarmStart) -> pb::Solution {
    let StartingPoint { x, multipliers } = w.0;
    let m = multipliers.unwrap_or_default();
    pb::Solution {
        horizon: horizon as u32,
        x,
        z_l: m.z_l,
        z_u: m.z_u,
        lambda: m.lambda,
    }
}

/// The controller's MPC request: x̂, θ̄_O over the horizon, a warm start it
/// has moved to this step itself.
pub fn step_request(step: MpcStep<'_>, max_iter: Option<u32>, scheme: Scheme) -> pb::MpcRequest {
    let MpcStep {
        scenario: sc,
        x_hat,
        reference,
        warm,
        grasp_weight,
    } = step;
    pb::MpcRequest {
        scenario: Some(spec_ref(sc)),
        x_hat: Some(state_msg(x_hat)),
        reference_source: Some(pb::mpc_request::ReferenceSource::Reference(pb::Reference {
            theta_o: reference.to_vec(),
        })),
        warm_start: warm.map(|w| warm_solution(reference.len(), w)),
        // The controller shifts its warm start itself.
        warm_start_shift: Some(0),
        solver: max_iter.map(|m| pb::SolverOptions {
            max_iter: Some(m),
            ..Default::default()
        }),
        grasp_weight: (grasp_weight != 0.0).then_some(grasp_weight),
        scheme: match scheme {
            Scheme::Full => pb::MpcScheme::Unspecified,
            Scheme::Rti => pb::MpcScheme::Rti,
        } as i32,
    }
}

/// An MPC answer as the controller's step.
pub fn step(r: pb::MpcResponse) -> Step {
    let s = r.summary.unwrap_or_default();
    let sol = r.solution.unwrap_or_default();
    Step {
        trajectory: trajectory(&r.knots),
        x: sol.x,
        multipliers: Multipliers {
            z_l: sol.z_l,
            z_u: sol.z_u,
            lambda: sol.lambda,
        },
        solve_ms: s.solve_ms,
        iterations: s.iterations,
        qp_iterations: r
            .rti
            .filter(|r| r.fallback.is_empty())
            .map(|r| r.qp_iterations),
        solved: [pb::SolveStatus::Solved, pb::SolveStatus::IterationLimit]
            .iter()
            .any(|&st| s.status == st as i32),
    }
}
