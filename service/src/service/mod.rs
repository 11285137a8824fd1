//! The gRPC service `tactool.v1.Planner` (tonic): a thin handler over the
//! model, solves in worker processes, reflection and health, Prometheus
//! metrics, graceful shutdown.
pub mod balance;
pub mod client;
mod frame;
mod handler;
pub mod incoming;
mod pool;
pub mod robot;
pub mod worker;

pub use incoming::ConnLimits;
pub use pool::{Pool, PoolConfig};

pub use crate::wire::pb;
use crate::wire::{wpb, PLANNER_DESCRIPTOR_SET};

use std::net::SocketAddr;
use std::time::Duration;

/// Sets the Planner's health to SERVING or NOT_SERVING.
async fn report_health(reporter: &tonic_health::server::HealthReporter, serving: bool) {
    type Planner = pb::planner_server::PlannerServer<handler::PlannerService>;
    if serving {
        reporter.set_serving::<Planner>().await;
    } else {
        tracing::error!("no worker is live: health NOT_SERVING");
        reporter.set_not_serving::<Planner>().await;
    }
}

/// A server address as a URL: `host:port` becomes `http://host:port`; a URL
/// is kept (every client of this crate takes either).
pub fn url(addr: &str) -> String {
    if addr.contains("://") {
        addr.to_owned()
    } else {
        format!("http://{addr}")
    }
}

/// How `tactool serve` runs.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    pub listen: SocketAddr,
    pub metrics: Option<SocketAddr>,
    pub pool: PoolConfig,
    /// Longest wait for running solves at shutdown.
    pub grace: Duration,
    /// Largest request accepted (bytes).
    pub max_message: usize,
    /// How many connections may be open, and how long one may stay silent.
    pub connections: ConnLimits,
}

/// The ranges of `tactool serve`'s settings (its flags parse with them).
pub mod ranges {
    use crate::model::limits::Limit;

    const fn setting(fields: &'static str, lo: f64, hi: f64, unit: &'static str) -> Limit {
        Limit::new("server setting", fields, lo, hi, unit)
    }

    pub const WORKERS: Limit = setting("--workers", 1.0, 256.0, "");
    pub const QUEUE: Limit = setting("--queue", 0.0, 100_000.0, "");
    pub const MAX_SOLVE_MS: Limit = setting("--max-solve-ms", 1.0, 3_600_000.0, "ms");
    pub const GRACE_S: Limit = setting("--grace-secs", 0.0, 3600.0, "s");
    pub const MAX_MESSAGE_BYTES: Limit =
        setting("--max-message-bytes", 1024.0, 1_073_741_824.0, "bytes");
    pub const CONNECTIONS: Limit = setting("--max-connections", 1.0, 65_536.0, "");
}

/// Prometheus metrics on `http://ADDR/metrics`, the solve times in buckets
/// from 5 ms to 10 s.
fn install_metrics(addr: std::net::SocketAddr) -> anyhow::Result<()> {
    metrics_exporter_prometheus::PrometheusBuilder::new()
        .with_http_listener(addr)
        .set_buckets_for_metric(
            metrics_exporter_prometheus::Matcher::Full("tactool_solve_seconds".into()),
            &[
                0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
            ],
        )?
        .install()?;
    tracing::info!(%addr, "metrics on http://{addr}/metrics");
    Ok(())
}

/// Serves until SIGTERM or SIGINT, then drains (bounded by `grace`).
pub async fn serve(cfg: ServeConfig) -> anyhow::Result<()> {
    let mut signal = ShutdownSignal::listen()?;
    if let Some(addr) = cfg.metrics {
        install_metrics(addr)?;
    }
    let pool = Pool::start(cfg.pool.clone()).await?;
    let (health_reporter, health) = tonic_health::server::health_reporter();
    // Health follows the pool: NOT_SERVING while no worker is live. The
    // first status is set before the server listens, so that a health
    // check right after start-up finds the service.
    let mut serving = pool.serving();
    report_health(&health_reporter, *serving.borrow_and_update()).await;
    let reporter = health_reporter.clone();
    let follow = tokio::spawn(async move {
        while serving.changed().await.is_ok() {
            let now = *serving.borrow_and_update();
            report_health(&reporter, now).await;
        }
    });
    let reflection = || {
        tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(PLANNER_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_reflection::pb::v1::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(
                tonic_reflection::pb::v1alpha::FILE_DESCRIPTOR_SET,
            )
    };
    let reflection_v1 = reflection().build_v1()?;
    let reflection_v1alpha = reflection().build_v1alpha()?;
    let planner =
        pb::planner_server::PlannerServer::new(handler::PlannerService::new(pool.clone()))
            .max_decoding_message_size(cfg.max_message);

    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let listener = tokio::net::TcpListener::bind(cfg.listen).await?;
    let local = listener.local_addr()?;
    let limits = cfg.connections.within_fd_limit();
    let incoming = incoming::bounded(listener, limits);
    tracing::info!(%local, workers = cfg.pool.workers, queue = cfg.pool.queue, connections = limits.max, "serving tactool.v1.Planner");
    // Machine-readable for scripts and tests that ask for port 0.
    println!("listening on {local}");
    let server = incoming::server()
        .layer(tower::util::MapResponseLayer::new(
            oversized_is_resource_exhausted,
        ))
        .add_service(health)
        .add_service(reflection_v1)
        .add_service(reflection_v1alpha)
        .add_service(planner)
        .serve_with_incoming_shutdown(incoming, async {
            let _ = stop_rx.await;
        });
    let mut server = tokio::spawn(server);
    tokio::select! {
        r = &mut server => { r??; return Ok(()); }
        s = signal.recv() => { tracing::info!("{s}: draining"); }
    }
    follow.abort();
    health_reporter
        .set_not_serving::<pb::planner_server::PlannerServer<handler::PlannerService>>()
        .await;
    let _ = stop_tx.send(());
    match tokio::time::timeout(cfg.grace, server).await {
        Ok(r) => r??,
        Err(_) => tracing::warn!(
            "shutdown grace of {:?} over; exiting with solves running",
            cfg.grace
        ),
    }
    tracing::info!("stopped");
    Ok(())
}

/// tonic refuses a request over `--max-message-bytes` with OUT_OF_RANGE;
/// gRPC's convention for a message too large is RESOURCE_EXHAUSTED.
fn oversized_is_resource_exhausted(
    mut r: http::Response<tonic::body::Body>,
) -> http::Response<tonic::body::Body> {
    let h = r.headers_mut();
    let out_of_range = h.get("grpc-status").is_some_and(|v| v == "11");
    // grpc-message is percent-encoded.
    let too_large = h
        .get("grpc-message")
        .and_then(|v| v.to_str().ok())
        .is_some_and(|m| m.replace("%20", " ").contains("message length too large"));
    if out_of_range && too_large {
        h.insert("grpc-status", http::HeaderValue::from_static("8"));
    }
    r
}

/// SIGTERM, SIGINT and SIGHUP, caught from when this is made: a server
/// makes it first, since one that announced its address before listening
/// for them was killed outright (no drain) by a SIGTERM sent right after
/// start-up. SIGHUP (a closed terminal, a supervisor's reload) drains like
/// SIGTERM: the server has nothing to reload, and left to its default it
/// died with its socket directory behind.
pub(crate) struct ShutdownSignal {
    term: tokio::signal::unix::Signal,
    int: tokio::signal::unix::Signal,
    hup: tokio::signal::unix::Signal,
}

impl ShutdownSignal {
    pub(crate) fn listen() -> std::io::Result<Self> {
        use tokio::signal::unix::{signal, SignalKind};
        Ok(Self {
            term: signal(SignalKind::terminate())?,
            int: signal(SignalKind::interrupt())?,
            hup: signal(SignalKind::hangup())?,
        })
    }

    /// Waits for the first of them; its name.
    pub(crate) async fn recv(&mut self) -> &'static str {
        tokio::select! {
            _ = self.term.recv() => "SIGTERM",
            _ = self.int.recv() => "SIGINT",
            _ = self.hup.recv() => "SIGHUP",
        }
    }
}
