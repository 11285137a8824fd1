//! The wire: the code generated from `proto/` and the conversions between
//! its messages and the domain types. Nothing outside `wire` and `service`
//! names a generated type.
//!
//! - [`planner`]: `tactool.v1` (the Planner API) ↔ scenarios, trajectories,
//!   warm starts, solve reports; requests are checked here, every error
//!   names the request field.
//! - [`robot`]: `tactool.robot.v1` ↔ the robot interface's readings and
//!   commands.
pub mod planner;
pub mod robot;

/// Code generated from `proto/` (modules mirror the proto packages).
pub mod proto {
    pub mod tactool {
        /// `proto/tactool/v1/planner.proto`: the public API.
        pub mod v1 {
            tonic::include_proto!("tactool.v1");
        }
        /// `proto/tactool/robot/v1/robot.proto`: the robot interface.
        pub mod robot {
            pub mod v1 {
                tonic::include_proto!("tactool.robot.v1");
            }
        }
        /// `proto/tactool/worker/v1/worker.proto`: server ↔ worker (internal).
        pub mod worker {
            pub mod v1 {
                tonic::include_proto!("tactool.worker.v1");
            }
        }
    }
}

pub use proto::tactool::robot::v1 as rpb;
pub use proto::tactool::v1 as pb;
pub use proto::tactool::worker::v1 as wpb;

/// The descriptor set served by reflection.
pub const PLANNER_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("planner_descriptor");
/// The robot protocol's descriptors (the mock robot's reflection).
pub const ROBOT_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("robot_descriptor");
