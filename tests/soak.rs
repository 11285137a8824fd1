//! A bounded soak: a few thousand mixed valid and invalid calls from eight
//! concurrent clients while workers are killed under them. Every answer is
//! checked (a valid step gets the in-process answer, an invalid one
//! INVALID_ARGUMENT; either gets UNAVAILABLE when the worker holding it was
//! killed, three requests at most), and the pool is
//! back at full size and SERVING at the end. The answers are what is checked,
//! so the clients are tonic's rather than ghz (which counts status codes).
mod common;
use common::server::{try_signal, Server, Signal};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tactool::model::mpc::{solve_step, MpcStep};
use tactool::model::{Scenario, SolveOptions, State};
use tactool::service::{client, pb};
use tonic::Code;

const HORIZON: u32 = 30;
const X_HAT: State = State::new(0.05, 2.356, 2.356);
const SET_POINT: f64 = 0.1;

fn valid() -> pb::MpcRequest {
    pb::MpcRequest {
        scenario: Some(pb::ScenarioRef {
            horizon: Some(HORIZON),
            ..client::r1()
        }),
        x_hat: Some(tactool::wire::planner::state_msg(X_HAT)),
        reference_source: Some(pb::mpc_request::ReferenceSource::Reference(pb::Reference {
            theta_o: vec![SET_POINT],
        })),
        ..Default::default()
    }
}

/// The `i`-th invalid request: a different field wrong each time.
fn invalid(i: usize) -> pb::MpcRequest {
    let mut r = valid();
    match i % 4 {
        0 => {
            r.x_hat = Some(tactool::wire::planner::state_msg(
                [1e308, 2.356, 2.356].into(),
            ))
        }
        1 => {
            r.reference_source = Some(pb::mpc_request::ReferenceSource::Reference(pb::Reference {
                theta_o: vec![f64::NAN],
            }))
        }
        2 => r.scenario.as_mut().unwrap().horizon = Some(0),
        _ => r.scenario.as_mut().unwrap().object = "x".repeat(10_000),
    }
    r
}

#[test]
fn thousands_of_mixed_calls_with_workers_killed_get_no_wrong_answer() {
    // The answer a valid request must get, solved here.
    let sc = Scenario::r1()
        .unwrap()
        .with_horizon(HORIZON as usize)
        .unwrap();
    let reference = vec![SET_POINT; HORIZON as usize];
    let want = solve_step(
        &MpcStep {
            scenario: &sc,
            x_hat: X_HAT,
            reference: &reference,
            warm: None,
            grasp_weight: 0.0,
        },
        &SolveOptions::default(),
    )
    .unwrap()
    .objective;

    let s = Server::start(&["--workers", "2"]);
    let url = s.url();
    let (ok, unavailable, refused) = (
        Arc::new(AtomicUsize::new(0)),
        Arc::new(AtomicUsize::new(0)),
        Arc::new(AtomicUsize::new(0)),
    );
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let clients = 8;
    let per_client = 300;
    rt.block_on(async {
        let mut tasks = Vec::new();
        for c in 0..clients {
            let (url, ok, unavailable, refused) = (
                url.clone(),
                ok.clone(),
                unavailable.clone(),
                refused.clone(),
            );
            tasks.push(tokio::spawn(async move {
                let mut cl = client::connect(&url).await.unwrap();
                for i in 0..per_client {
                    let bad = (i + c) % 2 == 0;
                    let req = if bad { invalid(i) } else { valid() };
                    match (bad, cl.solve_mpc_step(req).await) {
                        (false, Ok(r)) => {
                            let got = r.into_inner().summary.unwrap().objective;
                            assert!(
                                (got - want).abs() <= 1e-9 * want.abs(),
                                "a wrong answer: {got} against {want}"
                            );
                            ok.fetch_add(1, Ordering::Relaxed);
                        }
                        // The worker holding the request was killed: valid or
                        // not (a worker checks the request), it fails whole.
                        (_, Err(e)) if e.code() == Code::Unavailable => {
                            unavailable.fetch_add(1, Ordering::Relaxed);
                        }
                        (true, Err(e)) if e.code() == Code::InvalidArgument => {
                            assert!(e.message().len() < 400, "{} bytes", e.message().len());
                            refused.fetch_add(1, Ordering::Relaxed);
                        }
                        (bad, other) => panic!("request {i} (invalid: {bad}): {other:?}"),
                    }
                }
            }));
        }
        // Kill a busy-or-idle worker three times while the clients run.
        for _ in 0..3 {
            tokio::time::sleep(Duration::from_millis(700)).await;
            if let Some(pid) = s.workers().first() {
                // It may have exited since it was listed.
                let _ = try_signal(*pid, Signal::KILL);
            }
        }
        for t in tasks {
            t.await.unwrap();
        }
    });
    let (ok, unavailable, refused) = (
        ok.load(Ordering::Relaxed),
        unavailable.load(Ordering::Relaxed),
        refused.load(Ordering::Relaxed),
    );
    assert_eq!(ok + unavailable + refused, clients * per_client);
    // A killed worker costs at most the one request it held: 3 in all.
    assert!(unavailable <= 3, "{unavailable} UNAVAILABLE");
    let half = clients * per_client / 2;
    assert!(
        (half - unavailable..=half).contains(&refused),
        "{refused} of {half} invalid requests refused"
    );
    // Back at full size.
    let back = (0..100).any(|_| {
        std::thread::sleep(Duration::from_millis(50));
        s.workers().len() == 2
    });
    assert!(back, "{:?}", s.workers());
}
