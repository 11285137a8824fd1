//! The library: 4 objects x 3 tools x 3 surfaces that plan with R1's task
//! (goal 15°), each plan checked by the independent residuals.
mod common;
use tactool::model::plan::plan;
use tactool::model::{Outcome, SolveOptions};

#[test]
fn library_combinations_plan() {
    let mut objectives = Vec::new();
    for (name, sc) in common::library_scenarios() {
        let r = plan(&sc, &SolveOptions::default()).unwrap().report;
        assert_eq!(r.outcome, Outcome::Solved, "{name}: {}", r.ipopt_status);
        let res = common::residuals(&sc, &r.trajectory, sc.start, Some(sc.goal));
        assert!(res.max_eq <= 1e-6 && res.min_ineq >= -1e-6, "{name}");
        objectives.push(r.objective);
    }
    // Every object-tool pair is a different problem (the surfaces change
    // feasibility margins; on these objects their cones are not active).
    objectives.sort_by(f64::total_cmp);
    objectives.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    assert!(
        objectives.len() >= 12,
        "only {} distinct optima",
        objectives.len()
    );
}
