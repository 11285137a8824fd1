//! The mass estimator (docs/MODEL.md, X5) against R1's statics solved here
//! by hand, not by the model's code: the wrench a gripper applies to hold
//! the object at an angle, for a known mass, must give that mass back.
use tactool::estimator::{mass_sample, MassConfig, MassEstimator};
use tactool::model::Scenario;

const G: f64 = 9.81;
const M_T: f64 = 0.05;

fn rot(a: f64, v: [f64; 2]) -> [f64; 2] {
    [
        a.cos() * v[0] - a.sin() * v[1],
        a.sin() * v[0] + a.cos() * v[1],
    ]
}

/// The gripper's force on the tool (W) holding R1's box of mass `m` at
/// θ_O with the tool at θ_T: E3 (the object's moment about A) and E6 (the
/// tool's about S) fix the tool's force on the object F; E4, E5 then give
/// F_G = F − G_T = F + (0, m_T g). R1: ^O r_B = (0.06, 0.12),
/// ^O r_O = (0.03, 0.06), ^T r_B = (0, 0.18), ^T r_T = (0, 0.08), A at 0.
fn holding_wrench(m: f64, theta_o: f64, theta_t: f64) -> [f64; 2] {
    let r_b = rot(theta_o, [0.06, 0.12]);
    let p_o = rot(theta_o, [0.03, 0.06]);
    let p_s = {
        let t = rot(theta_t, [0.0, 0.18]);
        [r_b[0] - t[0], r_b[1] - t[1]]
    };
    let d = [r_b[0] - p_s[0], r_b[1] - p_s[1]];
    let e = rot(theta_t, [0.0, 0.08]);
    // E3: r_B × F = m g p_O,x;  E6: d × F = −m_T g e_x.
    let (a11, a12, b1) = (-r_b[1], r_b[0], m * G * p_o[0]);
    let (a21, a22, b2) = (-d[1], d[0], -M_T * G * e[0]);
    let det = a11 * a22 - a12 * a21;
    let f = [(b1 * a22 - a12 * b2) / det, (a11 * b2 - b1 * a21) / det];
    [f[0], f[1] + M_T * G]
}

#[test]
fn a_known_wrench_gives_the_known_mass_within_2_percent() {
    let sc = Scenario::r1().unwrap();
    for m in [0.05, 0.1, 0.3] {
        let mut est = MassEstimator::new(MassConfig::default());
        let mut last = None;
        for k in 0..12 {
            let (theta_o, theta_t) = (
                (2.0 + k as f64).to_radians(),
                (135.0 - k as f64).to_radians(),
            );
            // The tool's angle shapes the wrench, not the estimate.
            last = est.update(
                &sc,
                Some(theta_o),
                Some(holding_wrench(m, theta_o, theta_t)),
            );
        }
        let e = last.expect("an estimate");
        assert!((e.kg - m).abs() <= 0.02 * m, "{} kg for {m} kg", e.kg);
        assert!(e.confident && e.samples == 12, "{e:?}");
    }
}

/// By hand at θ_O = 0: B at (0.06, 0.12),
/// the centre of mass 0.03 m right of A. A force F_TO = (−0.5, 0) on the
/// box at B turns it about A by 0.12 × 0.5 = 0.06 N m, which holds
/// m g 0.03: m = 0.06 / (9.81 × 0.03) = 0.2039 kg. The gripper then pulls
/// F_G = F_TO − G_T = (−0.5, m_T g).
#[test]
fn one_sample_by_hand() {
    let sc = Scenario::r1().unwrap();
    let m = mass_sample(&sc, 0.0, [-0.5, M_T * G], 1e-3).expect("observable");
    assert!((m - 0.06 / (G * 0.03)).abs() < 1e-9, "{m}");
}

/// Not observable: the object on its face (it has not turned), and the
/// centre of mass over A (R1's balance angle, atan(0.03 / 0.06) = 26.57°).
#[test]
fn no_sample_on_the_face_or_at_the_balance_angle() {
    let sc = Scenario::r1().unwrap();
    let mut est = MassEstimator::new(MassConfig::default());
    let flat = 0.3f64.to_radians();
    assert!(est.update(&sc, Some(flat), Some([0.1, 1.0])).is_none());
    let balance = 0.5f64.atan();
    assert!(mass_sample(&sc, balance, [0.1, 1.0], MassConfig::default().min_arm).is_none());
    // Without a wrench, or an invalid estimate, nothing either.
    let turned = 5f64.to_radians();
    assert!(est.update(&sc, Some(turned), None).is_none());
    assert!(est.update(&sc, None, Some([0.1, 1.0])).is_none());
}

/// A 0.3 s push (3 of 20 samples) moves the median, not the estimate.
#[test]
fn a_short_push_does_not_move_the_estimate() {
    let sc = Scenario::r1().unwrap();
    let mut est = MassEstimator::new(MassConfig::default());
    let mut last = None;
    for k in 0..20 {
        let (o, t) = ((3.0 + 0.25 * k as f64).to_radians(), 135f64.to_radians());
        let push = if (8..11).contains(&k) { 3.0 } else { 1.0 };
        let w = holding_wrench(0.1 * push, o, t);
        last = est.update(&sc, Some(o), Some(w));
    }
    let e = last.unwrap();
    assert!((e.kg - 0.1).abs() < 1e-3, "{e:?}");
}
