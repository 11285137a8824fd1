//! The worker pool keeps its size whatever happens to its workers: a
//! replacement that cannot start is retried (health NOT_SERVING meanwhile),
//! a worker that died idle costs no request, a frozen one is killed after
//! its budget and a grace, and cancelled calls are counted.
mod common;
use common::server::{signal, slow_plan, Server, Signal};
use std::process::Command;
use std::time::{Duration, Instant};
use tactool::service::client;
use tactool::service::pb;
use tonic::Code;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;
use tonic_health::pb::HealthCheckRequest;

fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
}

/// The Planner's health as the server reports it.
fn health(url: &str) -> ServingStatus {
    rt().block_on(async {
        let ch = tonic::transport::Endpoint::from_shared(url.to_owned())
            .unwrap()
            .connect()
            .await
            .unwrap();
        let r = HealthClient::new(ch)
            .check(HealthCheckRequest {
                service: "tactool.v1.Planner".into(),
            })
            .await
            .unwrap();
        ServingStatus::try_from(r.into_inner().status).unwrap()
    })
}

/// Polls `f` every 50 ms until it holds or `limit` passes.
fn eventually(limit: Duration, mut f: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    f()
}

fn plan_ok(url: &str) -> Result<(), tonic::Status> {
    rt().block_on(async {
        let mut c = client::connect(url).await.unwrap();
        c.plan_trajectory(client::plan_request(client::r1()))
            .await
            .map(|_| ())
    })
}

/// Whether `pid` is a zombie (dead, not yet reaped by its parent).
fn zombie(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| {
            s.rsplit(')')
                .next()
                .unwrap_or("")
                .trim_start()
                .starts_with('Z')
        })
        .unwrap_or(false)
}

#[test]
fn a_worker_that_cannot_start_is_retried_and_health_follows() {
    // Serve from a copy of the binary, then take the copy away: the
    // replacement of a killed worker cannot start until it is back.
    let dir = std::env::temp_dir().join(format!("tactool-pool-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let exe = dir.join("tactool");
    std::fs::copy(env!("CARGO_BIN_EXE_tactool"), &exe).unwrap();
    let s = Server::start_exe(&exe, &["--workers", "1"]);
    let url = s.url();
    assert_eq!(health(&url), ServingStatus::Serving);
    let hidden = dir.join("tactool.away");
    std::fs::rename(&exe, &hidden).unwrap();
    let before = s.workers();
    signal(before[0], Signal::KILL);
    assert!(
        eventually(Duration::from_secs(5), || health(&url)
            == ServingStatus::NotServing),
        "health stayed SERVING with no worker"
    );
    // `tactool health` (the container's HEALTHCHECK) says so by its exit status.
    let check = || {
        Command::new(env!("CARGO_BIN_EXE_tactool"))
            .args(["health", "--server", &s.addr])
            .output()
            .unwrap()
    };
    let out = check();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("NOT_SERVING"));
    // Back: the retries (back-off at most 5 s) start a worker again.
    std::fs::rename(&hidden, &exe).unwrap();
    assert!(
        eventually(Duration::from_secs(10), || health(&url)
            == ServingStatus::Serving),
        "no worker came back"
    );
    let after = s.workers();
    assert_eq!(after.len(), 1, "{after:?}");
    assert_ne!(after, before);
    assert!(plan_ok(&url).is_ok());
    assert_eq!(check().status.code(), Some(0));
    drop(s);
    // Nobody listening: unreachable, exit status 1.
    let out = Command::new(env!("CARGO_BIN_EXE_tactool"))
        .args([
            "health",
            "--server",
            &common::server::free_addr(),
            "--timeout-secs",
            "1",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_worker_that_died_idle_costs_no_request_and_is_reaped() {
    let s = Server::start(&["--workers", "1"]);
    let url = s.url();
    let before = s.workers();
    signal(before[0], Signal::KILL);
    std::thread::sleep(Duration::from_millis(100));
    // Found dead at dispatch (or by the reaper): the request is served.
    let r = plan_ok(&url);
    assert!(r.is_ok(), "{r:?}");
    assert!(
        eventually(Duration::from_secs(3), || !zombie(before[0])),
        "the dead worker stayed a zombie"
    );
    let after = s.workers();
    assert_eq!(after.len(), 1);
    assert!(!after.contains(&before[0]));
}

#[test]
fn a_frozen_worker_is_killed_after_its_budget_and_the_error_says_timeout() {
    let s = Server::start(&["--workers", "1", "--max-solve-ms", "500"]);
    let url = s.url();
    let before = s.workers();
    let t0 = Instant::now();
    let r = rt().block_on(async {
        let mut c = client::connect(&url).await.unwrap();
        let call = tokio::spawn(async move {
            c.plan_trajectory(client::plan_request(pb::ScenarioRef {
                horizon: Some(1200),
                ..client::r1()
            }))
            .await
        });
        tokio::time::sleep(Duration::from_millis(200)).await;
        signal(before[0], Signal::STOP);
        call.await.unwrap()
    });
    let e = r.expect_err("a frozen worker cannot answer");
    assert_eq!(e.code(), Code::DeadlineExceeded, "{e}");
    assert!(e.message().contains("timeout"), "{}", e.message());
    // The budget (0.5 s) plus the grace (2 s), not the old 10 s.
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    assert!(plan_ok(&url).is_ok());
    let after = s.workers();
    assert_eq!(after.len(), 1);
    assert!(!after.contains(&before[0]));
}

#[test]
fn cancelled_calls_are_counted_and_live_workers_are_a_gauge() {
    let metrics = common::server::free_addr();
    let s = Server::start(&["--workers", "2", "--metrics", &metrics]);
    let url = s.url();
    rt().block_on(async {
        let mut c = client::connect(&url).await.unwrap();
        let abandoned =
            tokio::time::timeout(Duration::from_millis(300), c.plan_trajectory(slow_plan())).await;
        assert!(abandoned.is_err(), "the slow plan must still be running");
    });
    let line = r#"tactool_requests_total{method="PlanTrajectory",code="Cancelled"} 1"#;
    let mut body = String::new();
    let found = eventually(Duration::from_secs(3), || {
        body = common::http_get(&metrics, "/metrics");
        body.lines().any(|l| l == line)
    });
    assert!(found, "{line} not in\n{body}");
    assert!(
        body.lines().any(|l| l == "tactool_workers_live 2"),
        "{body}"
    );
}

#[test]
fn a_server_stopped_as_a_supervisor_would_leaves_no_socket_directory() {
    // A server killed before it could clean up (an earlier run's) may have
    // left a directory under the same pid: only those made since count.
    let since = std::time::SystemTime::now() - Duration::from_secs(1);
    let server = Server::start(&["--workers", "1"]);
    let prefix = format!("tactool-{}-", server.pid());
    let dirs = || -> Vec<std::path::PathBuf> {
        std::fs::read_dir(std::env::temp_dir())
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
            .filter(|e| {
                e.metadata()
                    .and_then(|m| m.modified())
                    .is_ok_and(|t| t >= since)
            })
            .map(|e| e.path())
            .collect()
    };
    let made = dirs();
    assert_eq!(made.len(), 1, "the pool's socket directory: {made:?}");
    assert!(made[0].join("workers.sock").exists());
    // What `bench realtime` and every test do with the servers they start.
    drop(server);
    assert!(dirs().is_empty(), "left behind: {:?}", dirs());
}

/// The paths under `dir` (recursively) whose name holds `part`.
fn find(dir: &std::path::Path, part: &str) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if e.file_name().to_string_lossy().contains(part) {
            out.push(p.clone());
        }
        if e.file_type().is_ok_and(|t| t.is_dir() && !t.is_symlink()) {
            out.extend(find(&p, part));
        }
    }
    out
}

/// The pool's own directory (socket and the workers' TMPDIRs).
fn pool_dir(s: &Server) -> std::path::PathBuf {
    let prefix = format!("tactool-{}-", s.pid());
    std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .map(|e| e.path())
        .find(|p| p.join("workers.sock").exists())
        .expect("the pool's directory")
}

#[test]
fn a_worker_killed_mid_solve_leaves_no_solver_directory_and_the_pools_is_private() {
    use std::os::unix::fs::PermissionsExt;
    let s = Server::start(&["--workers", "1"]);
    let url = s.url();
    let dir = pool_dir(&s);
    let mode = std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o700, "{}: {mode:o}", dir.display());
    let victim = s.workers()[0];
    let r = rt().block_on(async {
        let mut c = client::connect(&url).await.unwrap();
        let call = tokio::spawn(async move { c.plan_trajectory(slow_plan()).await });
        // Mid-solve: Ipopt's error file is open in its private directory.
        tokio::time::sleep(Duration::from_millis(400)).await;
        signal(victim, Signal::KILL);
        call.await.unwrap()
    });
    assert_eq!(r.expect_err("its worker died").code(), Code::Unavailable);
    assert!(plan_ok(&url).is_ok());
    let mine = format!("ipopt-ffi-{victim}-");
    let left = [find(&std::env::temp_dir(), &mine), find(&dir, &mine)].concat();
    assert!(left.is_empty(), "left behind: {left:?}");
}

#[test]
fn a_worker_frozen_or_killed_while_idle_is_skipped_not_given_the_request() {
    // A budget long enough that a request given to a frozen worker would
    // wait it out (5 s + the 2 s grace).
    let s = Server::start(&["--workers", "2", "--max-solve-ms", "5000"]);
    let url = s.url();
    let before = s.workers();
    signal(before[0], Signal::STOP);
    for i in 0..4 {
        let t0 = Instant::now();
        let r = plan_ok(&url);
        assert!(r.is_ok(), "call {i}: {r:?}");
        assert!(
            t0.elapsed() < Duration::from_secs(3),
            "call {i}: {:?}",
            t0.elapsed()
        );
    }
    // Killed and at once asked (no time for the reaper): served all the same.
    for _ in 0..3 {
        let w = s.workers();
        signal(w[0], Signal::KILL);
        let r = plan_ok(&url);
        assert!(r.is_ok(), "{r:?}");
    }
    assert!(eventually(Duration::from_secs(5), || s.workers().len() == 2));
}

#[test]
fn sighup_drains_like_sigterm_and_leaves_nothing_behind() {
    let mut s = Server::start(&["--workers", "1"]);
    let dir = pool_dir(&s);
    s.signal(Signal::HUP);
    assert_eq!(s.wait(Duration::from_secs(10)), Some(0), "exit status");
    assert!(!dir.exists(), "{} left behind", dir.display());
}

#[test]
fn an_invalid_request_is_invalid_argument_even_when_every_worker_is_busy() {
    let s = Server::start(&["--workers", "1", "--queue", "0"]);
    let url = s.url();
    let code = rt().block_on(async {
        let mut busy = client::connect(&url).await.unwrap();
        let slow = tokio::spawn(async move { busy.plan_trajectory(slow_plan()).await });
        tokio::time::sleep(Duration::from_millis(300)).await;
        let mut c = client::connect(&url).await.unwrap();
        let bad = pb::ScenarioRef {
            horizon: Some(0),
            ..client::r1()
        };
        let e = c
            .plan_trajectory(client::plan_request(bad))
            .await
            .expect_err("horizon 0 is refused");
        slow.abort();
        e.code()
    });
    // Checked before it queued: not RESOURCE_EXHAUSTED (the queue is full).
    assert_eq!(code, Code::InvalidArgument);
}
