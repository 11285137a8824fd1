//! `tactool serve` and its hidden `tactool worker`.
use super::ranges::count;
use crate::service::{ranges, serve, worker, ConnLimits, PoolConfig, ServeConfig};
use ipopt_ffi::LinearSolver;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Address to serve gRPC on (port 0: any free port, printed on stdout).
    #[arg(long, default_value = "127.0.0.1:50051")]
    pub listen: SocketAddr,
    /// Worker processes (default: the number of cores).
    #[arg(long, value_parser = super::ranges::workers)]
    pub workers: Option<usize>,
    /// Requests that may wait for a worker; more get RESOURCE_EXHAUSTED.
    #[arg(long, default_value_t = 16, value_parser = queue)]
    pub queue: usize,
    /// Longest a solve may run, in milliseconds.
    #[arg(long, default_value_t = 30_000,
          value_parser = max_solve_ms)]
    pub max_solve_ms: u64,
    /// Serve Prometheus metrics on this address (http://ADDR/metrics).
    #[arg(long, value_name = "ADDR")]
    pub metrics: Option<SocketAddr>,
    /// At shutdown, wait at most this long (s) for running solves.
    #[arg(long, default_value_t = 30, value_parser = grace_secs)]
    pub grace_secs: u64,
    /// Largest request accepted, in bytes.
    #[arg(long, default_value_t = 8 << 20,
          value_parser = max_message_bytes)]
    pub max_message_bytes: usize,
    /// Connections open at once (at most the descriptor limit less 64);
    /// more wait. A connection silent for 5 s after it opens, or for 60 s
    /// after, is closed (HTTP/2 pings every 20 s keep live ones busy).
    #[arg(long, default_value_t = 512,
          value_parser = max_connections)]
    pub max_connections: usize,
    /// The workers' KKT solver when a request does not name one.
    #[arg(long, value_name = "mumps|ldl", default_value_t = LinearSolver::default())]
    pub linear_solver: LinearSolver,
}

#[derive(Debug, clap::Args)]
pub struct WorkerArgs {
    #[arg(long)]
    pub socket: PathBuf,
    #[arg(long)]
    pub id: u32,
    #[arg(long, default_value_t = LinearSolver::default())]
    pub linear_solver: LinearSolver,
}

pub fn run(a: &ServeArgs) -> anyhow::Result<i32> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    let workers = a
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get()));
    let cfg = ServeConfig {
        listen: a.listen,
        metrics: a.metrics,
        pool: PoolConfig {
            workers,
            queue: a.queue,
            max_solve: Duration::from_millis(a.max_solve_ms),
            linear_solver: a.linear_solver,
        },
        grace: Duration::from_secs(a.grace_secs),
        max_message: a.max_message_bytes,
        connections: ConnLimits {
            max: a.max_connections,
            ..ConnLimits::default()
        },
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    rt.block_on(serve(cfg))?;
    Ok(0)
}

pub fn worker(a: &WorkerArgs) -> anyhow::Result<i32> {
    worker::serve_jobs(&a.socket, a.id, a.linear_solver)?;
    Ok(0)
}

// Each flag within its range (`service::ranges`).
fn queue(v: &str) -> Result<usize, String> {
    count(&ranges::QUEUE, "--queue", v)
}
fn max_solve_ms(v: &str) -> Result<u64, String> {
    count(&ranges::MAX_SOLVE_MS, "--max-solve-ms", v)
}
fn grace_secs(v: &str) -> Result<u64, String> {
    count(&ranges::GRACE_S, "--grace-secs", v)
}
fn max_message_bytes(v: &str) -> Result<usize, String> {
    count(&ranges::MAX_MESSAGE_BYTES, "--max-message-bytes", v)
}
fn max_connections(v: &str) -> Result<usize, String> {
    count(&ranges::CONNECTIONS, "--max-connections", v)
}
