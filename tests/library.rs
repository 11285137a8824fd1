//! The library: 4 objects x 3 tools x 3 surfaces that plan with R1's task
//! (goal 15°), each plan checked by the independent residuals.
mod common;
use tactool::model::plan::plan;
use tactool::model::{Outcome, Scenario, SolveOptions};

#[test]
fn library_combinations_plan() {
    let objects = ["box", "trapezoid", "heavy_box", "bottom_heavy"];
    let tools = ["stick", "short_stick", "spatula"];
    let surfaces = ["wood", "rubber_mat", "cardboard"];
    let mut objectives = Vec::new();
    for o in objects {
        for t in tools {
            for s in surfaces {
                let sc = Scenario::r1()
                    .unwrap()
                    .with_goal_deg(15.0)
                    .unwrap()
                    .with_parts(Some(o), Some(t), Some(s))
                    .unwrap();
                let r = plan(&sc, &SolveOptions::default()).unwrap().report;
                assert_eq!(
                    r.outcome,
                    Outcome::Solved,
                    "{o}/{t}/{s}: {}",
                    r.ipopt_status
                );
                let res = common::residuals(&sc, &r.trajectory, sc.start, Some(sc.goal));
                assert!(res.max_eq <= 1e-6 && res.min_ineq >= -1e-6, "{o}/{t}/{s}");
                objectives.push(r.objective);
            }
        }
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
