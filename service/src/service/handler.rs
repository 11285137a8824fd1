//! The Planner handler: queue the request (a worker checks and solves it),
//! map the answer to a gRPC status, log one line, count it.
use super::Pool;
use crate::model::SolveOptions;
use crate::wire::pb::{self, planner_server};
use crate::wire::{planner, wpb};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tonic::{Request, Response, Status};

/// Implements the generated `Planner` service.
pub struct PlannerService {
    pool: Arc<Pool>,
}

impl PlannerService {
    pub fn new(pool: Arc<Pool>) -> Self {
        Self { pool }
    }
}

/// The client's deadline from the `grpc-timeout` header (`<n><unit>`).
fn grpc_timeout<T>(req: &Request<T>) -> Option<Duration> {
    let v = req.metadata().get("grpc-timeout")?.to_str().ok()?;
    let (num, unit) = v.split_at(v.len().checked_sub(1)?);
    let n: u64 = num.parse().ok()?;
    Some(match unit {
        "H" => Duration::from_secs(n * 3600),
        "M" => Duration::from_secs(n * 60),
        "S" => Duration::from_secs(n),
        "m" => Duration::from_millis(n),
        "u" => Duration::from_micros(n),
        "n" => Duration::from_nanos(n),
        _ => return None,
    })
}

/// When to answer a request with deadline `d`: before the client's own timer
/// (tonic's says CANCELLED), so that it sees our DEADLINE_EXCEEDED. The solve
/// is told to stop earlier still (0.8 d), at its next Ipopt iteration.
fn answer_by(d: Duration) -> Duration {
    d.saturating_sub((d / 10).max(Duration::from_millis(5)))
}

/// What one request's log line and metrics say.
struct Logged {
    code: tonic::Code,
    iterations: u32,
    solve_ms: f64,
}

fn record(method: &'static str, started: Instant, o: &Logged, message: &str) {
    let code = format!("{:?}", o.code);
    metrics::counter!("tactool_requests_total", "method" => method, "code" => code.clone())
        .increment(1);
    if o.solve_ms > 0.0 {
        metrics::histogram!("tactool_solve_seconds", "method" => method).record(o.solve_ms / 1e3);
        metrics::histogram!("tactool_iterations", "method" => method)
            .record(f64::from(o.iterations));
    }
    tracing::info!(
        method,
        code,
        iterations = o.iterations,
        solve_ms = format_args!("{:.1}", o.solve_ms),
        total_ms = format_args!("{:.1}", started.elapsed().as_secs_f64() * 1e3),
        // A status may echo what the client sent: one log line, whatever
        // it holds.
        "{}",
        crate::model::limits::printable(message)
    );
}

/// One call, logged and counted exactly once: by [`Call::finish`], or, when
/// tonic dropped the handler before that (the client cancelled, or its
/// deadline passed), on drop.
struct Call {
    method: &'static str,
    started: Instant,
    /// The client's deadline (grpc-timeout).
    deadline: Option<Duration>,
    done: bool,
}

impl Call {
    fn begin<T>(method: &'static str, req: &Request<T>) -> Self {
        Self {
            method,
            started: Instant::now(),
            deadline: grpc_timeout(req),
            done: false,
        }
    }

    /// Maps a finished solve to OK or the status its summary calls for,
    /// logs and counts it.
    fn finish<T>(
        mut self,
        result: Result<T, Status>,
        summary: impl Fn(&T) -> Option<&pb::SolveSummary>,
    ) -> Result<Response<T>, Status> {
        self.done = true;
        let (result, iterations, solve_ms) = match result {
            Ok(v) => {
                let (it, ms, st) = match summary(&v) {
                    Some(s) => (s.iterations, s.solve_ms, planner::status_of(s)),
                    None => (0, 0.0, Err(Status::internal("the worker sent no summary"))),
                };
                (st.map(|()| v), it, ms)
            }
            Err(e) => (Err(e), 0, 0.0),
        };
        let code = result
            .as_ref()
            .map_or_else(|e| e.code(), |_| tonic::Code::Ok);
        let message = result
            .as_ref()
            .err()
            .map(|e| e.message().to_owned())
            .unwrap_or_default();
        let o = Logged {
            code,
            iterations,
            solve_ms,
        };
        record(self.method, self.started, &o, &message);
        result.map(Response::new)
    }
}

impl Drop for Call {
    fn drop(&mut self) {
        if self.done {
            return;
        }
        let past = self.deadline.is_some_and(|d| self.started.elapsed() >= d);
        let (code, message) = if past {
            (
                tonic::Code::DeadlineExceeded,
                "the client's deadline passed",
            )
        } else {
            (tonic::Code::Cancelled, "cancelled by the client")
        };
        let o = Logged {
            code,
            iterations: 0,
            solve_ms: 0.0,
        };
        record(self.method, self.started, &o, message);
    }
}

impl PlannerService {
    /// Queues `job` with a budget from the client's deadline and the server
    /// maximum; returns the worker's answer.
    async fn run(
        &self,
        job: wpb::job::Request,
        deadline: Option<Duration>,
    ) -> Result<wpb::reply::Result, Status> {
        let budget = deadline.map_or(Duration::MAX, |d| {
            d.mul_f64(0.8).saturating_sub(Duration::from_millis(5))
        });
        let work = self.pool.submit(job, budget);
        let reply = match deadline {
            Some(d) => match tokio::time::timeout(answer_by(d), work).await {
                Ok(r) => r?,
                Err(_) => {
                    return Err(Status::deadline_exceeded(format!(
                        "no answer within the deadline of {d:?}"
                    )))
                }
            },
            None => work.await?,
        };
        match reply.result {
            Some(wpb::reply::Result::Error(e)) => {
                Err(Status::new(tonic::Code::from_i32(e.code), e.message))
            }
            Some(r) => Ok(r),
            None => Err(Status::internal("the worker sent an empty reply")),
        }
    }
}

#[tonic::async_trait]
impl planner_server::Planner for PlannerService {
    async fn plan_trajectory(
        &self,
        req: Request<pb::PlanRequest>,
    ) -> Result<Response<pb::PlanResponse>, Status> {
        let call = Call::begin("PlanTrajectory", &req);
        // Checked here too, before it queues: a bad request is
        // INVALID_ARGUMENT under any load (the worker checks it again as it
        // converts it).
        if let Err(e) = planner::plan_input(req.get_ref(), SolveOptions::default()) {
            return call.finish(Err(e), |p: &pb::PlanResponse| p.summary.as_ref());
        }
        let job = wpb::job::Request::Plan(req.into_inner());
        let result = match self.run(job, call.deadline).await {
            Ok(wpb::reply::Result::Plan(p)) => Ok(p),
            Ok(_) => Err(Status::internal("the worker answered another method")),
            Err(e) => Err(e),
        };
        call.finish(result, |p| p.summary.as_ref())
    }

    async fn solve_mpc_step(
        &self,
        req: Request<pb::MpcRequest>,
    ) -> Result<Response<pb::MpcResponse>, Status> {
        let call = Call::begin("SolveMpcStep", &req);
        if let Err(e) = planner::mpc_input(req.get_ref(), SolveOptions::default()) {
            return call.finish(Err(e), |m: &pb::MpcResponse| m.summary.as_ref());
        }
        let job = wpb::job::Request::Mpc(req.into_inner());
        let result = match self.run(job, call.deadline).await {
            Ok(wpb::reply::Result::Mpc(m)) => Ok(m),
            Ok(_) => Err(Status::internal("the worker answered another method")),
            Err(e) => Err(e),
        };
        call.finish(result, |m| m.summary.as_ref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_timeout(v: &str) -> Request<()> {
        let mut r = Request::new(());
        r.metadata_mut().insert("grpc-timeout", v.parse().unwrap());
        r
    }

    #[test]
    fn grpc_timeout_reads_every_unit_of_the_header() {
        let cases = [
            ("2H", Duration::from_secs(7200)),
            ("3M", Duration::from_secs(180)),
            ("10S", Duration::from_secs(10)),
            ("250m", Duration::from_millis(250)),
            ("5u", Duration::from_micros(5)),
            ("7n", Duration::from_nanos(7)),
        ];
        for (v, want) in cases {
            assert_eq!(grpc_timeout(&with_timeout(v)), Some(want), "{v}");
        }
    }

    #[test]
    fn a_missing_or_malformed_timeout_is_none() {
        assert_eq!(grpc_timeout(&Request::new(())), None);
        for v in ["", "S", "10", "10x", "-1S", "1.5S"] {
            assert_eq!(grpc_timeout(&with_timeout(v)), None, "{v:?}");
        }
    }

    #[test]
    fn answers_come_before_the_clients_own_timer() {
        assert_eq!(
            answer_by(Duration::from_secs(1)),
            Duration::from_millis(900)
        );
        // At least 5 ms earlier, and never below zero.
        assert_eq!(
            answer_by(Duration::from_millis(20)),
            Duration::from_millis(15)
        );
        assert_eq!(answer_by(Duration::from_millis(3)), Duration::ZERO);
    }
}
