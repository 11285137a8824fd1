//! The tactile estimator on histories built from MODEL.md's kinematics.
mod common;

use tactool::estimator::{estimate, EstimatorConfig, Observation};
use tactool::model::plan::plan;
use tactool::model::transcription::kinematics;
use tactool::model::{Scenario, SolveOptions, Trajectory};

/// What the robot would report along a trajectory with sticking contacts:
/// the gripper at p_S, and the pads' θ_S = θ_T - θ_G - δ.
fn history(sc: &Scenario, t: &Trajectory, knots: std::ops::Range<usize>) -> Vec<Observation> {
    let delta = sc.start.theta_t - sc.start.theta_g;
    knots
        .map(|k| Observation {
            p_s: kinematics(sc, t.state(k)).p_s,
            theta_g: t.theta_g[k],
            theta_s: t.theta_t[k] - t.theta_g[k] - delta,
        })
        .collect()
}

/// What the robot reports with the object at `deg` about `sc`'s pivot and
/// the tool and gripper at `sc`'s start angles (θ_S = 0), sticking.
fn at(sc: &Scenario, deg: f64) -> Observation {
    let x = [deg.to_radians(), sc.start.theta_t, sc.start.theta_g];
    Observation {
        p_s: kinematics(sc, x.into()).p_s,
        theta_g: x[2],
        theta_s: 0.0,
    }
}

fn r1_plan() -> (Scenario, Trajectory) {
    let sc = Scenario::r1().unwrap();
    let t = plan(&sc, &SolveOptions::default())
        .unwrap()
        .report
        .trajectory;
    (sc, t)
}

/// A deterministic ±1 sequence scaled to `amp` (no RNG crate needed).
fn jitter(k: usize, i: usize, amp: f64) -> f64 {
    let h = (k as u64 * 2654435761 + i as u64 * 40503).wrapping_mul(0x9E3779B97F4A7C15) >> 40;
    amp * ((h % 2001) as f64 / 1000.0 - 1.0)
}

#[test]
fn sticking_contacts_give_the_true_angle() {
    let (sc, t) = r1_plan();
    let cfg = EstimatorConfig::for_scenario(&sc);
    let e = estimate(&cfg, &history(&sc, &t, 0..81)).unwrap();
    assert!(e.valid, "{:?}", e.reason);
    for (k, th) in e.theta_o.iter().enumerate() {
        assert!(
            (th - t.theta_o[k]).abs() < 1e-5,
            "knot {k}: {th} vs {}",
            t.theta_o[k]
        );
    }
    // The pivot and radius of MODEL.md: p_A = (0, 0), r_O = |(0.06, 0.12)|.
    assert!(e.p_a[0].abs() < 1e-6 && e.p_a[1].abs() < 1e-6);
    assert!((e.r_o - 0.06f64.hypot(0.12)).abs() < 1e-6);
}

#[test]
fn noisy_gripper_positions_stay_within_a_degree() {
    // 0.3 mm of position noise on a 134 mm radius moves each angle by about
    // 0.3/134 rad = 0.13°; the bound of 1° leaves room for the fit.
    let (sc, t) = r1_plan();
    let cfg = EstimatorConfig::for_scenario(&sc);
    let mut h = history(&sc, &t, 0..81);
    for (k, o) in h.iter_mut().enumerate() {
        o.p_s[0] += jitter(k, 0, 3e-4);
        o.p_s[1] += jitter(k, 1, 3e-4);
    }
    let e = estimate(&cfg, &h).unwrap();
    assert!(e.valid, "{:?}", e.reason);
    let worst = e
        .theta_o
        .iter()
        .zip(&t.theta_o)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst.to_degrees() < 1.0,
        "worst error {}°",
        worst.to_degrees()
    );
}

#[test]
fn slipping_contacts_make_the_estimate_invalid() {
    let (sc, t) = r1_plan();
    let cfg = EstimatorConfig::for_scenario(&sc);
    // B slips: from knot 40 the tool tip slides 1 cm along its face.
    let mut h = history(&sc, &t, 0..81);
    for (k, o) in h.iter_mut().enumerate().skip(40) {
        let s = 0.01 * ((k - 40) as f64 / 40.0);
        let face = [t.theta_t[k].cos(), t.theta_t[k].sin()];
        o.p_s = [o.p_s[0] + s * face[0], o.p_s[1] + s * face[1]];
    }
    let e = estimate(&cfg, &h).unwrap();
    assert!(
        !e.valid,
        "B slid 1 cm but the estimate claims to be valid (rms {} m)",
        e.rms
    );
    // A slides: the whole object moves 1 cm to the left from knot 40.
    let mut h = history(&sc, &t, 0..81);
    for o in h.iter_mut().skip(40) {
        o.p_s[0] -= 0.01;
    }
    let e = estimate(&cfg, &h).unwrap();
    assert!(!e.valid, "A slid 1 cm but the estimate claims to be valid");
    assert!(e.reason.is_some());
}

#[test]
fn our_linear_solver_fits_as_mumps_does() {
    if !common::ldl_or_skip("the estimator with both solvers") {
        return;
    }
    // The estimator's least squares (no constraints: plain LDLᵀ, no
    // regularisation) with both KKT solvers, on a noisy history.
    let (sc, t) = r1_plan();
    let mut h = history(&sc, &t, 0..81);
    for (k, o) in h.iter_mut().enumerate() {
        o.p_s[0] += jitter(k, 0, 3e-4);
        o.p_s[1] += jitter(k, 1, 3e-4);
    }
    let [mumps, ldl] = ipopt_ffi::LinearSolver::ALL.map(|ls| {
        let cfg = EstimatorConfig {
            linear_solver: ls,
            ..EstimatorConfig::for_scenario(&sc)
        };
        estimate(&cfg, &h).unwrap()
    });
    assert_eq!(mumps.valid, ldl.valid);
    for (a, b) in mumps.theta_o.iter().zip(&ldl.theta_o) {
        assert!((a - b).abs() <= 1e-7, "{a} vs {b}");
    }
    assert!((mumps.r_o - ldl.r_o).abs() <= 1e-9 && (mumps.rms - ldl.rms).abs() <= 1e-9);
}

#[test]
fn after_a_hand_over_the_estimate_starts_from_the_new_pivots_geometry() {
    use tactool::estimator::SlidingEstimator;
    // The peg turns about vertex 0, then (from 7.59°) about its head's
    // corner, vertex 6. The estimator has followed segment 0 to 5°; the
    // plant is then at 9° on segment 1. After the switch, the first
    // observation's tip about vertex 6's resting point gives 9°.
    let sc = Scenario::r1()
        .and_then(|s| s.with_goal_deg(15.0))
        .and_then(|s| s.with_parts(Some("peg"), None, None))
        .unwrap();
    let (seg0, seg1) = (
        sc.segment_for(0, 0.0).unwrap(),
        // As the loop builds it: from the estimate (the old circle's 5°).
        sc.segment_for(1, 5f64.to_radians()).unwrap(),
    );
    let mut est = SlidingEstimator::new(EstimatorConfig::for_scenario(&seg0), 10, 0.0);
    for k in 0..=10 {
        est.update(at(&seg0, 0.5 * k as f64));
    }
    est.switch(EstimatorConfig::for_scenario(&seg1));
    let u = est.update(at(&seg1, 9.0));
    assert!(u.valid(), "{:?}", u.estimate);
    assert!(
        (u.theta_o.to_degrees() - 9.0).abs() < 0.01,
        "{}",
        u.theta_o.to_degrees()
    );
}

/// The tool loses B for a step (its tip 5 mm outside the object's circle:
/// the fit turns invalid) while the object falls back from 10° to 2°, where
/// the tip finds B again and the contacts stick. While B is touched the
/// restarted history follows the tip: valid again within two steps, at the
/// object's angle. While B is sought (the approach's rule) the restart keeps
/// the last valid 10° as its prior, which no sample near 2° fits.
#[test]
fn after_an_invalid_fit_while_touching_the_estimate_follows_the_tip_again() {
    use tactool::estimator::SlidingEstimator;
    let sc = Scenario::r1().unwrap();
    let cfg = EstimatorConfig::for_scenario(&sc);
    let at = |deg: f64| at(&sc, deg);
    // 5 mm outward from p_A at 2°: along the radius through B.
    let off = {
        let mut o = at(2.0);
        let a = 2f64.to_radians() + cfg.beta;
        o.p_s = [o.p_s[0] + 0.005 * a.cos(), o.p_s[1] + 0.005 * a.sin()];
        o
    };
    for touching in [true, false] {
        let mut est = SlidingEstimator::new(cfg.clone(), 20, 0.0);
        est.touching(touching);
        for k in 0..=40 {
            let u = est.update(at(0.25 * k as f64));
            assert!(
                u.valid(),
                "sticking at {}°: {:?}",
                0.25 * k as f64,
                u.estimate
            );
        }
        let u = est.update(off);
        assert!(!u.valid(), "B lost by 5 mm, yet valid");
        assert!(
            (u.theta_o.to_degrees() - 10.0).abs() < 0.05,
            "held: {}",
            u.theta_o.to_degrees()
        );
        let mut valid_at = None;
        for j in 0..5 {
            let deg = 2.0 + 0.25 * j as f64;
            let u = est.update(at(deg));
            if u.valid() && valid_at.is_none() {
                valid_at = Some(j);
            }
            if touching && j >= 1 {
                assert!(u.valid(), "step {j} at {deg}°: {:?}", u.estimate);
                assert!(
                    (u.theta_o.to_degrees() - deg).abs() < 0.05,
                    "{} at {deg}°",
                    u.theta_o.to_degrees()
                );
            }
        }
        if !touching {
            assert_eq!(
                valid_at, None,
                "the prior at 10° should not fit samples near 2°"
            );
        }
    }
}

/// A slide of A along the table moves B, near the top of its circle about
/// A, almost along that circle, and each sample's own θ_O,k takes that part
/// up: the fit keeps the pivot and reads the slide's share along B's turn,
/// s sin(θ_O + β) / r_O, as rotation. So a few millimetres of slide, as a
/// contact at knot 40 gives (the object knocked back from 11° to 4°, A
/// pushed 4.9 mm towards the tool, then turned on to 22.5°), leave a valid
/// estimate about 2° low (`bench/PAPER.md`, "Where ours differ"); only the
/// radial share shows in the residual, and 8 mm is caught.
#[test]
fn a_few_millimetres_of_a_sliding_along_the_table_read_as_rotation() {
    let sc = Scenario::r1().unwrap();
    let cfg = EstimatorConfig::for_scenario(&sc);
    let (beta, r_o) = (0.12f64.atan2(0.06), 0.06f64.hypot(0.12));
    let fit = |shift: f64| {
        let mut h: Vec<Observation> = (0..=44).map(|i| at(&sc, 0.25 * i as f64)).collect();
        h.extend((0..=74).map(|i| {
            let mut o = at(&sc, 4.0 + 0.25 * i as f64);
            o.p_s[0] += shift;
            o
        }));
        estimate(&cfg, &h).unwrap()
    };
    let shift = 4.9e-3;
    let e = fit(shift);
    assert!(e.valid, "{:?}", e.reason);
    let read = e.current().to_degrees() - 22.5;
    let along = -(shift * (22.5f64.to_radians() + beta).sin() / r_o).to_degrees();
    assert!((read - along).abs() < 0.15, "{read}° against {along}°");
    assert!(e.p_a[0].hypot(e.p_a[1]) < 1e-3, "pivot {:?}", e.p_a);
    assert!(!fit(8e-3).valid);
}
