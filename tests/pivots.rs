//! Non-convex and overhanging objects: the pivot sequence against hand
//! derivations, the hierarchical plan of the peg (every segment checked by
//! the independent residuals), a convex object through the new path, and
//! the plant's hand-over.
mod common;
use tactool::model::pivots::{segment_tracked, sequence, PivotError};
use tactool::model::plan::{hold_margin, plan, plan_segments, split_horizon};
use tactool::model::scenario::{Library, ObjectSpec};
use tactool::model::{Outcome, Scenario, SolveOptions};

fn object(name: &str) -> ObjectSpec {
    Library::embedded().unwrap().objects[name].clone()
}

fn peg(goal_deg: f64) -> Scenario {
    Scenario::r1()
        .unwrap()
        .with_goal_deg(goal_deg)
        .unwrap()
        .with_parts(Some("peg"), None, None)
        .unwrap()
}

#[test]
fn the_pegs_head_takes_over_where_its_corner_meets_the_table() {
    // Vertex 6, (-0.03, 0.004) from A, meets the table when
    // 0.004 cos θ - 0.03 sin θ = 0: θ = atan(0.004 / 0.03); it lands at
    // distance |d| = hypot(0.03, 0.004) left of A.
    let seq = sequence(&object("peg"), 0.0, 15f64.to_radians()).unwrap();
    let h = (0.004f64 / 0.03).atan();
    assert_eq!(seq.len(), 2, "{seq:?}");
    assert_eq!((seq[0].vertex, seq[1].vertex), (0, 6));
    assert!((seq[0].to - h).abs() < 1e-12 && (seq[1].from - h).abs() < 1e-12);
    assert!((seq[1].to - 15f64.to_radians()).abs() < 1e-15);
    let d = 0.03f64.hypot(0.004);
    assert!(
        (seq[1].p_a[0] + d).abs() < 1e-12 && seq[1].p_a[1].abs() < 1e-12,
        "{:?}",
        seq[1].p_a
    );
}

#[test]
fn a_controller_takes_a_hand_over_early_and_goes_back_only_well_behind_it() {
    // The peg hands over at h = 7.59°; a controller switches 1.5° before it
    // and goes back only 2° behind it.
    let seq = sequence(&object("peg"), 0.0, 15f64.to_radians()).unwrap();
    let h = (0.004f64 / 0.03).atan().to_degrees();
    let at = |current: usize, deg: f64| segment_tracked(&seq, current, deg.to_radians());
    assert_eq!(at(0, h - 1.6), 0);
    assert_eq!(at(0, h - 1.4), 1);
    assert_eq!(at(0, 12.0), 1);
    // Back on an estimate that comes short of the hand-over: stays ...
    assert_eq!(at(1, h - 1.9), 1);
    // ... until it is more than 2° behind it.
    assert_eq!(at(1, h - 2.1), 0);
    assert_eq!(at(1, 12.0), 1);
}

#[test]
fn a_box_hands_over_at_a_right_angle_either_way() {
    let b = object("box"); // 0.06 x 0.12, A = vertex 0 (bottom left)
    let seq = sequence(&b, 0.0, 100f64.to_radians()).unwrap();
    // Counter-clockwise about the bottom-left corner: the top-left corner
    // (0, 0.12) reaches the table at 90°, 0.12 left of A.
    assert_eq!(seq.iter().map(|p| p.vertex).collect::<Vec<_>>(), [0, 3]);
    assert!((seq[1].from - 90f64.to_radians()).abs() < 1e-12);
    assert!((seq[1].p_a[0] + 0.12).abs() < 1e-12 && seq[1].p_a[1].abs() < 1e-12);
    // Clockwise about the bottom-right corner (at x = 0.06): the top-right
    // corner lands at -90°, 0.12 to its right.
    let right = ObjectSpec {
        pivot: 1,
        contact: 3,
        p_a: [0.06, 0.0],
        ..b.clone()
    };
    let seq = sequence(&right, 0.0, -100f64.to_radians()).unwrap();
    assert_eq!(seq.iter().map(|p| p.vertex).collect::<Vec<_>>(), [1, 2]);
    assert!((seq[1].from + 90f64.to_radians()).abs() < 1e-12);
    assert!((seq[1].p_a[0] - 0.18).abs() < 1e-12 && seq[1].p_a[1].abs() < 1e-12);
    // Below the hand-over, one segment: MODEL.md's case.
    assert_eq!(sequence(&b, 0.0, 20f64.to_radians()).unwrap().len(), 1);
}

#[test]
fn the_cylinders_next_vertex_lands_after_one_exterior_angle() {
    // A regular 12-gon on an edge: the neighbour of A meets the table after
    // 360° / 12 = 30°.
    let seq = sequence(&object("cylinder"), 0.0, 40f64.to_radians()).unwrap();
    assert_eq!(seq.iter().map(|p| p.vertex).collect::<Vec<_>>(), [0, 11]);
    // (The library's vertices are rounded to 1 µm on 18 mm sides.)
    assert!(
        (seq[1].from - 30f64.to_radians()).abs() < 1e-4,
        "{}",
        seq[1].from.to_degrees()
    );
}

#[test]
fn turning_into_the_table_or_starting_below_it_is_refused() {
    let b = object("box");
    // Clockwise about the bottom-left corner: the bottom-right one is on
    // the table on that side.
    assert!(matches!(
        sequence(&b, 0.0, -5f64.to_radians()),
        Err(PivotError::Blocked {
            vertex: 1,
            pivot: 0,
            ..
        })
    ));
    let below = ObjectSpec {
        polygon: vec![[0.0, 0.0], [0.06, -0.01], [0.06, 0.12], [0.0, 0.12]],
        ..b
    };
    assert!(matches!(
        sequence(&below, 0.0, 5f64.to_radians()),
        Err(PivotError::BelowTable { vertex: 1, .. })
    ));
}

#[test]
fn the_peg_plans_segment_by_segment_and_each_segment_holds() {
    let sc = peg(15.0);
    let p = plan(&sc, &SolveOptions::default()).unwrap();
    assert_eq!(p.report.outcome, Outcome::Solved, "{:?}", p.reason);
    let t = &p.report.trajectory;
    assert_eq!(t.knots(), sc.horizon + 1);
    let n = split_horizon(&sc);
    assert_eq!(n.iter().sum::<usize>(), sc.horizon);
    let h = sc.pivots()[1].from;
    // The knots carry their pivot: vertex 0 up to the hand-over knot, 6 after.
    assert!(p.pivot[..=n[0]].iter().all(|&v| v == 0));
    assert!(p.pivot[n[0] + 1..].iter().all(|&v| v == 6));
    // Each segment is MODEL.md's problem about its own pivot: the
    // independent residuals on its knots (the hand-over knot is the end of
    // one and the start of the next, with the first one's forces).
    let mut k0 = 0;
    for (i, &ni) in n.iter().enumerate() {
        let seg = sc.segment(i, t.state(k0), ni).unwrap();
        let mut part = t.clone();
        for v in [&mut part.theta_o, &mut part.theta_t, &mut part.theta_g] {
            *v = v[k0..=k0 + ni].to_vec();
        }
        for f in [&mut part.w_g, &mut part.w_e, &mut part.w_to] {
            *f = f[k0..=k0 + ni].to_vec();
        }
        // Segment 2's knot 0 is the hand-over knot: its forces there are
        // the other pivot's; check its statics from knot 1 on.
        let from = usize::from(i > 0);
        let mut tail = part.clone();
        for v in [&mut tail.theta_o, &mut tail.theta_t, &mut tail.theta_g] {
            *v = v[from..].to_vec();
        }
        for f in [&mut tail.w_g, &mut tail.w_e, &mut tail.w_to] {
            *f = f[from..].to_vec();
        }
        let goal = sc.pivots()[i].to;
        let res = common::residuals(&seg, &tail, tail.state(0), Some(goal));
        assert!(
            res.max_eq <= 1e-6 && res.min_ineq >= -1e-6,
            "segment {i}: {} {}",
            res.max_eq,
            res.min_ineq
        );
        k0 += ni;
    }
    // Continuous at the hand-over, where both pivots hold the bodies.
    assert!((t.theta_o[n[0]] - h).abs() < 1e-8);
    let at = t.state(n[0]);
    let after = sc.segment(1, at, n[1]).unwrap();
    assert!(
        hold_margin(&after, at) >= -1e-6,
        "{}",
        hold_margin(&after, at)
    );
    for k in 0..sc.horizon {
        for i in 0..3 {
            assert!(
                (t.state(k + 1).to_array()[i] - t.state(k).to_array()[i]).abs()
                    <= sc.rate[i] + 1e-8
            );
        }
    }
    assert!((t.theta_o[sc.horizon] - sc.goal).abs() < 1e-8);
}

#[test]
fn a_convex_object_through_the_segment_path_is_todays_plan() {
    let sc = Scenario::r1().unwrap();
    assert_eq!(sc.pivots().len(), 1);
    let opts = SolveOptions::default();
    let today = plan(&sc, &opts).unwrap().report;
    let new = plan_segments(&sc, &opts).unwrap();
    let rel = (new.report.objective - today.objective).abs() / today.objective;
    assert!(
        rel < 1e-9,
        "{} vs {}",
        new.report.objective,
        today.objective
    );
    assert_eq!(new.pivot, vec![0; sc.horizon + 1]);
    // The segment bounds θ_O to [start, goal] (R1: [-1°, 30°]); the optimum
    // does not touch them, so only the barrier's rounding differs.
    let worst = (0..=sc.horizon)
        .map(|k| (new.report.trajectory.theta_o[k] - today.trajectory.theta_o[k]).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "θ_O differs by {worst} rad");
}

#[test]
fn the_plant_hands_the_peg_over_and_the_open_loop_reaches_the_goal() {
    use tactool::daemon::{calibrated_regression, ControllerKind, InProcess};
    use tactool::paper::library::{run_combo, Combo};
    let c = Combo {
        object: "peg".into(),
        tool: "stick".into(),
        surface: "wood".into(),
    };
    let mut planner = InProcess::default();
    let reg = calibrated_regression(1).unwrap();
    let r = run_combo(
        &c,
        &[ControllerKind::Open],
        &reg,
        &mut planner,
        &SolveOptions::default(),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(r.pivots, [0, 6]);
    let open = r.open.unwrap();
    assert!(open.success, "{:?}", open.failure);
    // The plant turned the object 3° past the hand-over, A off the table:
    // the judge's "A slides" follows the active pivot (A's own drift is
    // centimetres by then).
    let e = &r.episodes[0];
    let last = e.truth.last().unwrap();
    assert!(last.theta_o > r.hand_overs_deg[0].to_radians() + 0.05);
}

#[test]
fn a_reflex_contact_vertex_is_refused_naming_the_field() {
    // The L's inner corner (vertex 4) is reflex.
    let l = ObjectSpec {
        contact: 4,
        ..object("l_shape")
    };
    let e = tactool::model::scenario::validate_object(&l)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("object.contact") && e.contains("convex vertex"),
        "{e}"
    );
    assert!(tactool::model::scenario::validate_object(&object("l_shape")).is_ok());
}
