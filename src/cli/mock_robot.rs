//! `tactool mock-robot`: the simulated robot served over gRPC
//! (`tactool.robot.v1`), as a hardware driver would serve the real one.
use super::episode::SimRobotArgs;
use super::ScenarioArg;
use crate::service::robot::{serve, ClockMode};
use std::net::SocketAddr;

/// `--clock`: how the mock robot's time runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Clock {
    /// Only when the client calls Advance.
    Lockstep,
    /// With the wall clock, whether or not the client keeps up.
    Realtime,
}

impl From<Clock> for ClockMode {
    fn from(c: Clock) -> Self {
        match c {
            Clock::Lockstep => Self::Lockstep,
            Clock::Realtime => Self::Realtime,
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct MockRobotArgs {
    /// Address to listen on (port 0: any free port; the first line on stdout
    /// says which).
    #[arg(long, default_value = "127.0.0.1:50061")]
    pub listen: SocketAddr,
    /// lockstep: time moves only when the client calls Advance (reproducible
    /// runs, whatever the machine's load); realtime: the physics follows the
    /// wall clock, as hardware does (the closed loop then needs MPC steps
    /// shorter than a knot; see the README).
    #[arg(long, value_enum, default_value_t = Clock::Lockstep)]
    pub clock: Clock,
    /// The scene: the scenario's object, tool and start (one episode per
    /// process; restart it for another).
    #[command(flatten)]
    pub scenario: ScenarioArg,
    #[command(flatten)]
    pub robot: SimRobotArgs,
    /// The object's mass in the plant, when it differs from the scenario's.
    #[arg(long, value_name = "M", value_parser = plant_mass)]
    pub plant_mass_kg: Option<f64>,
}

pub fn run(a: &MockRobotArgs) -> anyhow::Result<i32> {
    let sc = a.scenario.load()?;
    let robot = a.robot.robot(&sc, a.plant_mass_kg)?;
    tokio::runtime::Runtime::new()?.block_on(serve(robot, a.listen, a.clock.into()))?;
    Ok(0)
}

/// `--plant-mass-kg`, within an object's mass range.
fn plant_mass(v: &str) -> Result<f64, String> {
    super::ranges::within(&crate::model::limits::OBJECT_MASS, "--plant-mass-kg", v)
}
