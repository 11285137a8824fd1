//! The request conversion and scenario validation attacked with random and
//! extreme values (1e308, subnormals, NaN, ±inf, random polygons): every
//! request gets a clear INVALID_ARGUMENT naming a field, or is accepted
//! with every value in its physical range, and nothing panics.
mod common;
use tactool::model::{Outcome, Scenario, SolveOptions};
use tactool::service::client;
use tactool::service::pb;
use tactool::wire::planner;
use tonic::Code;

/// xorshift64*: a fixed seed, so that a failure reproduces.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A value an attacker would try, or an ordinary one.
    fn nasty(&mut self) -> f64 {
        const POOL: [f64; 14] = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e308,
            -1e308,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            0.0,
            -0.0,
            1e9,
            -1.0,
            1e-12,
        ];
        if self.below(3) == 0 {
            self.uniform(-2.0, 2.0)
        } else {
            POOL[self.below(POOL.len())]
        }
    }
}

/// Every numeric field of a full scenario spec, by name.
fn fields(s: &mut pb::ScenarioSpec) -> Vec<(&'static str, &mut f64)> {
    let o = s.object.as_mut().unwrap();
    let mut v: Vec<(&'static str, &mut f64)> = vec![("object.mass", &mut o.mass)];
    let com = o.com.as_mut().unwrap();
    v.push(("object.com.x", &mut com.x));
    v.push(("object.com.y", &mut com.y));
    for p in o.polygon.iter_mut() {
        v.push(("object.polygon.x", &mut p.x));
        v.push(("object.polygon.y", &mut p.y));
    }
    let t = s.tool.as_mut().unwrap();
    v.push(("tool.mass", &mut t.mass));
    let tip = t.tip.as_mut().unwrap();
    v.push(("tool.tip.x", &mut tip.x));
    v.push(("tool.tip.y", &mut tip.y));
    let f = s.friction.as_mut().unwrap();
    v.push(("friction.mu_a", &mut f.mu_a));
    v.push(("friction.mu_b", &mut f.mu_b));
    v.push(("friction.mu_c", &mut f.mu_c));
    let task = s.task.as_mut().unwrap();
    v.push(("task.goal", &mut task.goal));
    v.push(("task.dt", &mut task.dt));
    let st = task.start.as_mut().unwrap();
    v.push(("task.start.theta_o", &mut st.theta_o));
    v.push(("task.start.theta_t", &mut st.theta_t));
    let rate = task.rate.as_mut().unwrap();
    v.push(("task.rate.theta_g", &mut rate.theta_g));
    let b = s.bounds.as_mut().unwrap();
    v.push(("bounds.f_max", &mut b.f_max));
    let bo = b.theta_o.as_mut().unwrap();
    v.push(("bounds.theta_o.hi", &mut bo.hi));
    let w = s.weights.as_mut().unwrap();
    let q = w.q.as_mut().unwrap();
    v.push(("weights.q.theta_o", &mut q.theta_o));
    let r = w.r.as_mut().unwrap();
    v.push(("weights.r.x", &mut r.x));
    v.push(("g", &mut s.g));
    v
}

fn r1_spec() -> pb::ScenarioSpec {
    planner::spec_of(&Scenario::r1().unwrap())
}

fn request(spec: pb::ScenarioSpec) -> pb::PlanRequest {
    client::plan_request(pb::ScenarioRef {
        source: Some(pb::scenario_ref::Source::Spec(spec)),
        ..Default::default()
    })
}

/// What every refusal must look like: INVALID_ARGUMENT, naming a request
/// field, short.
fn assert_clear(e: &tonic::Status, what: &str) {
    assert_eq!(e.code(), Code::InvalidArgument, "{what}: {e}");
    assert!(
        e.message().len() < 400,
        "{what}: {} bytes",
        e.message().len()
    );
    assert!(
        e.message().starts_with("scenario") || e.message().starts_with("x_hat"),
        "{what}: names no field: {}",
        e.message()
    );
    assert!(!e.message().contains("inf rad"), "{what}: {}", e.message());
}

/// An accepted scenario's values, checked against ranges written here (a
/// second statement of the README's table, not the code's).
fn assert_physical(sc: &Scenario) {
    let o = &sc.object;
    assert!((1e-3..=100.0).contains(&o.mass), "{}", o.mass);
    assert!((1e-3..=20.0).contains(&sc.tool.mass));
    for p in o.polygon.iter().chain([&o.com, &sc.tool.tip, &sc.tool.com]) {
        assert!(p.iter().all(|v| v.abs() <= 1.0), "{p:?}");
    }
    let f = sc.friction;
    for mu in [f.mu_a, f.mu_b, f.mu_c] {
        assert!((1e-3..=5.0).contains(&mu), "{mu}");
    }
    assert!((0.1..=100.0).contains(&sc.g));
    assert!((1e-3..=10.0).contains(&sc.dt));
    assert!((1e-3..=1e3).contains(&sc.f_max));
    assert!(sc.goal.abs() <= std::f64::consts::TAU);
    assert!(sc.q.iter().chain(&sc.r).all(|w| (0.0..=1e6).contains(w)));
}

#[test]
fn random_extreme_scenario_values_are_refused_clearly_or_physical() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let (mut refused, mut accepted) = (0, 0);
    for case in 0..3000 {
        let mut spec = r1_spec();
        let mut what = Vec::new();
        {
            let mut f = fields(&mut spec);
            for _ in 0..1 + rng.below(3) {
                let i = rng.below(f.len());
                let v = rng.nasty();
                what.push(format!("{} = {v:e}", f[i].0));
                *f[i].1 = v;
            }
        }
        let what = format!("case {case}: {}", what.join(", "));
        let r = std::panic::catch_unwind(|| {
            planner::plan_input(&request(spec), SolveOptions::default())
        });
        match r {
            Err(_) => panic!("{what}: panicked"),
            Ok(Err(e)) => {
                assert_clear(&e, &what);
                refused += 1;
            }
            Ok(Ok(input)) => {
                assert_physical(&input.scenario);
                accepted += 1;
            }
        }
    }
    // Both branches were exercised.
    assert!(
        refused > 1000 && accepted > 50,
        "{refused} refused, {accepted} accepted"
    );
}

/// Whether segments ab and cd meet, by solving a + s (b − a) = c + t (d − c)
/// for s, t in [0, 1] (collinear overlaps by projection).
fn meet(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let (r, q) = ([b[0] - a[0], b[1] - a[1]], [d[0] - c[0], d[1] - c[1]]);
    let den = r[0] * q[1] - r[1] * q[0];
    let w = [c[0] - a[0], c[1] - a[1]];
    if den.abs() < 1e-18 {
        if (w[0] * r[1] - w[1] * r[0]).abs() > 1e-18 {
            return false; // parallel, apart
        }
        let rr = r[0] * r[0] + r[1] * r[1];
        let t0 = (w[0] * r[0] + w[1] * r[1]) / rr;
        let t1 = t0 + (q[0] * r[0] + q[1] * r[1]) / rr;
        return t0.min(t1) <= 1.0 && t0.max(t1) >= 0.0;
    }
    let s = (w[0] * q[1] - w[1] * q[0]) / den;
    let t = (w[0] * r[1] - w[1] * r[0]) / den;
    (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t)
}

fn simple(p: &[[f64; 2]]) -> bool {
    let n = p.len();
    (0..n).all(|i| {
        (i + 2..n)
            .all(|j| (i == 0 && j == n - 1) || !meet(p[i], p[(i + 1) % n], p[j], p[(j + 1) % n]))
    })
}

#[test]
fn random_polygons_are_accepted_only_when_simple() {
    let mut rng = Rng(42);
    let (mut refused_crossing, mut accepted) = (0, 0);
    for case in 0..2000 {
        let n = 3 + rng.below(6);
        let poly: Vec<[f64; 2]> = (0..n)
            .map(|_| [rng.uniform(-0.1, 0.1), rng.uniform(0.0, 0.15)])
            .collect();
        let mut spec = r1_spec();
        let o = spec.object.as_mut().unwrap();
        o.polygon = poly.iter().map(|p| pb::Vec2 { x: p[0], y: p[1] }).collect();
        (o.pivot, o.contact) = (0, 1);
        o.com = Some(pb::Vec2 { x: 0.0, y: 0.05 });
        match planner::plan_input(&request(spec), SolveOptions::default()) {
            Ok(_) => {
                assert!(simple(&poly), "case {case}: accepted {poly:?}");
                accepted += 1;
            }
            Err(e) => {
                assert_clear(&e, &format!("case {case}"));
                if !simple(&poly) {
                    refused_crossing += 1;
                    assert!(
                        e.message().contains("polygon"),
                        "case {case}: {}",
                        e.message()
                    );
                }
            }
        }
    }
    assert!(
        refused_crossing > 100 && accepted > 100,
        "{refused_crossing} {accepted}"
    );
}

#[test]
fn random_extreme_mpc_inputs_are_refused_clearly() {
    let mut rng = Rng(7);
    let sc = Scenario::r1().unwrap();
    let theta: Vec<f64> = (0..=sc.horizon).map(|k| k as f64 * 0.002).collect();
    for case in 0..1000 {
        let x_hat = [rng.nasty(), 2.356, 2.356];
        let mut reference = theta.clone();
        let i = rng.below(reference.len());
        reference[i] = rng.nasty();
        let req = client::mpc_request(client::r1(), x_hat.into(), reference.clone(), 0, None, 0);
        let what = format!(
            "case {case}: x_hat[0] = {:e}, plan_theta_o[{i}] = {:e}",
            x_hat[0], reference[i]
        );
        match planner::mpc_input(&req, SolveOptions::default()) {
            Ok(m) => {
                assert!(
                    m.x_hat
                        .to_array()
                        .iter()
                        .all(|v| v.abs() <= std::f64::consts::TAU),
                    "{what}"
                );
                assert!(
                    m.reference.iter().all(|v| v.abs() <= std::f64::consts::TAU),
                    "{what}"
                );
            }
            Err(e) => {
                assert_eq!(e.code(), Code::InvalidArgument, "{what}: {e}");
                assert!(
                    e.message().starts_with("x_hat")
                        || e.message().starts_with("plan.plan_theta_o"),
                    "{what}: {}",
                    e.message()
                );
                assert!(e.message().len() < 200, "{what}");
            }
        }
    }
}

#[test]
fn accepted_random_scenarios_solve_correctly_or_end_with_a_status_in_time() {
    // Mild changes (within the ranges) of R1's masses, friction and goal on
    // a short horizon: each is accepted, then planned with a deadline. A
    // solved plan must satisfy MODEL.md (the independent check); any other
    // outcome must come back, in time, as a status.
    let mut rng = Rng(2024);
    let mut solved = 0;
    for case in 0..24 {
        let mut spec = r1_spec();
        let o = spec.object.as_mut().unwrap();
        o.mass = rng.uniform(0.02, 0.4);
        let f = spec.friction.as_mut().unwrap();
        f.mu_a = rng.uniform(0.2, 1.2);
        f.mu_b = rng.uniform(0.2, 1.2);
        let task = spec.task.as_mut().unwrap();
        task.horizon = 100;
        task.goal = rng.uniform(0.02, 0.3);
        let what = format!("case {case}: {spec:?}");
        let input = planner::plan_input(&request(spec), SolveOptions::default())
            .unwrap_or_else(|e| panic!("{what}: refused: {e}"));
        let sc = input.scenario;
        let opts = SolveOptions {
            deadline: Some(std::time::Instant::now() + std::time::Duration::from_secs(3)),
            ..SolveOptions::default()
        };
        let t0 = std::time::Instant::now();
        let p = tactool::model::plan::plan(&sc, &opts).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(
            t0.elapsed().as_secs_f64() < 5.0,
            "{what}: {:?}",
            t0.elapsed()
        );
        let r = &p.report;
        if r.outcome == Outcome::Solved {
            let res = common::residuals(&sc, &r.trajectory, sc.start.to_array(), Some(sc.goal));
            assert!(
                res.max_eq < 1e-6 && res.min_ineq > -1e-6,
                "{what}: residuals {} {}",
                res.max_eq,
                res.min_ineq
            );
            solved += 1;
        } else {
            assert!(
                p.reason.is_some(),
                "{what}: {:?} without a reason",
                r.outcome
            );
        }
    }
    assert!(solved >= 5, "only {solved} of 24 solved");
}
