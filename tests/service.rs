//! The gRPC service, started by the tests on loopback ports: grpcurl,
//! concurrency, crash isolation, deadlines, back-pressure, validation,
//! shutdown.
mod common;
use common::server::{grpcurl, signal, slow_plan, Server, Signal};
use std::process::Command;
use std::time::{Duration, Instant};
use tactool::model::plan::plan;
use tactool::model::{Scenario, SolveOptions};
use tactool::service::client::{self, PlannerClient};
use tactool::service::pb;
use tonic::Code;

/// Runs grpcurl against the server `_s` (borrowed so it outlives the call).
fn grpcurl_call(_s: &Server, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(grpcurl())
        .arg("-plaintext")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn grpcurl_lists_describes_and_calls() {
    let s = Server::start(&["--workers", "1"]);
    let a = s.addr.as_str();
    let (ok, out, err) = grpcurl_call(&s, &[a, "list"]);
    assert!(ok, "{err}");
    for svc in [
        "tactool.v1.Planner",
        "grpc.health.v1.Health",
        "grpc.reflection.v1.ServerReflection",
        "grpc.reflection.v1alpha.ServerReflection",
    ] {
        assert!(out.lines().any(|l| l == svc), "{svc} not in {out}");
    }
    assert!(
        !out.contains("tactool.robot.v1.Robot"),
        "the robot's service: {out}"
    );
    let (ok, out, _) = grpcurl_call(&s, &[a, "describe", "tactool.v1.Planner"]);
    assert!(
        ok && out.contains("rpc PlanTrajectory") && out.contains("rpc SolveMpcStep"),
        "{out}"
    );
    let (ok, out, _) = grpcurl_call(&s, &[a, "describe", "tactool.v1.Knot"]);
    assert!(ok && out.contains("p_s"), "{out}");

    // PlanTrajectory on R1 gives the CLI's objective.
    let (ok, out, err) = grpcurl_call(
        &s,
        &[
            "-d",
            r#"{"scenario":{"name":"box_stick"}}"#,
            a,
            "tactool.v1.Planner/PlanTrajectory",
        ],
    );
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let cli = Command::new(env!("CARGO_BIN_EXE_tactool"))
        .args(["plan", "--json"])
        .output()
        .unwrap();
    let c: serde_json::Value = serde_json::from_slice(&cli.stdout).unwrap();
    let (grpc_obj, cli_obj) = (
        v["summary"]["objective"].as_f64().unwrap(),
        c["objective"].as_f64().unwrap(),
    );
    assert!(
        (grpc_obj - cli_obj).abs() <= 1e-12 * cli_obj,
        "{grpc_obj} vs {cli_obj}"
    );
    assert_eq!(v["summary"]["status"], "SOLVE_STATUS_SOLVED");
    assert_eq!(v["knots"].as_array().unwrap().len(), 161);

    // SolveMpcStep with a set point (one reference value, held).
    let (ok, out, err) = grpcurl_call(
        &s,
        &[
            "-d",
            r#"{"scenario":{"name":"box_stick","horizon":30},"x_hat":{"theta_o":0.05,"theta_t":2.356,"theta_g":2.356},"reference":{"theta_o":[0.1]}}"#,
            a,
            "tactool.v1.Planner/SolveMpcStep",
        ],
    );
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["summary"]["status"], "SOLVE_STATUS_SOLVED");
    assert_eq!(v["knots"].as_array().unwrap().len(), 31);
    let x1 = v["command"]["x1"]["thetaO"].as_f64().unwrap();
    assert!(
        x1 > 0.05 && x1 <= 0.05 + 0.25f64.to_radians() + 1e-7,
        "θ_O,1 = {x1}: toward 0.1 within the rate limit"
    );

    // Health.
    let (ok, out, _) = grpcurl_call(
        &s,
        &[
            "-d",
            r#"{"service":"tactool.v1.Planner"}"#,
            a,
            "grpc.health.v1.Health/Check",
        ],
    );
    assert!(ok && out.contains("SERVING"), "{out}");
}

fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap()
}

fn lib_scenario(object: &str, tool: &str, goal_deg: f64) -> pb::ScenarioRef {
    pb::ScenarioRef {
        object: object.into(),
        tool: tool.into(),
        goal: Some(goal_deg.to_radians()),
        ..client::r1()
    }
}

#[test]
fn eight_concurrent_clients_get_the_serial_answers() {
    let s = Server::start(&["--workers", "2", "--queue", "16"]);
    let cases: Vec<(&str, &str, f64)> = vec![
        ("box", "stick", 20.0),
        ("box", "short_stick", 15.0),
        ("trapezoid", "stick", 15.0),
        ("heavy_box", "spatula", 15.0),
        ("bottom_heavy", "stick", 12.0),
        ("trapezoid", "spatula", 10.0),
        ("heavy_box", "short_stick", 18.0),
        ("box", "spatula", 8.0),
    ];
    let answers = rt().block_on(async {
        let tasks: Vec<_> = cases
            .iter()
            .map(|&(o, t, g)| {
                let url = s.url();
                tokio::spawn(async move {
                    let mut c = client::connect(&url).await.unwrap();
                    c.plan_trajectory(client::plan_request(lib_scenario(o, t, g)))
                        .await
                })
            })
            .collect();
        let mut out = Vec::new();
        for t in tasks {
            out.push(t.await.unwrap());
        }
        out
    });
    for ((o, t, g), answer) in cases.iter().zip(answers) {
        let r = answer
            .unwrap_or_else(|e| panic!("{o}/{t}/{g}: {e}"))
            .into_inner();
        let serial = plan(
            &Scenario::r1()
                .unwrap()
                .with_goal(g.to_radians())
                .unwrap()
                .with_parts(Some(o), Some(t), None)
                .unwrap(),
            &SolveOptions::default(),
        )
        .unwrap()
        .report;
        let sum = r.summary.unwrap();
        assert_eq!(sum.iterations, serial.iterations, "{o}/{t}/{g}");
        assert!(
            (sum.objective - serial.objective).abs() <= 1e-12 * serial.objective,
            "{o}/{t}/{g}"
        );
        assert_eq!(
            r.knots.last().unwrap().theta_o,
            *serial.trajectory.theta_o.last().unwrap()
        );
    }
    // Alive afterwards.
    let (ok, out, _) = grpcurl_call(
        &s,
        &[
            "-d",
            r#"{"service":""}"#,
            &s.addr,
            "grpc.health.v1.Health/Check",
        ],
    );
    assert!(ok && out.contains("SERVING"));
}

#[test]
fn killed_worker_fails_its_request_and_is_replaced() {
    let s = Server::start(&["--workers", "1"]);
    let before = s.workers();
    assert_eq!(before.len(), 1);
    let url = s.url();
    let result = rt().block_on(async {
        let mut c = client::connect(&url).await.unwrap();
        let call = tokio::spawn(async move { c.plan_trajectory(slow_plan()).await });
        tokio::time::sleep(Duration::from_millis(400)).await;
        signal(before[0], Signal::KILL);
        call.await.unwrap()
    });
    let e = result.expect_err("the request whose worker died must fail");
    assert_eq!(e.code(), Code::Unavailable, "{e}");
    assert!(e.message().contains("died"), "{}", e.message());
    // The next request is served by a new worker.
    let r = rt().block_on(async {
        let mut c = client::connect(&url).await.unwrap();
        c.plan_trajectory(client::plan_request(client::r1())).await
    });
    assert!(r.is_ok(), "{r:?}");
    let after = s.workers();
    assert_eq!(after.len(), 1);
    assert_ne!(after, before);
}

#[test]
fn short_deadline_is_deadline_exceeded_and_frees_the_worker() {
    let s = Server::start(&["--workers", "1"]);
    let url = s.url();
    rt().block_on(async {
        let mut c = client::connect(&url).await.unwrap();
        let mut req = tonic::Request::new(slow_plan());
        req.set_timeout(Duration::from_millis(150));
        let t0 = Instant::now();
        let e = c
            .plan_trajectory(req)
            .await
            .expect_err("must not finish in 150 ms");
        assert_eq!(e.code(), Code::DeadlineExceeded, "{e}");
        assert!(t0.elapsed() < Duration::from_millis(1000));
        // The one worker is free again: a request with a deadline shorter
        // than the rest of the abandoned solve succeeds.
        assert_worker_free(&mut c).await;
    });
}

/// A short plan with a 1 s deadline succeeds: shorter than the rest of an
/// abandoned slow plan, so it proves that the single worker is free.
async fn assert_worker_free(c: &mut PlannerClient<tonic::transport::Channel>) {
    let mut req = tonic::Request::new(client::plan_request(pb::ScenarioRef {
        horizon: Some(100),
        goal: Some(0.2),
        ..client::r1()
    }));
    req.set_timeout(Duration::from_millis(1000));
    let r = c.plan_trajectory(req).await;
    assert!(r.is_ok(), "{r:?}");
}

#[test]
fn full_queue_is_resource_exhausted() {
    let s = Server::start(&["--workers", "1", "--queue", "0"]);
    let url = s.url();
    rt().block_on(async {
        let mut c1 = client::connect(&url).await.unwrap();
        let first = tokio::spawn(async move { c1.plan_trajectory(slow_plan()).await });
        tokio::time::sleep(Duration::from_millis(300)).await;
        let mut c2 = client::connect(&url).await.unwrap();
        let e = c2
            .plan_trajectory(client::plan_request(client::r1()))
            .await
            .expect_err("queue is full");
        assert_eq!(e.code(), Code::ResourceExhausted, "{e}");
        assert!(first.await.unwrap().is_ok());
    });
}

fn spec() -> pb::ScenarioSpec {
    let v = |x, y| Some(pb::Vec2 { x, y });
    let st = |o: f64, t: f64, g: f64| {
        Some(pb::State {
            theta_o: o.to_radians(),
            theta_t: t.to_radians(),
            theta_g: g.to_radians(),
        })
    };
    let rg = |lo: f64, hi: f64| {
        Some(pb::Range {
            lo: lo.to_radians(),
            hi: hi.to_radians(),
        })
    };
    pb::ScenarioSpec {
        name: "r1-inline".into(),
        g: 9.81,
        object: Some(pb::Object {
            polygon: vec![
                pb::Vec2 { x: 0.0, y: 0.0 },
                pb::Vec2 { x: 0.06, y: 0.0 },
                pb::Vec2 { x: 0.06, y: 0.12 },
                pb::Vec2 { x: 0.0, y: 0.12 },
            ],
            pivot: 0,
            contact: 2,
            com: v(0.03, 0.06),
            mass: 0.1,
            p_a: v(0.0, 0.0),
            phi_v: None,
            rho: None,
        }),
        tool: Some(pb::Tool {
            tip: v(0.0, 0.18),
            com: v(0.0, 0.08),
            mass: 0.05,
        }),
        friction: Some(pb::Friction {
            mu_a: 0.6,
            mu_b: 0.5,
            mu_c: 0.8,
        }),
        task: Some(pb::Task {
            start: st(0.0, 135.0, 135.0),
            goal: 20f64.to_radians(),
            horizon: 160,
            rate: st(0.25, 0.5, 0.5),
            dt: 0.1,
        }),
        bounds: Some(pb::Bounds {
            theta_o: rg(-1.0, 30.0),
            theta_t: rg(90.0, 180.0),
            theta_g: rg(90.0, 180.0),
            f_max: 5.0,
        }),
        weights: Some(pb::Weights {
            q: Some(pb::State {
                theta_o: 1.0,
                theta_t: 0.01,
                theta_g: 0.01,
            }),
            r: v(0.01, 0.01),
        }),
    }
}

fn with_spec(f: impl FnOnce(&mut pb::ScenarioSpec)) -> pb::PlanRequest {
    let mut s = spec();
    f(&mut s);
    client::plan_request(pb::ScenarioRef {
        source: Some(pb::scenario_ref::Source::Spec(s)),
        ..Default::default()
    })
}

#[test]
fn both_linear_solvers_answer_over_grpc_alike() {
    if !common::ldl_or_skip("both solvers over gRPC") {
        return;
    }
    let s = Server::start(&["--workers", "1", "--linear-solver", "mumps"]);
    let url = s.url();
    let [mumps, ldl] = [pb::LinearSolver::Unspecified, pb::LinearSolver::Ldl].map(|ls| {
        rt().block_on(async {
            let mut c = client::connect(&url).await.unwrap();
            let req = pb::PlanRequest {
                solver: Some(pb::SolverOptions {
                    linear_solver: ls as i32,
                    ..Default::default()
                }),
                ..client::plan_request(client::r1())
            };
            c.plan_trajectory(req).await.unwrap().into_inner()
        })
    });
    let (a, b) = (mumps.summary.unwrap(), ldl.summary.unwrap());
    assert_eq!(a.ipopt_status, b.ipopt_status);
    assert!((a.objective - b.objective).abs() <= 1e-7 * a.objective.abs());
    assert!(a.iterations.abs_diff(b.iterations) <= 2);
}

#[test]
fn bad_input_is_invalid_argument_naming_the_field() {
    let s = Server::start(&["--workers", "1"]);
    let url = s.url();
    rt().block_on(async {
        let mut c: PlannerClient<_> = client::connect(&url).await.unwrap();
        // The inline R1 is accepted and equals the named R1.
        let r = c
            .plan_trajectory(with_spec(|_| {}))
            .await
            .unwrap()
            .into_inner();
        assert!((r.summary.unwrap().objective - 3.4562).abs() < 5e-5);

        let cases: Vec<(pb::PlanRequest, &str)> = vec![
            (
                with_spec(|s| s.object.as_mut().unwrap().mass = f64::NAN),
                "scenario.spec.object.mass",
            ),
            (
                with_spec(|s| s.tool.as_mut().unwrap().mass = -0.05),
                "scenario.spec.tool.mass",
            ),
            (
                with_spec(|s| {
                    s.tool.as_mut().unwrap().tip = Some(pb::Vec2 {
                        x: f64::INFINITY,
                        y: 0.18,
                    })
                }),
                "scenario.spec.tool.tip",
            ),
            (
                with_spec(|s| s.friction.as_mut().unwrap().mu_a = 0.0),
                "scenario.spec.friction.mu_a",
            ),
            (
                with_spec(|s| s.friction.as_mut().unwrap().mu_c = -1.0),
                "scenario.spec.friction.mu_c",
            ),
            (
                with_spec(|s| s.object.as_mut().unwrap().polygon.clear()),
                "scenario.spec.object.polygon",
            ),
            (
                with_spec(|s| s.object.as_mut().unwrap().contact = 9),
                "scenario.spec.object.contact",
            ),
            (
                with_spec(|s| {
                    s.object.as_mut().unwrap().polygon = vec![pb::Vec2 { x: 0.0, y: 0.0 }; 65]
                }),
                "scenario.spec.object.polygon",
            ),
            (
                with_spec(|s| s.task.as_mut().unwrap().horizon = 0),
                "scenario.spec.task.horizon",
            ),
            (
                with_spec(|s| s.task.as_mut().unwrap().horizon = 5000),
                "scenario.spec.task.horizon",
            ),
            (
                with_spec(|s| s.task.as_mut().unwrap().goal = 1.0),
                "scenario.spec.task.goal",
            ),
            (with_spec(|s| s.weights = None), "scenario.spec.weights"),
            (
                client::plan_request(pb::ScenarioRef {
                    horizon: Some(0),
                    ..client::r1()
                }),
                "scenario.horizon",
            ),
            (
                client::plan_request(pb::ScenarioRef {
                    object: "anvil".into(),
                    ..client::r1()
                }),
                "anvil",
            ),
            (
                client::plan_request(pb::ScenarioRef {
                    source: Some(pb::scenario_ref::Source::Name("r9".into())),
                    ..Default::default()
                }),
                "scenario.name",
            ),
            (
                pb::PlanRequest {
                    scenario: None,
                    solver: None,
                },
                "scenario: missing",
            ),
            (
                pb::PlanRequest {
                    scenario: Some(client::r1()),
                    solver: Some(pb::SolverOptions {
                        tol: Some(-1.0),
                        max_iter: None,
                        ..Default::default()
                    }),
                },
                "solver.tol",
            ),
            (
                pb::PlanRequest {
                    scenario: Some(client::r1()),
                    solver: Some(pb::SolverOptions {
                        linear_solver: 99,
                        ..Default::default()
                    }),
                },
                "solver.linear_solver",
            ),
        ];
        for (req, field) in cases {
            let e = c.plan_trajectory(req).await.expect_err(field);
            assert_eq!(e.code(), Code::InvalidArgument, "{field}: {e}");
            assert!(
                e.message().contains(field),
                "{:?} does not name {field}",
                e.message()
            );
        }

        // MPC: arrays that do not fit, NaN state, an oversized reference.
        let plan = c
            .plan_trajectory(client::plan_request(client::r1()))
            .await
            .unwrap()
            .into_inner();
        let theta: Vec<f64> = plan.knots.iter().map(|k| k.theta_o).collect();
        let good = client::mpc_request(
            client::r1(),
            [theta[20], 2.5, 2.3].into(),
            theta.clone(),
            20,
            plan.solution.clone(),
            20,
        );
        let mut bad_x = good.clone();
        bad_x.warm_start.as_mut().unwrap().x.pop();
        let mut bad_lambda = good.clone();
        bad_lambda.warm_start.as_mut().unwrap().lambda.push(0.0);
        let mut nan_state = good.clone();
        nan_state.x_hat.as_mut().unwrap().theta_t = f64::NAN;
        let mut long_ref = good.clone();
        long_ref.reference_source =
            Some(pb::mpc_request::ReferenceSource::Reference(pb::Reference {
                theta_o: vec![0.1; 161],
            }));
        let mut bad_knot = good.clone();
        bad_knot.reference_source =
            Some(pb::mpc_request::ReferenceSource::Plan(pb::PlanReference {
                plan_theta_o: theta.clone(),
                knot: 500,
            }));
        let mut bad_weight = good.clone();
        bad_weight.grasp_weight = Some(-1.0);
        for (req, field) in [
            (bad_x, "warm_start.x"),
            (bad_lambda, "warm_start.lambda"),
            (nan_state, "x_hat[1]"),
            (long_ref, "reference.theta_o"),
            (bad_knot, "plan.knot"),
            (bad_weight, "grasp_weight"),
        ] {
            let e = c.solve_mpc_step(req).await.expect_err(field);
            assert_eq!(e.code(), Code::InvalidArgument, "{field}: {e}");
            assert!(
                e.message().contains(field),
                "{:?} does not name {field}",
                e.message()
            );
        }
        // M1 over gRPC (x̂ slipped by 10°, warm start from the plan's primal)
        // gives the in-process M1.
        let k = &plan.knots[20];
        let x_hat = [k.theta_o, k.theta_t + 10f64.to_radians(), k.theta_g].into();
        let primal = plan.solution.clone().map(|s| pb::Solution {
            z_l: vec![],
            z_u: vec![],
            lambda: vec![],
            ..s
        });
        let m1 = client::mpc_request(client::r1(), x_hat, theta.clone(), 20, primal, 20);
        let r = c.solve_mpc_step(m1).await.unwrap().into_inner();
        let sc = Scenario::r1().unwrap();
        let p = tactool::model::plan::plan(&sc, &SolveOptions::default())
            .unwrap()
            .report;
        let local = tactool::model::mpc::run_cases(
            &sc,
            &p.trajectory,
            &p.x,
            20,
            10f64.to_radians(),
            0,
            &SolveOptions::default(),
        )
        .unwrap()
        .m1;
        let sum = r.summary.unwrap();
        assert_eq!(sum.status, pb::SolveStatus::Solved as i32);
        assert_eq!(sum.iterations, local.iterations);
        assert!((sum.objective - local.objective).abs() <= 1e-12 * local.objective);
        drop(good);

        // Infeasible: FAILED_PRECONDITION with Ipopt's status.
        let e = c
            .plan_trajectory(client::plan_request(pb::ScenarioRef {
                horizon: Some(40),
                ..client::r1()
            }))
            .await
            .expect_err("infeasible");
        assert_eq!(e.code(), Code::FailedPrecondition);
        assert!(
            e.message().contains("Infeasible_Problem_Detected"),
            "{}",
            e.message()
        );
    });
}

#[test]
fn sigterm_finishes_running_solves_then_exits_zero() {
    let mut s = Server::start(&["--workers", "1"]);
    let url = s.url();
    let runtime = rt();
    let call = runtime.spawn(async move {
        let mut c = client::connect(&url).await.unwrap();
        c.plan_trajectory(slow_plan()).await
    });
    std::thread::sleep(Duration::from_millis(400));
    s.signal(Signal::TERM);
    let r = runtime.block_on(call).unwrap();
    assert!(r.is_ok(), "the running solve is finished: {r:?}");
    assert_eq!(s.wait(Duration::from_secs(20)), Some(0));
}

#[test]
fn sigterm_as_soon_as_the_address_is_printed_still_drains() {
    // A supervisor may stop a server the moment it is up. Before the
    // handler was installed first, 7 of 10 such servers (on 2 busy cores)
    // died of the signal (no exit status) instead of draining.
    for _ in 0..5 {
        let mut s = Server::start(&["--workers", "1"]);
        s.signal(Signal::TERM);
        assert_eq!(s.wait(Duration::from_secs(20)), Some(0));
    }
}

#[test]
fn python_example_client_runs_against_the_server() {
    let s = Server::start(&["--workers", "1"]);
    let out = Command::new("python3")
        .args([
            "examples/python/client.py",
            "--server",
            &s.addr,
            "--steps",
            "3",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["plan"]["status"], "SOLVE_STATUS_SOLVED");
    assert!((v["plan"]["objective"].as_f64().unwrap() - 3.4562).abs() < 5e-5);
    let steps = v["mpc"].as_array().unwrap();
    assert_eq!(steps.len(), 4);
    // Its first step is M1: the same answer as in process.
    let sc = Scenario::r1().unwrap();
    let p = plan(&sc, &SolveOptions::default()).unwrap().report;
    let cases = tactool::model::mpc::run_cases(
        &sc,
        &p.trajectory,
        &p.x,
        20,
        10f64.to_radians(),
        3,
        &SolveOptions::default(),
    )
    .unwrap();
    assert!(
        (steps[0]["objective"].as_f64().unwrap() - cases.m1.objective).abs()
            <= 1e-12 * cases.m1.objective
    );
    // The later steps carry the duals: they are M2's steps.
    for (j, m2) in cases.m2.iter().enumerate() {
        let obj = steps[j + 1]["objective"].as_f64().unwrap();
        assert!(
            (obj - m2.objective).abs() <= 1e-9 * m2.objective,
            "step {}: {obj} vs {}",
            j + 1,
            m2.objective
        );
        assert_eq!(
            steps[j + 1]["iterations"].as_u64().unwrap(),
            u64::from(m2.iterations)
        );
    }
}

#[test]
fn cancelled_call_stops_its_solve() {
    let s = Server::start(&["--workers", "1"]);
    let url = s.url();
    rt().block_on(async {
        let mut c = client::connect(&url).await.unwrap();
        // Start a long solve and abandon it (the future is dropped: the
        // client sends RST_STREAM, the server cancels the solve).
        let abandoned =
            tokio::time::timeout(Duration::from_millis(300), c.plan_trajectory(slow_plan())).await;
        assert!(abandoned.is_err(), "the slow plan must still be running");
        // The single worker is free long before the abandoned solve would end.
        assert_worker_free(&mut c).await;
    });
}

#[test]
fn metrics_count_requests_and_worker_restarts() {
    let metrics = common::server::free_addr();
    let s = Server::start(&["--workers", "1", "--metrics", &metrics]);
    let url = s.url();
    rt().block_on(async {
        let mut c = client::connect(&url).await.unwrap();
        c.plan_trajectory(client::plan_request(client::r1()))
            .await
            .unwrap();
        let e = c
            .plan_trajectory(client::plan_request(pb::ScenarioRef {
                horizon: Some(0),
                ..client::r1()
            }))
            .await;
        assert_eq!(e.unwrap_err().code(), Code::InvalidArgument);
        let call = tokio::spawn(async move { c.plan_trajectory(slow_plan()).await });
        tokio::time::sleep(Duration::from_millis(300)).await;
        for w in s.workers() {
            signal(w, Signal::KILL);
        }
        assert_eq!(call.await.unwrap().unwrap_err().code(), Code::Unavailable);
    });
    std::thread::sleep(Duration::from_millis(300));
    let body = common::http_get(&metrics, "/metrics");
    for line in [
        r#"tactool_requests_total{method="PlanTrajectory",code="Ok"} 1"#,
        r#"tactool_requests_total{method="PlanTrajectory",code="InvalidArgument"} 1"#,
        r#"tactool_requests_total{method="PlanTrajectory",code="Unavailable"} 1"#,
        "tactool_worker_restarts_total 1",
        "tactool_queue_depth 0",
    ] {
        assert!(body.lines().any(|l| l == line), "{line} not in\n{body}");
    }
    assert!(body.contains("tactool_solve_seconds_bucket"));
}

#[test]
fn an_oversized_request_is_resource_exhausted() {
    let s = Server::start(&["--workers", "1", "--max-message-bytes", "4096"]);
    let url = s.url();
    rt().block_on(async {
        let mut c = client::connect(&url).await.unwrap();
        let mut spec = spec();
        spec.name = "n".repeat(8192);
        let e = c
            .plan_trajectory(client::plan_request(pb::ScenarioRef {
                source: Some(pb::scenario_ref::Source::Spec(spec)),
                ..Default::default()
            }))
            .await
            .expect_err("over the limit");
        assert_eq!(e.code(), Code::ResourceExhausted, "{e}");
        // Under the limit, the same server answers.
        assert!(c
            .plan_trajectory(client::plan_request(client::r1()))
            .await
            .is_ok());
    });
}

#[test]
fn a_failed_mpc_step_says_why_before_ipopt_s_status() {
    let s = Server::start(&["--workers", "1"]);
    let url = s.url();
    rt().block_on(async {
        let mut c = client::connect(&url).await.unwrap();
        // θ_T at the start is far outside what the statics allow with θ_G:
        // no trajectory from there.
        let req = client::mpc_request(
            pb::ScenarioRef {
                horizon: Some(10),
                ..client::r1()
            },
            [0.0, 3.0, 1.7].into(),
            vec![0.0, 0.01, 0.02],
            0,
            None,
            0,
        );
        let e = c.solve_mpc_step(req).await.expect_err("no trajectory");
        assert!(
            matches!(e.code(), Code::FailedPrecondition | Code::Aborted),
            "{e}"
        );
        let m = e.message();
        let before = m.split("[Ipopt:").next().unwrap_or("").trim();
        assert!(
            !before.is_empty() && before != "solver failed:",
            "no reason before Ipopt's status: {m:?}"
        );
    });
}

/// `scheme: MPC_SCHEME_RTI` over gRPC: from a converged step's solution the
/// next step is one real-time iteration, the same as in process; without
/// multipliers it is solved in full and says why; an unknown scheme is
/// INVALID_ARGUMENT naming the field.
#[test]
fn an_rti_step_over_grpc_is_the_in_process_one() {
    use tactool::model::mpc::{reference_from_plan, solve_step, MpcStep, WarmStart};
    use tactool::model::rti::Scheme;
    let s = Server::start(&["--workers", "1"]);
    let url = s.url();
    rt().block_on(async {
        let mut c = client::connect(&url).await.unwrap();
        let plan_r = c
            .plan_trajectory(client::plan_request(client::r1()))
            .await
            .unwrap()
            .into_inner();
        let theta: Vec<f64> = plan_r.knots.iter().map(|k| k.theta_o).collect();
        let k = &plan_r.knots[20];
        let x_hat: tactool::model::State = [k.theta_o, k.theta_t, k.theta_g].into();
        let first = client::mpc_request(
            client::r1(),
            x_hat,
            theta.clone(),
            20,
            plan_r.solution.clone().map(|s| pb::Solution {
                z_l: vec![],
                z_u: vec![],
                lambda: vec![],
                ..s
            }),
            20,
        );
        let conv = c.solve_mpc_step(first).await.unwrap().into_inner();
        let k1 = &conv.knots[1];
        let next_x: tactool::model::State = [k1.theta_o, k1.theta_t, k1.theta_g].into();
        let mut rti = client::mpc_request(
            client::r1(),
            next_x,
            theta.clone(),
            21,
            conv.solution.clone(),
            1,
        );
        rti.scheme = pb::MpcScheme::Rti as i32;
        let r = c.solve_mpc_step(rti.clone()).await.unwrap().into_inner();
        assert_eq!(
            r.summary.as_ref().map(|s| s.status),
            Some(pb::SolveStatus::IterationLimit as i32)
        );
        let stats = r.rti.clone().expect("rti stats");
        assert!(stats.fallback.is_empty(), "{}", stats.fallback);
        // The daemon's side of the wire keeps the QP's iterations.
        assert!(stats.qp_iterations > 0);
        assert_eq!(
            tactool::wire::planner::step(r.clone()).qp_iterations,
            Some(stats.qp_iterations)
        );
        // The same step in process.
        let sc = Scenario::r1().unwrap();
        let sol = conv.solution.clone().unwrap();
        let layout = tactool::model::transcription::Layout::new(sc.horizon);
        let reference = reference_from_plan(&theta, 21, sc.horizon);
        let local = solve_step(
            &MpcStep {
                scenario: &sc,
                x_hat: next_x,
                reference: &reference,
                warm: Some(WarmStart::shifted(
                    layout,
                    &sol.x,
                    Some(&ipopt_ffi::Multipliers {
                        z_l: sol.z_l.clone(),
                        z_u: sol.z_u.clone(),
                        lambda: sol.lambda.clone(),
                    }),
                    1,
                )),
                grasp_weight: 0.0,
            },
            &SolveOptions {
                scheme: Scheme::Rti,
                ..SolveOptions::default()
            },
        )
        .unwrap();
        let got = r.solution.unwrap().x;
        let worst = got
            .iter()
            .zip(&local.x)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst <= 1e-9, "gRPC and in-process RTI differ by {worst}");
        // Without multipliers: solved in full, and the reason given.
        let mut primal = rti.clone();
        if let Some(w) = primal.warm_start.as_mut() {
            w.z_l.clear();
            w.z_u.clear();
            w.lambda.clear();
        }
        let r = c.solve_mpc_step(primal).await.unwrap().into_inner();
        // A step solved in full has no QP iterations to count.
        assert_eq!(tactool::wire::planner::step(r.clone()).qp_iterations, None);
        assert_eq!(r.summary.unwrap().status, pb::SolveStatus::Solved as i32);
        assert_eq!(r.rti.unwrap().fallback, "no warm start with multipliers");
        let mut bad = rti;
        bad.scheme = 7;
        let e = c.solve_mpc_step(bad).await.expect_err("scheme 7");
        assert_eq!(e.code(), Code::InvalidArgument);
        assert!(e.message().contains("scheme"), "{}", e.message());
    });
}
