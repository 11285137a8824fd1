//! The robot interface over gRPC (`tactool.robot.v1`): the client a
//! daemon uses for a robot in another process ([`RemoteRobot`]), and the
//! mock robot's server ([`serve`]: the simulator as a hardware driver would
//! serve it).
mod client;
mod server;

pub use client::RemoteRobot;
pub use server::{serve, ClockMode};
