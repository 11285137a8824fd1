//! PlanTrajectory on R1, checked by the independent residuals of common/.
mod common;
use std::process::Command;
use tactool::model::plan::plan;
use tactool::model::scenario::vertex_cone;
use tactool::model::transcription::statics_forces;
use tactool::model::{Outcome, Scenario, SolveOptions};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tactool"))
}

#[test]
fn r1_plan_is_optimal_and_feasible() {
    let sc = Scenario::r1().unwrap();
    let p = plan(&sc, &SolveOptions::default()).unwrap();
    let r = &p.report;
    assert_eq!(r.outcome, Outcome::Solved);
    assert_eq!(r.ipopt_status.name(), "Solve_Succeeded");
    let t = &r.trajectory;
    assert_eq!(t.theta_o.len(), 161);
    // The independent implementation of MODEL.md finds 3.4562 (given to 4
    // decimals, so agreement is to half a unit of the last digit).
    assert!(
        (r.objective - 3.4562).abs() <= 5e-5,
        "objective {}",
        r.objective
    );
    // The reported objective is the MODEL.md objective of the returned trajectory.
    let j = common::plan_objective(&sc, t);
    assert!(
        (j - r.objective).abs() <= 1e-9 * j,
        "{j} vs {}",
        r.objective
    );
    let res = common::residuals(&sc, t, sc.start.to_array(), Some(sc.goal));
    assert!(res.max_eq <= 1e-6, "equality residual {}", res.max_eq);
    assert!(
        res.min_ineq >= -1e-6,
        "inequality residual {}",
        res.min_ineq
    );
}

#[test]
fn plan_json_from_the_cli() {
    let out = bin().args(["plan", "--json"]).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "solved");
    assert_eq!(v["ipopt_status"], "Solve_Succeeded");
    assert!(v["iterations"].as_u64().unwrap() > 0);
    assert!((v["objective"].as_f64().unwrap() - 3.4562).abs() <= 5e-5);
    assert!(v["solve_ms"].as_f64().unwrap() > 0.0);
    let tr = &v["trajectory"];
    for key in ["theta_o", "theta_t", "theta_g", "w_g", "w_e", "w_to"] {
        assert_eq!(tr[key].as_array().unwrap().len(), 161, "{key}");
    }
    assert_eq!(tr["w_g"][0].as_array().unwrap().len(), 2);
    // Angles in radians: θ_T starts at 135°.
    assert!((tr["theta_t"][0].as_f64().unwrap() - 135f64.to_radians()).abs() < 1e-12);
}

#[test]
fn short_horizon_is_infeasible_and_says_so() {
    let out = bin()
        .args(["plan", "--horizon", "40", "--json"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "infeasible");
    assert_eq!(v["ipopt_status"], "Infeasible_Problem_Detected");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("infeasible") && err.contains("80 knots"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one-line reason: {err}");
}

#[test]
fn initial_guess_forces_are_in_equilibrium() {
    let sc = Scenario::r1().unwrap();
    for deg in [0.0, 7.5, 20.0] {
        let th = [f64::to_radians(deg), sc.start.theta_t, sc.start.theta_g];
        let [w_g, w_e, w_to] = statics_forces(&sc, th.into()).unwrap();
        for e in common::statics(&sc, th, w_g, w_e, w_to) {
            assert!(e.abs() < 1e-12, "residual {e} at {deg}°");
        }
    }
}

#[test]
fn vertex_cone_is_derived_from_the_polygon() {
    // R1: the top-right corner of a rectangle. The inward bisector is
    // -(1, 1)/√2, i.e. the y-axis of a frame at 135°; half-angle 45°, ρ = 1.
    let sc = Scenario::r1().unwrap();
    let (phi, rho) = vertex_cone(&sc.object.polygon, 2);
    assert!((phi.to_degrees() - 135.0).abs() < 1e-9 && (rho - 1.0).abs() < 1e-12);
    // A parallelogram's 120° vertex: the outward normals of its edges point
    // at 30° and 90°, 60° apart; the cone's half-angle is 30°, ρ = tan 30°.
    let poly = [
        [0.0, 0.0],
        [1.0, 0.0],
        [1.0 - 0.5, 3f64.sqrt() / 2.0],
        [-0.5, 3f64.sqrt() / 2.0],
    ];
    let (_, rho) = vertex_cone(&poly, 2);
    assert!((rho - 30f64.to_radians().tan()).abs() < 1e-12, "ρ = {rho}");
}

#[test]
fn plan_out_writes_csv_and_plots() {
    let dir = std::env::temp_dir().join(format!("tactool-plan-out-{}", std::process::id()));
    let out = bin()
        .args(["plan", "--json", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 161);
    let last: Vec<f64> = rows[160].split(',').map(|s| s.parse().unwrap()).collect();
    assert!((last[2] - v["trajectory"]["theta_o"][160].as_f64().unwrap()).abs() < 1e-12);
    for stem in ["angles", "forces", "cone_margins", "scene"] {
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png");
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.contains("<svg") && svg.contains("<text"),
            "{stem}.svg has no text"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
