//! Who answers the controller: the model in this process, or the Planner
//! service over gRPC (what a robot PC does).
use crate::model::{Outcome, Scenario, Trajectory};
use crate::service::{client, pb};
use ipopt_ffi::{LinearSolver, Multipliers};
use std::time::Duration;

/// What the planner is asked: the plan, and MPC steps.
pub trait Planner {
    /// PlanTrajectory: the trajectory and its primal solution.
    fn plan(&mut self, sc: &Scenario) -> anyhow::Result<(Trajectory, Vec<f64>)>;
    /// SolveMpcStep from x̂ with θ̄_O,1..=N and a warm start (already
    /// shifted), stopped after `budget` if given.
    fn step(
        &mut self,
        sc: &Scenario,
        x_hat: [f64; 3],
        reference: &[f64],
        warm: Warm,
        budget: Option<Duration>,
    ) -> anyhow::Result<Step>;
}

/// A warm start: primal values and, after the first step, the duals.
pub type Warm = Option<(Vec<f64>, Option<Multipliers>)>;

/// One MPC answer.
pub struct Step {
    pub trajectory: Trajectory,
    pub x: Vec<f64>,
    pub multipliers: Multipliers,
    pub solve_ms: f64,
    pub iterations: u32,
    pub solved: bool,
}

/// Solves in this process (the model directly) with this KKT solver.
#[derive(Debug, Clone, Copy, Default)]
pub struct InProcess {
    pub linear_solver: LinearSolver,
}

impl InProcess {
    fn options(&self) -> crate::model::SolveOptions {
        crate::model::SolveOptions {
            linear_solver: self.linear_solver,
            ..Default::default()
        }
    }
}

impl Planner for InProcess {
    fn plan(&mut self, sc: &Scenario) -> anyhow::Result<(Trajectory, Vec<f64>)> {
        let p = crate::model::plan::plan(sc, &self.options())?;
        anyhow::ensure!(
            p.report.outcome == Outcome::Solved,
            "plan: {}",
            p.reason.unwrap_or_default()
        );
        Ok((p.report.trajectory, p.report.x))
    }
    fn step(
        &mut self,
        sc: &Scenario,
        x_hat: [f64; 3],
        reference: &[f64],
        warm: Warm,
        budget: Option<Duration>,
    ) -> anyhow::Result<Step> {
        let r = crate::model::mpc::solve_step(
            &crate::model::mpc::MpcStep {
                scenario: sc,
                x_hat,
                reference,
                warm,
            },
            &crate::model::SolveOptions {
                deadline: budget.map(|b| std::time::Instant::now() + b),
                ..self.options()
            },
        )?;
        Ok(Step {
            solved: r.outcome == Outcome::Solved,
            trajectory: r.trajectory,
            x: r.x,
            multipliers: r.multipliers,
            solve_ms: r.solve_ms,
            iterations: r.iterations,
        })
    }
}

/// Asks a `tactool serve` over gRPC.
pub struct Grpc {
    rt: tokio::runtime::Runtime,
    client: client::PlannerClient<tonic::transport::Channel>,
}

impl Grpc {
    pub fn connect(url: &str) -> anyhow::Result<Self> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        let client = rt.block_on(client::connect(url))?;
        Ok(Self { rt, client })
    }
}

fn trajectory(knots: &[pb::Knot]) -> Trajectory {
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

fn spec_ref(sc: &Scenario) -> pb::ScenarioRef {
    pb::ScenarioRef {
        source: Some(pb::scenario_ref::Source::Spec(
            crate::service::convert::spec_of(sc),
        )),
        ..Default::default()
    }
}

impl Planner for Grpc {
    fn plan(&mut self, sc: &Scenario) -> anyhow::Result<(Trajectory, Vec<f64>)> {
        let r = self
            .rt
            .block_on(
                self.client
                    .plan_trajectory(client::plan_request(spec_ref(sc))),
            )?
            .into_inner();
        Ok((
            trajectory(&r.knots),
            r.solution.map(|s| s.x).unwrap_or_default(),
        ))
    }

    fn step(
        &mut self,
        sc: &Scenario,
        x_hat: [f64; 3],
        reference: &[f64],
        warm: Warm,
        budget: Option<Duration>,
    ) -> anyhow::Result<Step> {
        let warm_start = warm.map(|(x, m)| {
            let m = m.unwrap_or_default();
            pb::Solution {
                horizon: reference.len() as u32,
                x,
                z_l: m.z_l,
                z_u: m.z_u,
                lambda: m.lambda,
            }
        });
        let req = pb::MpcRequest {
            scenario: Some(spec_ref(sc)),
            x_hat: Some(pb::State {
                theta_o: x_hat[0],
                theta_t: x_hat[1],
                theta_g: x_hat[2],
            }),
            reference_source: Some(pb::mpc_request::ReferenceSource::Reference(pb::Reference {
                theta_o: reference.to_vec(),
            })),
            warm_start,
            // The controller shifts its warm start itself.
            warm_start_shift: Some(0),
            solver: None,
        };
        let mut req = tonic::Request::new(req);
        if let Some(b) = budget {
            req.set_timeout(b);
        }
        let r = self
            .rt
            .block_on(self.client.solve_mpc_step(req))?
            .into_inner();
        let s = r.summary.unwrap_or_default();
        let sol = r.solution.unwrap_or_default();
        Ok(Step {
            trajectory: trajectory(&r.knots),
            x: sol.x,
            multipliers: Multipliers {
                z_l: sol.z_l,
                z_u: sol.z_u,
                lambda: sol.lambda,
            },
            solve_ms: s.solve_ms,
            iterations: s.iterations,
            solved: s.status == pb::SolveStatus::Solved as i32,
        })
    }
}
