//! Our LDLᵀ (`ldl`) against Debian's MUMPS on the project's problems: the same
//! status, objectives within 1e-7 relative, iterations within ±2, and the
//! `ldl` solutions checked by the independent residuals of `tests/common`.
mod common;
use ipopt_ffi::LinearSolver;
use tactool::model::mpc::run_cases;
use tactool::model::plan::plan;
use tactool::model::{Report, Scenario, SolveOptions};

fn opts(ls: LinearSolver) -> SolveOptions {
    SolveOptions {
        linear_solver: ls,
        ..SolveOptions::default()
    }
}

fn assert_alike(what: &str, mumps: &Report, ldl: &Report) {
    assert_eq!(mumps.ipopt_status, ldl.ipopt_status, "{what}: status");
    let rel = (mumps.objective - ldl.objective).abs() / mumps.objective.abs().max(1e-12);
    assert!(
        rel <= 1e-7,
        "{what}: objective {} (mumps) vs {} (ldl)",
        mumps.objective,
        ldl.objective
    );
    assert!(
        mumps.iterations.abs_diff(ldl.iterations) <= 2,
        "{what}: iterations {} (mumps) vs {} (ldl)",
        mumps.iterations,
        ldl.iterations
    );
}

#[test]
fn r1_m1_m2_match_mumps() {
    if !common::ldl_or_skip("both solvers alike") {
        return;
    }
    let sc = Scenario::r1().unwrap();
    let [mumps, ldl] = LinearSolver::ALL.map(|ls| {
        let p = plan(&sc, &opts(ls)).unwrap().report;
        let cases = run_cases(
            &sc,
            &p.trajectory,
            &p.x,
            20,
            10f64.to_radians(),
            10,
            &opts(ls),
        )
        .unwrap();
        (p, cases)
    });
    assert_alike("R1", &mumps.0, &ldl.0);
    let res = common::residuals(&sc, &ldl.0.trajectory, sc.start, Some(sc.goal));
    assert!(res.max_eq <= 1e-6 && res.min_ineq >= -1e-6, "R1 residuals");
    assert_alike("M1", &mumps.1.m1, &ldl.1.m1);
    for (i, (a, b)) in mumps.1.m2.iter().zip(&ldl.1.m2).enumerate() {
        assert_alike(&format!("M2 step {}", i + 1), a, b);
    }
}

#[test]
fn library_combinations_match_mumps() {
    if !common::ldl_or_skip("both solvers alike") {
        return;
    }
    for (name, sc) in common::library_scenarios() {
        let [mumps, ldl] = LinearSolver::ALL.map(|ls| plan(&sc, &opts(ls)).unwrap().report);
        assert_alike(&name, &mumps, &ldl);
    }
}

#[test]
fn infeasible_plan_is_infeasible_with_both() {
    if !common::ldl_or_skip("both solvers alike") {
        return;
    }
    let sc = Scenario::r1().unwrap().with_horizon(40).unwrap();
    let [mumps, ldl] = LinearSolver::ALL.map(|ls| plan(&sc, &opts(ls)).unwrap().report);
    assert_eq!(mumps.outcome, ldl.outcome);
    assert_eq!(ldl.ipopt_status.name(), "Infeasible_Problem_Detected");
}
