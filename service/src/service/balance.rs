//! Client-side balancing over planner replicas. The service is stateless
//! (each MPC step carries its warm start), so any replica can answer any
//! step: calls go round-robin, and one that fails with UNAVAILABLE (the
//! replica is down, or its worker died) is retried on the next replica
//! within the call's budget.
use crate::wire::pb::planner_client::PlannerClient;
use std::future::Future;
use std::time::{Duration, Instant};
use tonic::transport::{Channel, Endpoint};
use tonic::{Code, Status};

/// The replicas a client spreads its calls over.
pub struct Replicas {
    clients: Vec<(String, PlannerClient<Channel>)>,
    next: usize,
}

impl Replicas {
    /// The replicas `spec` names: comma-separated `host:port` (or URLs),
    /// each host resolved to all its addresses (a Kubernetes headless
    /// Service's name gives one per pod). Channels connect lazily, so a
    /// replica that is down at start costs only the calls that try it.
    pub async fn resolve(spec: &str) -> anyhow::Result<Self> {
        let mut urls = Vec::new();
        for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let url = super::url(part);
            let uri: http::Uri = url
                .parse()
                .map_err(|e| anyhow::anyhow!("planner address {part:?}: {e}"))?;
            let host = uri
                .host()
                .ok_or_else(|| anyhow::anyhow!("planner address {part:?}: no host"))?;
            let port = uri.port_u16().unwrap_or(50051);
            let scheme = uri.scheme_str().unwrap_or("http");
            let addrs: Vec<std::net::SocketAddr> =
                tokio::net::lookup_host((host.trim_matches(['[', ']']), port))
                    .await
                    .map_err(|e| anyhow::anyhow!("planner address {part:?}: {e}"))?
                    .collect();
            for a in addrs {
                let u = format!("{scheme}://{a}");
                if !urls.contains(&u) {
                    urls.push(u);
                }
            }
        }
        anyhow::ensure!(!urls.is_empty(), "no planner address in {spec:?}");
        let clients = urls
            .into_iter()
            .map(|u| {
                let ch = Endpoint::from_shared(u.clone())?
                    .tcp_nodelay(true)
                    .connect_timeout(Duration::from_secs(2))
                    .connect_lazy();
                Ok((u, PlannerClient::new(ch)))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(Self { clients, next: 0 })
    }

    /// The replicas' addresses, in round-robin order.
    pub fn addresses(&self) -> Vec<&str> {
        self.clients.iter().map(|(u, _)| u.as_str()).collect()
    }

    /// Runs `call` on the next replica; on UNAVAILABLE, on the one after,
    /// and so on once round, while `budget` lasts. `call` gets the
    /// replica's index, its client and the time left.
    pub async fn call<T, F, Fut>(
        &mut self,
        budget: Option<Duration>,
        mut call: F,
    ) -> Result<T, Status>
    where
        F: FnMut(usize, PlannerClient<Channel>, Option<Duration>) -> Fut,
        Fut: Future<Output = Result<T, Status>>,
    {
        let deadline = budget.map(|b| Instant::now() + b);
        let mut last = Status::unavailable("no planner replica");
        for _ in 0..self.clients.len() {
            let left = match deadline {
                Some(d) => match d.checked_duration_since(Instant::now()) {
                    Some(l) if !l.is_zero() => Some(l),
                    _ => break,
                },
                None => None,
            };
            let i = self.next;
            self.next = (self.next + 1) % self.clients.len();
            let (url, client) = &self.clients[i];
            // Bounded here too, not only by the request's grpc-timeout: a
            // frozen server never answers even the connection's handshake.
            let answer = match left {
                Some(l) => tokio::time::timeout(l, call(i, client.clone(), left))
                    .await
                    .unwrap_or_else(|_| {
                        Err(Status::deadline_exceeded(format!(
                            "no answer from {url} within {l:?}"
                        )))
                    }),
                None => call(i, client.clone(), left).await,
            };
            match answer {
                Err(e) if retryable(&e) => {
                    tracing::warn!(replica = %url, "unavailable: {}", e.message());
                    last = e;
                }
                other => return other,
            }
        }
        Err(last)
    }
}

/// Whether a call failed for want of a replica: UNAVAILABLE, or a broken
/// connection (tonic's UNKNOWN "transport error", which carries the
/// transport's error as its source; a status the server sent has none).
/// A solve is stateless, so asking another replica is always safe.
pub(crate) fn retryable(e: &Status) -> bool {
    e.code() == Code::Unavailable
        || (e.code() == Code::Unknown && std::error::Error::source(e).is_some())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_list_and_names_resolve_to_every_address_once() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        let r = rt
            .block_on(Replicas::resolve(
                "127.0.0.1:7001, http://127.0.0.2:7002,127.0.0.1:7001",
            ))
            .unwrap();
        assert_eq!(
            r.addresses(),
            ["http://127.0.0.1:7001", "http://127.0.0.2:7002"]
        );
        assert!(rt.block_on(Replicas::resolve(" , ")).is_err());
    }

    #[test]
    fn unavailable_replicas_are_skipped_within_the_budget() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            let mut r = Replicas::resolve("127.0.0.1:1,127.0.0.1:2,127.0.0.1:3")
                .await
                .unwrap();
            // The first two fail, the third answers: one call, three tries.
            let mut tries = Vec::new();
            let got = r
                .call(Some(Duration::from_secs(5)), |_, _, _| {
                    tries.push(());
                    let n = tries.len();
                    async move {
                        if n < 3 {
                            Err(Status::unavailable("down"))
                        } else {
                            Ok(n)
                        }
                    }
                })
                .await;
            assert_eq!(got.unwrap(), 3);
            // Another error is the answer: no retry.
            let mut calls = 0;
            let e = r
                .call(None, |i, _, _| {
                    calls += 1;
                    // Round-robin: after replica 2 answered, replica 0.
                    assert_eq!(i, 0);
                    async { Err::<(), _>(Status::invalid_argument("bad")) }
                })
                .await
                .unwrap_err();
            assert_eq!((e.code(), calls), (Code::InvalidArgument, 1));
            // Every replica down: UNAVAILABLE after one round.
            let mut n = 0;
            let e = r
                .call(None, |_, _, _| {
                    n += 1;
                    async { Err::<(), _>(Status::unavailable("down")) }
                })
                .await
                .unwrap_err();
            assert_eq!((e.code(), n), (Code::Unavailable, 3));
            // A server's own UNKNOWN is an answer; a broken connection not.
            assert!(!retryable(&Status::unknown("the server says so")));
            let broken = Status::from_error(Box::new(std::io::Error::other("reset")));
            assert_eq!(broken.code(), Code::Unknown);
            assert!(retryable(&broken));
        });
    }
}
