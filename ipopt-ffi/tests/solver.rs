//! FFI tests on small problems whose answers are known independently.
mod common;
use common::{assert_hs071_optimum, start, Hs071};
use ipopt_ffi::{Problem, SolveError, Solver, StartingPoint, Status, StopReason};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[test]
fn hs071_reaches_known_optimum() {
    let sol = Solver::new()
        .num_option("tol", 1e-9)
        .solve(&Hs071::default(), &start())
        .unwrap();
    assert_hs071_optimum(&sol);
    assert!(sol.stop.is_none());
    // KKT: the lower bound on x1 is active with a positive multiplier.
    assert!(sol.multipliers.z_l[0] > 0.1);
}

#[test]
fn warm_start_from_the_optimum_takes_fewer_iterations() {
    let p = Hs071::default();
    let cold = Solver::new().solve(&p, &start()).unwrap();
    let warm_start = StartingPoint {
        x: cold.x.clone(),
        multipliers: Some(cold.multipliers.clone()),
    };
    let warm = Solver::new()
        .num_option("mu_init", 1e-8)
        .num_option("warm_start_bound_push", 1e-9)
        .num_option("warm_start_mult_bound_push", 1e-9)
        .solve(&p, &warm_start)
        .unwrap();
    assert_hs071_optimum(&warm);
    assert!(
        warm.iterations < cold.iterations,
        "{} vs {}",
        warm.iterations,
        cold.iterations
    );
}

/// Two constraints no point satisfies: x1 + x2 >= 3 and x1² + x2² <= 1
/// (on the unit disc x1 + x2 is at most √2).
struct Infeasible;

impl Problem for Infeasible {
    fn num_variables(&self) -> usize {
        2
    }
    fn num_constraints(&self) -> usize {
        2
    }
    fn variable_bounds(&self, lo: &mut [f64], hi: &mut [f64]) {
        lo.fill(-1e20);
        hi.fill(1e20);
    }
    fn constraint_bounds(&self, lo: &mut [f64], hi: &mut [f64]) {
        lo.copy_from_slice(&[3.0, -1e20]);
        hi.copy_from_slice(&[1e20, 1.0]);
    }
    fn jacobian_structure(&self) -> Vec<(usize, usize)> {
        vec![(0, 0), (0, 1), (1, 0), (1, 1)]
    }
    fn hessian_structure(&self) -> Vec<(usize, usize)> {
        vec![(0, 0), (1, 1)]
    }
    fn objective(&self, x: &[f64]) -> Option<f64> {
        Some(x[0] * x[0] + x[1] * x[1])
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) -> bool {
        g[0] = 2.0 * x[0];
        g[1] = 2.0 * x[1];
        true
    }
    fn constraints(&self, x: &[f64], g: &mut [f64]) -> bool {
        g[0] = x[0] + x[1];
        g[1] = x[0] * x[0] + x[1] * x[1];
        true
    }
    fn jacobian_values(&self, x: &[f64], v: &mut [f64]) -> bool {
        v.copy_from_slice(&[1.0, 1.0, 2.0 * x[0], 2.0 * x[1]]);
        true
    }
    fn hessian_values(&self, _x: &[f64], s: f64, l: &[f64], v: &mut [f64]) -> bool {
        v[0] = 2.0 * s + 2.0 * l[1];
        v[1] = 2.0 * s + 2.0 * l[1];
        true
    }
}

#[test]
fn infeasible_problem_is_reported_infeasible() {
    let sol = Solver::new()
        .solve(&Infeasible, &StartingPoint::primal(vec![0.5, 0.2]))
        .unwrap();
    assert_eq!(sol.status, Status::InfeasibleProblemDetected);
    assert_eq!(sol.status.name(), "Infeasible_Problem_Detected");
}

#[test]
fn panic_in_callback_fails_the_solve_with_its_message() {
    let p = Hs071 {
        panic_after: Some(3),
        ..Default::default()
    };
    let sol = Solver::new().solve(&p, &start()).unwrap();
    match &sol.stop {
        Some(StopReason::Panic(msg)) => assert!(msg.contains("objective exploded"), "{msg}"),
        other => panic!("expected a panic stop, got {other:?}"),
    }
    assert!(!sol.status.is_success());
    // The process and the solver are fine afterwards.
    assert_hs071_optimum(&Solver::new().solve(&Hs071::default(), &start()).unwrap());
}

#[test]
fn iteration_callback_can_stop_the_solve() {
    let mut seen = Vec::new();
    let sol = Solver::new()
        .on_iteration(|it| {
            seen.push(it.iter);
            it.iter < 2
        })
        .solve(&Hs071::default(), &start())
        .unwrap();
    assert_eq!(sol.status, Status::UserRequestedStop);
    assert_eq!(sol.stop, Some(StopReason::Callback));
    assert_eq!(sol.iterations, 2);
    assert_eq!(seen, vec![0, 1, 2]);
}

#[test]
fn deadline_and_cancel_stop_the_solve() {
    let slow = Hs071 {
        slow: Some(Duration::from_millis(20)),
        ..Default::default()
    };
    let t0 = Instant::now();
    let sol = Solver::new()
        .deadline(t0 + Duration::from_millis(50))
        .solve(&slow, &start())
        .unwrap();
    assert_eq!(sol.status, Status::UserRequestedStop);
    assert_eq!(sol.stop, Some(StopReason::Deadline));

    let flag = Arc::new(AtomicBool::new(true));
    let sol = Solver::new()
        .cancel_flag(flag.clone())
        .solve(&Hs071::default(), &start())
        .unwrap();
    assert_eq!(sol.stop, Some(StopReason::Cancelled));
    assert_eq!(sol.iterations, 0);
    flag.store(false, Ordering::Relaxed);
    let sol = Solver::new()
        .cancel_flag(flag)
        .solve(&Hs071::default(), &start())
        .unwrap();
    assert_hs071_optimum(&sol);
}

#[test]
fn bad_options_are_rejected_with_ipopts_message() {
    match Solver::new()
        .num_option("no_such_option", 1.0)
        .solve(&Hs071::default(), &start())
    {
        Err(SolveError::InvalidOption { name, message, .. }) => {
            assert_eq!(name, "no_such_option");
            assert!(message.contains("no_such_option"), "{message}");
        }
        other => panic!("expected InvalidOption, got {other:?}"),
    }
    match Solver::new()
        .str_option("mu_strategy", "psychic")
        .solve(&Hs071::default(), &start())
    {
        Err(SolveError::InvalidOption { name, value, .. }) => {
            assert_eq!((name.as_str(), value.as_str()), ("mu_strategy", "psychic"));
        }
        other => panic!("expected InvalidOption, got {other:?}"),
    }
    let short = StartingPoint::primal(vec![1.0; 3]);
    assert!(matches!(
        Solver::new().solve(&Hs071::default(), &short),
        Err(SolveError::Dimension {
            what: "x0",
            expected: 4,
            got: 3
        })
    ));
}

#[test]
fn two_threads_solving_at_once_both_get_the_optimum() {
    // Without the process-wide lock this crashes Ipopt 3.11 + MUMPS.
    let handles: Vec<_> = (0..2)
        .map(|_| {
            std::thread::spawn(|| {
                (0..5)
                    .map(|_| {
                        Solver::new()
                            .solve(&Hs071::default(), &start())
                            .map(|s| (s.status, s.objective, s.x))
                    })
                    .collect::<Vec<_>>()
            })
        })
        .collect();
    for h in handles {
        for r in h.join().unwrap() {
            let (status, f, x) = r.unwrap();
            assert_eq!(status, Status::SolveSucceeded);
            assert!((f - 17.014_017_3).abs() < 1e-6);
            assert!((x[1] - 4.743).abs() < 1e-3);
        }
    }
}

#[test]
fn both_linear_solvers_reach_the_optimum_alike() {
    if let Some(why) = ipopt_ffi::LinearSolver::Ldl.unavailable() {
        eprintln!("skipped: our LDLᵀ is not available: {why}");
        return;
    }
    let mut runs = Vec::new();
    for ls in ipopt_ffi::LinearSolver::ALL {
        let sol = Solver::new()
            .linear_solver(ls)
            .solve(&Hs071::default(), &start())
            .unwrap();
        assert_hs071_optimum(&sol);
        assert_eq!(sol.stop, None, "{ls}");
        runs.push((ls, sol.iterations, sol.objective));
    }
    let (a, b) = (runs[0], runs[1]);
    assert!(a.1.abs_diff(b.1) <= 2, "iterations differ: {runs:?}");
    assert!((a.2 - b.2).abs() <= 1e-9 * a.2.abs(), "{runs:?}");
}

#[test]
fn nan_or_panic_in_our_linear_solver_ends_the_solve_with_its_reason() {
    if !ipopt_ffi::LinearSolver::Ldl.reports_own_failures() {
        eprintln!("skipped: our LDLᵀ's failures are not reported to the solve here (a library without tactool-hsl's hooks: LinearSolver::reports_own_failures)");
        return;
    }
    let p = Hs071 {
        nan_hessian: true,
        ..Hs071::default()
    };
    let sol = Solver::new()
        .linear_solver(ipopt_ffi::LinearSolver::Ldl)
        .solve(&p, &start())
        .unwrap();
    assert!(!sol.status.is_success(), "{:?}", sol.status);
    match &sol.stop {
        Some(StopReason::LinearSolver(m)) => assert!(m.contains("not finite"), "{m}"),
        other => panic!("stop = {other:?}"),
    }
    // The panic is a test hook (`.ci/run` runs this with `--features test-hooks`).
    #[cfg(feature = "test-hooks")]
    {
        let sol = Solver::new()
            .linear_solver(ipopt_ffi::LinearSolver::Ldl)
            .inject_linear_solver_panic()
            .solve(&Hs071::default(), &start())
            .unwrap();
        match &sol.stop {
            Some(StopReason::LinearSolver(m)) => assert!(m.contains("injected fault"), "{m}"),
            other => panic!("stop = {other:?}"),
        }
    }
    // The process is fine and the next solve succeeds.
    assert_hs071_optimum(&Solver::new().solve(&Hs071::default(), &start()).unwrap());
}
