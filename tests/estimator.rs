//! The tactile estimator on histories built from MODEL.md's kinematics.
use tactool::estimator::{estimate, EstimatorConfig, Observation};
use tactool::model::plan::plan;
use tactool::model::transcription::kinematics;
use tactool::model::{Scenario, SolveOptions, Trajectory};

/// What the robot would report along a trajectory with sticking contacts:
/// the gripper at p_S, and the pads' θ_S = θ_T - θ_G - δ.
fn history(sc: &Scenario, t: &Trajectory, knots: std::ops::Range<usize>) -> Vec<Observation> {
    let delta = sc.start[1] - sc.start[2];
    knots
        .map(|k| Observation {
            p_s: kinematics(sc, t.state(k)).p_s,
            theta_g: t.theta_g[k],
            theta_s: t.theta_t[k] - t.theta_g[k] - delta,
        })
        .collect()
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
    if !ipopt_ffi::LinearSolver::Ldl.is_available() {
        eprintln!("skipped: our LDLᵀ needs LSL_setMA27 (Ipopt 3.11); this Ipopt has none");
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
