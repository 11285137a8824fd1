//! A small Rust client for the Planner service (used by the daemon and tests).
use super::pb;
pub use super::pb::planner_client::PlannerClient;
use tonic::transport::Channel;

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
    x_hat: [f64; 3],
    plan_theta_o: Vec<f64>,
    knot: u32,
    prev_solution: Option<pb::Solution>,
    shift: u32,
) -> pb::MpcRequest {
    pb::MpcRequest {
        scenario: Some(scenario),
        x_hat: Some(pb::State {
            theta_o: x_hat[0],
            theta_t: x_hat[1],
            theta_g: x_hat[2],
        }),
        reference_source: Some(pb::mpc_request::ReferenceSource::Plan(pb::PlanReference {
            plan_theta_o,
            knot,
        })),
        warm_start: prev_solution,
        warm_start_shift: Some(shift),
        solver: None,
    }
}
