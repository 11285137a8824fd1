//! A small Rust client for the Planner service, and the daemon's planner
//! over it ([`GrpcPlanner`]).
pub use super::balance::Replicas;
use crate::daemon::{Planner, Step, Unreachable};
use crate::model::mpc::MpcStep;
use crate::model::{Scenario, State, Trajectory};
use crate::wire::{pb, planner};
use std::time::Duration;
use tonic::transport::Channel;

pub use crate::wire::pb::planner_client::PlannerClient;

/// Connects to `url` (e.g. `http://127.0.0.1:50051`).
pub async fn connect(url: &str) -> Result<PlannerClient<Channel>, tonic::transport::Error> {
    PlannerClient::connect(url.to_owned()).await
}

/// The reference scenario R1 by name.
pub fn r1() -> pb::ScenarioRef {
    pb::ScenarioRef {
        source: Some(pb::scenario_ref::Source::Name("box_stick".into())),
        ..Default::default()
    }
}

/// A plan request for a scenario.
pub fn plan_request(scenario: pb::ScenarioRef) -> pb::PlanRequest {
    pb::PlanRequest {
        scenario: Some(scenario),
        solver: None,
    }
}

/// The MPC request that follows `prev` (a plan or a previous step):
/// state `x_hat`, reference from the plan at `knot`, warm start from
/// `prev_solution` shifted by `shift` knots.
pub fn mpc_request(
    scenario: pb::ScenarioRef,
    x_hat: State,
    plan_theta_o: Vec<f64>,
    knot: u32,
    prev_solution: Option<pb::Solution>,
    shift: u32,
) -> pb::MpcRequest {
    pb::MpcRequest {
        scenario: Some(scenario),
        x_hat: Some(planner::state_msg(x_hat)),
        reference_source: Some(pb::mpc_request::ReferenceSource::Plan(pb::PlanReference {
            plan_theta_o,
            knot,
        })),
        warm_start: prev_solution,
        warm_start_shift: Some(shift),
        solver: None,
        grasp_weight: None,
        scheme: 0,
    }
}

/// The daemon's [`Planner`] as a client of one or more `tactool serve`
/// replicas ([`Replicas`]: round-robin, a step retried on another replica
/// when one is unavailable).
pub struct GrpcPlanner {
    rt: tokio::runtime::Runtime,
    replicas: Replicas,
    /// Bounds each MPC step's iterations (a real-time iteration scheme).
    pub mpc_max_iter: Option<u32>,
    /// How each MPC step is solved (`mpc.scheme`).
    pub mpc_scheme: crate::model::rti::Scheme,
    /// The longest an MPC step's call may take when the caller gives no
    /// budget, and the plan's (`None`: no limit). A frozen server answers
    /// nothing: the daemon sets both (`safety.planner_timeout_ms`,
    /// `safety.plan_timeout_ms`).
    pub step_timeout: Option<Duration>,
    pub plan_timeout: Option<Duration>,
}

impl GrpcPlanner {
    /// `servers`: `host:port` or URLs, comma-separated; a name resolving to
    /// several addresses gives a replica each.
    pub fn connect(servers: &str) -> anyhow::Result<Self> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        let replicas = rt.block_on(Replicas::resolve(servers))?;
        Ok(Self {
            rt,
            replicas,
            mpc_max_iter: None,
            mpc_scheme: Default::default(),
            step_timeout: None,
            plan_timeout: None,
        })
    }

    /// The MPC's `max_iter` and `scheme` and the safety section's timeouts
    /// from the controller's settings.
    pub fn configure(&mut self, control: &crate::daemon::ControllerConfig) {
        use crate::daemon::ControllerConfig as C;
        self.mpc_max_iter = control.mpc.max_iter;
        self.mpc_scheme = control.mpc.scheme;
        self.step_timeout = Some(C::ms(control.safety.planner_timeout_ms));
        self.plan_timeout = Some(C::ms(control.safety.plan_timeout_ms));
    }

    /// The replicas' addresses.
    pub fn replicas(&self) -> Vec<&str> {
        self.replicas.addresses()
    }
}

/// A call's failure as the daemon's watchdog sees it: no answer in time or
/// no replica reached is [`Unreachable`]; a status the server answered with
/// (a refused request, a failed solve) is an answer.
fn unreachable_or_answer(e: tonic::Status) -> anyhow::Error {
    if super::balance::retryable(&e)
        || matches!(
            e.code(),
            tonic::Code::DeadlineExceeded | tonic::Code::Cancelled
        )
    {
        anyhow::Error::new(Unreachable(format!("{}: {}", e.code(), e.message())))
    } else {
        e.into()
    }
}

impl Planner for GrpcPlanner {
    fn plan(&mut self, sc: &Scenario) -> anyhow::Result<(Trajectory, Vec<f64>)> {
        let req = plan_request(planner::spec_ref(sc));
        let r = self
            .rt
            .block_on(self.replicas.call(self.plan_timeout, |_, mut c, left| {
                let mut req = tonic::Request::new(req.clone());
                if let Some(l) = left {
                    req.set_timeout(l);
                }
                async move { c.plan_trajectory(req).await }
            }))?
            .into_inner();
        Ok((
            planner::trajectory(&r.knots),
            r.solution.map(|s| s.x).unwrap_or_default(),
        ))
    }

    fn step(&mut self, step: MpcStep<'_>, budget: Option<Duration>) -> anyhow::Result<Step> {
        let msg = planner::step_request(step, self.mpc_max_iter, self.mpc_scheme);
        let budget = match (budget, self.step_timeout) {
            (Some(b), Some(t)) => Some(b.min(t)),
            (b, t) => b.or(t),
        };
        let r = self
            .rt
            .block_on(self.replicas.call(budget, |_, mut c, left| {
                let mut req = tonic::Request::new(msg.clone());
                if let Some(l) = left {
                    req.set_timeout(l);
                }
                async move { c.solve_mpc_step(req).await }
            }))
            .map_err(unreachable_or_answer)?
            .into_inner();
        Ok(planner::step(r))
    }
}
