//! The judge: did an episode succeed, by the robot's ground truth?
use crate::sim::Truth;

/// Success: θ_O within 2° of the goal at the end, contact B never lost
/// longer than the allowed time after it was first made, A never moving
/// more than 5 mm from where it rests (sliding along the table, or lifted
/// off it).
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub success: bool,
    /// Which contact failed and when, or the final angle's miss.
    pub failure: Option<String>,
    /// The same, as data.
    pub cause: Option<Cause>,
    pub final_theta_o: f64,
}

/// Why an episode failed, as data: what failed and when (the paper's
/// failure is a broken contact: B lost, or A sliding or lifted).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Cause {
    pub kind: CauseKind,
    /// The contact that broke ("A" or "B"; `None` for the other kinds).
    pub contact: Option<&'static str>,
    /// When (s; the contact-loss or slide time), `None` when it has none.
    pub t: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(into = "&'static str")]
pub enum CauseKind {
    /// Contact B lost for longer than allowed after it was made.
    BLost,
    /// Contact B never made.
    BNeverMade,
    /// Contact A slid along the table.
    ASlid,
    /// Contact A broken: the vertex lifted off the table (the object rocked
    /// onto another vertex, or was thrown), more than it slid.
    ALifted,
    /// The contacts held but θ_O ended away from the goal.
    Goal,
    /// The loop stopped early: the robot's clock jumped or stalled.
    RobotClock,
    /// The loop stopped early: the robot did not answer in time, or failed.
    RobotLost,
    /// The loop stopped early: the planner was unreachable for longer
    /// than `safety.planner_lost_ms`.
    PlannerLost,
    /// No ground truth to judge by.
    NotJudged,
}

impl CauseKind {
    /// Every kind (what `bench paper` reads back from a child's JSON).
    pub const ALL: [Self; 9] = [
        Self::BLost,
        Self::BNeverMade,
        Self::ASlid,
        Self::ALifted,
        Self::Goal,
        Self::RobotClock,
        Self::RobotLost,
        Self::PlannerLost,
        Self::NotJudged,
    ];

    /// Its name in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Self::BLost => "b_lost",
            Self::BNeverMade => "b_never_made",
            Self::ASlid => "a_slid",
            Self::ALifted => "a_lifted",
            Self::Goal => "goal",
            Self::RobotClock => "robot_clock",
            Self::RobotLost => "robot_lost",
            Self::PlannerLost => "planner_lost",
            Self::NotJudged => "not_judged",
        }
    }
}

impl From<CauseKind> for &'static str {
    fn from(k: CauseKind) -> Self {
        k.name()
    }
}

impl Cause {
    pub fn new(kind: CauseKind, t: Option<f64>) -> Self {
        let contact = match kind {
            CauseKind::BLost | CauseKind::BNeverMade => Some("B"),
            CauseKind::ASlid | CauseKind::ALifted => Some("A"),
            _ => None,
        };
        Self { kind, contact, t }
    }
}

/// How far contact A may slide, and B's contact point may lie from the
/// vertex, and still count (m).
const SLIDE: f64 = 5e-3;
/// How far from the goal θ_O may end (rad).
const GOAL_TOLERANCE_DEG: f64 = 2.0;

/// Why A failed, once it moved past [`SLIDE`]: it slid along the table, or
/// it lifted off it, whichever is the larger part of the move.
fn a_moved(t: &Truth) -> (Cause, String) {
    let up = t.lift_a.max(0.0);
    let along = (t.slide_a.powi(2) - up.powi(2)).max(0.0).sqrt();
    if up > along {
        (
            Cause::new(CauseKind::ALifted, Some(t.t)),
            format!(
                "contact A lost at t = {:.2} s: the vertex {:.1} mm off the table ({:.1} mm along it)",
                t.t,
                up * 1e3,
                along * 1e3
            ),
        )
    } else {
        (
            Cause::new(CauseKind::ASlid, Some(t.t)),
            format!(
                "contact A slid {:.1} mm at t = {:.2} s",
                t.slide_a * 1e3,
                t.t
            ),
        )
    }
}

impl Verdict {
    fn fail(cause: Cause, why: String, final_theta_o: f64) -> Self {
        Self {
            success: false,
            failure: Some(why),
            cause: Some(cause),
            final_theta_o,
        }
    }

    /// A robot without ground truth (hardware) is not judged.
    pub fn not_judged() -> Self {
        Self::fail(
            Cause::new(CauseKind::NotJudged, None),
            "not judged: the robot reports no ground truth".into(),
            f64::NAN,
        )
    }

    /// Judges the ground truth `truth` of an episode towards `goal`; B may be
    /// lost for at most `max_b_loss` seconds at a time.
    pub fn judge(goal: f64, truth: &[Truth], max_b_loss: f64) -> Self {
        if truth.is_empty() {
            return Self::not_judged();
        }
        let final_theta_o = truth.last().map_or(f64::NAN, |t| t.theta_o);
        // B is touched when the tool touches the object within 5 mm of the
        // vertex (nominal runs stay within 2 mm); the tool's face elsewhere
        // on the object is no contact B. Before B is first touched the tool
        // is approaching (after a slip in the grasp it starts off B): no loss.
        let at_b = |t: &Truth| t.contact_b && t.slide_b < SLIDE;
        let Some(first) = truth.iter().position(at_b) else {
            let closest = truth
                .iter()
                .map(|t| t.slide_b)
                .fold(f64::INFINITY, f64::min);
            return Self::fail(
                Cause::new(CauseKind::BNeverMade, None),
                format!(
                    "contact B never made (the tool's face came within {:.1} mm of B)",
                    closest * 1e3
                ),
                final_theta_o,
            );
        };
        let mut lost_since: Option<f64> = None;
        for (i, t) in truth.iter().enumerate() {
            if t.slide_a > SLIDE {
                let (cause, why) = a_moved(t);
                return Self::fail(cause, why, final_theta_o);
            }
            match (at_b(t) || i < first, lost_since) {
                (false, None) => lost_since = Some(t.t),
                (false, Some(s)) if t.t - s > max_b_loss => {
                    return Self::fail(
                        Cause::new(CauseKind::BLost, Some(s)),
                        format!("contact B lost at t = {s:.2} s for over {max_b_loss} s"),
                        final_theta_o,
                    );
                }
                (true, _) => lost_since = None,
                _ => {}
            }
        }
        let miss = (final_theta_o - goal).abs();
        if miss > GOAL_TOLERANCE_DEG.to_radians() {
            return Self::fail(
                Cause::new(CauseKind::Goal, None),
                format!(
                    "θ_O ended at {:.2}°, {:.2}° from the goal",
                    final_theta_o.to_degrees(),
                    miss.to_degrees()
                ),
                final_theta_o,
            );
        }
        Self {
            success: true,
            failure: None,
            cause: None,
            final_theta_o,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A truth sample every 10 ms: B touched at the vertex unless `off_b`.
    fn sample(t: f64, theta_o_deg: f64, off_b: bool, slide_a: f64) -> Truth {
        Truth {
            t,
            theta_o: theta_o_deg.to_radians(),
            contact_b: !off_b,
            slide_b: if off_b { 0.02 } else { 0.001 },
            slide_a,
            ..Truth::default()
        }
    }

    fn run(f: impl Fn(f64) -> Truth) -> Vec<Truth> {
        (0..=1000).map(|i| f(i as f64 * 0.01)).collect()
    }

    const GOAL: f64 = 20.0;

    #[test]
    fn a_clean_run_to_the_goal_succeeds() {
        let v = Verdict::judge(
            GOAL.to_radians(),
            &run(|t| sample(t, 2.0 * t, false, 0.0)),
            0.3,
        );
        assert_eq!(v.failure, None);
        assert!(v.success);
        assert!((v.final_theta_o - 20f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn ending_more_than_two_degrees_short_fails() {
        // 17.9° at the end: 2.1° short.
        let v = Verdict::judge(
            GOAL.to_radians(),
            &run(|t| sample(t, 1.79 * t, false, 0.0)),
            0.3,
        );
        assert!(!v.success);
        assert!(v.failure.unwrap().contains("from the goal"));
        // 18.1°: 1.9° short, inside the tolerance.
        let v = Verdict::judge(
            GOAL.to_radians(),
            &run(|t| sample(t, 1.81 * t, false, 0.0)),
            0.3,
        );
        assert!(v.success, "{:?}", v.failure);
    }

    #[test]
    fn losing_b_longer_than_allowed_fails_with_when() {
        // Off B from 4.00 s to 4.50 s (0.5 s > 0.3 s).
        let truth = run(|t| sample(t, 2.0 * t, (4.0..4.5).contains(&t), 0.0));
        let v = Verdict::judge(GOAL.to_radians(), &truth, 0.3);
        assert!(!v.success);
        let why = v.failure.unwrap();
        assert!(why.contains("contact B lost at t = 4.00 s"), "{why}");
        let c = v.cause.unwrap();
        assert_eq!((c.kind, c.contact), (CauseKind::BLost, Some("B")));
        assert!((c.t.unwrap() - 4.0).abs() < 1e-9);
        // A 0.2 s loss is tolerated.
        let truth = run(|t| sample(t, 2.0 * t, (4.0..4.2).contains(&t), 0.0));
        assert!(Verdict::judge(GOAL.to_radians(), &truth, 0.3).success);
    }

    #[test]
    fn the_approach_before_b_is_first_touched_is_no_loss() {
        let truth = run(|t| sample(t, 2.0 * t, t < 1.0, 0.0));
        assert!(Verdict::judge(GOAL.to_radians(), &truth, 0.3).success);
        let never = run(|t| sample(t, 0.0, true, 0.0));
        let v = Verdict::judge(GOAL.to_radians(), &never, 0.3);
        assert!(v
            .failure
            .unwrap()
            .contains("never made (the tool's face came within 20.0 mm"));
    }

    #[test]
    fn a_sliding_pivot_fails_first() {
        let truth = run(|t| sample(t, 2.0 * t, false, if t > 3.005 { 0.006 } else { 0.0 }));
        let v = Verdict::judge(GOAL.to_radians(), &truth, 0.3);
        let c = v.cause.unwrap();
        assert_eq!((c.kind, c.contact), (CauseKind::ASlid, Some("A")));
        assert!((c.t.unwrap() - 3.01).abs() < 1e-9);
        assert!(v
            .failure
            .unwrap()
            .starts_with("contact A slid 6.0 mm at t = 3.01 s"));
    }

    #[test]
    fn a_pivot_lifted_off_the_table_is_contact_a_lost_not_a_slide() {
        // From 3.01 s A is 6 mm up and 1 mm along: 6.08 mm from its rest,
        // past the 5 mm, mostly upwards (the object rocked onto its other
        // vertex).
        let lifted = |t: f64| {
            let mut s = sample(t, 2.0 * t, false, 0.0);
            if t > 3.005 {
                (s.slide_a, s.lift_a) = (0.006f64.hypot(0.001), 0.006);
            }
            s
        };
        let v = Verdict::judge(GOAL.to_radians(), &run(lifted), 0.3);
        let c = v.cause.unwrap();
        assert_eq!((c.kind, c.contact), (CauseKind::ALifted, Some("A")));
        assert!((c.t.unwrap() - 3.01).abs() < 1e-9);
        let why = v.failure.unwrap();
        assert!(
            why.contains(
                "contact A lost at t = 3.01 s: the vertex 6.0 mm off the table (1.0 mm along it)"
            ),
            "{why}"
        );
        // 4 mm up and 5 mm along (6.4 mm): mostly a slide.
        let slid = |t: f64| {
            let mut s = sample(t, 2.0 * t, false, 0.0);
            if t > 3.005 {
                (s.slide_a, s.lift_a) = (0.005f64.hypot(0.004), 0.004);
            }
            s
        };
        let c = Verdict::judge(GOAL.to_radians(), &run(slid), 0.3)
            .cause
            .unwrap();
        assert_eq!(c.kind, CauseKind::ASlid);
    }

    #[test]
    fn no_truth_is_not_judged() {
        let v = Verdict::judge(GOAL.to_radians(), &[], 0.3);
        assert!(!v.success && v.final_theta_o.is_nan());
    }
}
