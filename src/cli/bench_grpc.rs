//! `tactool bench-grpc` (the benchmark itself: `tactool_lab::grpc_bench`).
use crate::grpc_bench::{self as bench, GrpcBench};

#[derive(Debug, clap::Args)]
pub struct BenchGrpcArgs {
    /// Worker processes of the server started for the benchmark.
    #[arg(long, default_value_t = 2, value_parser = super::ranges::workers)]
    pub workers: usize,
    /// M2 steps per run.
    #[arg(long, default_value_t = 40, value_parser = super::ranges::steps)]
    pub steps: usize,
    /// Runs of M2 (over gRPC and in process, alternating).
    #[arg(long, default_value_t = 3, value_parser = super::ranges::runs)]
    pub runs: usize,
    /// Requests per ghz concurrency level (per client).
    #[arg(long, default_value_t = 20, value_parser = super::ranges::ghz_requests)]
    pub ghz_requests: usize,
}

pub fn run(a: &BenchGrpcArgs) -> anyhow::Result<i32> {
    bench::run(&GrpcBench {
        workers: a.workers,
        steps: a.steps,
        runs: a.runs,
        ghz_requests: a.ghz_requests,
    })
}
