//! Generates the gRPC code (tonic + prost) and the descriptor set served by
//! reflection from `proto/`.
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    let protos = [
        "../proto/tactool/v1/planner.proto",
        "../proto/tactool/worker/v1/worker.proto",
        "../proto/tactool/robot/v1/robot.proto",
    ];
    for p in protos {
        println!("cargo:rerun-if-changed={p}");
    }
    // One descriptor set per server, so that each one's reflection lists
    // only its own service (the worker protocol is internal, beside the
    // planner's messages it carries).
    tonic_prost_build::configure()
        .file_descriptor_set_path(out.join("planner_descriptor.bin"))
        .compile_protos(&protos[..2], &["../proto"])?;
    tonic_prost_build::configure()
        .file_descriptor_set_path(out.join("robot_descriptor.bin"))
        .compile_protos(&protos[2..], &["../proto"])?;
    Ok(())
}
