//! `tactool health`: the standard gRPC health check of a running server, as
//! a container's HEALTHCHECK or a script asks it (exit status 0: SERVING).
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;
use tonic_health::pb::HealthCheckRequest;

#[derive(Debug, clap::Args)]
pub struct HealthArgs {
    /// The server (host:port or URL).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:50051")]
    pub server: String,
    /// The service asked about ("" for the server as a whole).
    #[arg(long, default_value = "tactool.v1.Planner")]
    pub service: String,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 3.0, value_parser = super::ranges::timeout_s)]
    pub timeout_secs: f64,
}

pub fn run(a: &HealthArgs) -> anyhow::Result<i32> {
    let url = crate::service::url(&a.server);
    let timeout = std::time::Duration::from_secs_f64(a.timeout_secs);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let status = rt.block_on(async {
        let channel = tonic::transport::Endpoint::from_shared(url.clone())?
            .connect_timeout(timeout)
            .timeout(timeout)
            .connect()
            .await?;
        let r = HealthClient::new(channel)
            .check(HealthCheckRequest {
                service: a.service.clone(),
            })
            .await?;
        anyhow::Ok(r.into_inner().status)
    });
    match status {
        Ok(s) => {
            let s = ServingStatus::try_from(s).unwrap_or(ServingStatus::Unknown);
            println!("{}: {}", url, s.as_str_name());
            Ok(if s == ServingStatus::Serving { 0 } else { 1 })
        }
        Err(e) => {
            println!("{url}: unreachable ({e:#})");
            Ok(1)
        }
    }
}
