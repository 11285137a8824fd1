//! What the closed loop does with the mass estimate (`estimator.mass`,
//! docs/MODEL.md X5): the scenario its MPC steps with, and, until the
//! estimate is confident, a gate on the force it commands, so that a force
//! planned for a mass the plant does not have is never sent unchecked
//! (believed 1000 g: the plan's first command, 5.8 N, threw R1's 100 g box
//! in 0.1 s).
use super::{Action, Setup, Tick};
use crate::estimator::MassConfig;
use crate::model::geometry::{add, rot_c};
use crate::model::Scenario;

/// How far the force gate has got.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// The object has not turned yet: the force may grow at
    /// `command.force_rate` from what the robot reported when tracking
    /// began, until it does.
    Probing,
    /// It turned: no more force than turned it, until the estimate is
    /// confident, or until it is back on its face (probing again).
    Measuring,
    /// Confident, but the answer in use was solved on the mass before it:
    /// its force stays within the cap until an answer solved on the
    /// estimate is applied. A loop faster than its steps gets the estimate
    /// between them: at 50 Hz the gate opened on the last step's force,
    /// planned for the believed 1000 g (4.2 N), and threw the 100 g box
    /// (`bench paper --cells mass:1.0 --rate 50`: 0 of 5).
    Confident,
    /// Confident (or nothing to gate): the MPC's force as it is.
    Open,
}

/// The mass the MPC steps with and the force gate.
pub(super) struct Adapt {
    /// The planner's scenario with the estimated mass (`None`: the
    /// planner's own, until an estimate differs from it by more than
    /// [`REPLAN_SHARE`]).
    believed: Option<Scenario>,
    phase: Phase,
    /// The largest force magnitude the gate lets through now (N).
    cap: Option<f64>,
}

/// An estimate replaces the mass the MPC steps with when it differs by
/// more than this share (a confident estimate scatters by a few per cent;
/// each replacement changes every step's problem).
const REPLAN_SHARE: f64 = 0.1;

impl Adapt {
    pub(super) fn new(s: &Setup) -> Self {
        let gated = s.control.estimator.mass && s.control.command.force_rate > 0.0;
        Self {
            believed: None,
            phase: if gated { Phase::Probing } else { Phase::Open },
            cap: None,
        }
    }

    /// Takes the tick's estimate: the MPC's mass once it is confident, and
    /// the gate's phase.
    pub(super) fn observe(&mut self, s: &Setup, tick: &Tick) {
        if !s.control.estimator.mass {
            return;
        }
        if tick.reading.wrench.is_none() {
            // Nothing measured, nothing to check the force against.
            self.phase = Phase::Open;
            return;
        }
        match tick.mass.filter(|m| m.confident) {
            Some(m) => {
                let used = self.stepped(s).object.mass;
                if (m.kg - used).abs() > REPLAN_SHARE * used {
                    match s.sc.with_object_mass(m.kg) {
                        Ok(sc) => self.believed = Some(sc),
                        Err(e) => tracing::warn!("the estimated mass is not used: {e}"),
                    }
                }
                if self.phase != Phase::Open {
                    self.phase = Phase::Confident;
                }
            }
            None if matches!(self.phase, Phase::Probing | Phase::Measuring) => {
                let turned = tick.theta_o - s.sc.start.theta_o >= MassConfig::default().min_turn;
                if tick.estimate_valid {
                    self.phase = if turned {
                        Phase::Measuring
                    } else {
                        Phase::Probing
                    };
                }
            }
            None => {}
        }
    }

    /// An MPC answer solved on an object of `mass` (kg) is applied: one on
    /// the mass the MPC now steps with opens a confident gate.
    pub(super) fn applied(&mut self, s: &Setup, mass: f64) {
        if self.phase == Phase::Confident && mass == self.stepped(s).object.mass {
            self.phase = Phase::Open;
        }
    }

    /// The scenario an MPC step from θ_O solves on pivot segment `current`
    /// (`None`: the planner's, as it is).
    pub(super) fn scenario(&self, s: &Setup, current: usize, theta_o: f64) -> Option<Scenario> {
        s.segment(self.stepped(s), current, theta_o)
            .or_else(|| self.believed.clone())
    }

    /// The scenario the MPC steps with: the planner's, or it with the
    /// estimated mass.
    fn stepped<'a>(&'a self, s: &'a Setup) -> &'a Scenario {
        self.believed.as_ref().unwrap_or(s.sc)
    }

    /// Whether integral action may add to the push: not while the gate holds
    /// the force that turned the object (it would push past it).
    pub(super) fn integrating(&self) -> bool {
        self.phase != Phase::Measuring
    }

    /// The step's action through the gate: its cap first set from the
    /// force the robot reports and a knot's rise, then raised a period's
    /// worth each step while probing. So the cap at time t into tracking is
    /// the reported force plus `force_rate` × (t + dt) at any control rate:
    /// with a period's rise first, a 50 Hz loop's first command carried a
    /// fifth of a 10 Hz loop's, and the MPC, whose forces start from the
    /// state that command left, then asked no more (believed 15 g: 0 of 5
    /// at 50 Hz against 5 of 5 at 10 Hz, `bench paper --cells mass:0.015`).
    pub(super) fn gate(&mut self, s: &Setup, tick: &Tick, a: Action) -> Action {
        let Some(measured) = tick.reading.wrench.filter(|_| self.phase != Phase::Open) else {
            return a;
        };
        let rate = s.control.command.force_rate;
        let cap = self
            .cap
            .get_or_insert_with(|| norm(measured) + rate * (s.sc.dt - s.period).max(0.0));
        if self.phase == Phase::Probing {
            *cap += rate * s.period;
        }
        self.limit(s, a)
    }

    /// `a` with its force's magnitude within the gate's cap (the gripper's
    /// position moved by the difference over the stiffness).
    pub(super) fn limit(&self, s: &Setup, a: Action) -> Action {
        let (Some(cap), false) = (self.cap, self.phase == Phase::Open) else {
            return a;
        };
        let n = norm(a.w_g);
        if n <= cap {
            return a;
        }
        let w_g = [a.w_g[0] * cap / n, a.w_g[1] * cap / n];
        let d = rot_c(a.theta_g, [w_g[0] - a.w_g[0], w_g[1] - a.w_g[1]]);
        Action {
            p_g: add(a.p_g, [d[0] / s.k_grasp, d[1] / s.k_grasp]),
            w_g,
            ..a
        }
    }
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daemon::ControllerConfig;
    use crate::estimator::{EstimatorConfig, MassEstimate, Observation};
    use crate::model::transcription::Layout;
    use crate::model::Trajectory;
    use crate::robot::Reading;
    use crate::tactile::TactileFrame;

    fn reading(wrench: Option<[f64; 2]>) -> Reading {
        Reading {
            t: 0.0,
            p_s: [0.1, 0.2],
            theta_g: 0.0,
            frame: TactileFrame {
                rest: Vec::new(),
                displacement: Vec::new(),
            },
            frame_t: 0.0,
            wrench,
            commanded: None,
            truth: None,
        }
    }

    fn tick<'a>(
        r: &'a Reading,
        e: &'a EstimatorConfig,
        theta_o: f64,
        mass: Option<MassEstimate>,
    ) -> Tick<'a> {
        Tick {
            t: 0.0,
            reading: r,
            obs: Observation {
                p_s: r.p_s,
                theta_g: 0.0,
                theta_s: 0.0,
            },
            theta_o,
            estimate_valid: true,
            estimator: e,
            segment: 0,
            mass,
            command: ([0.1, 0.2], 0.0),
            command_until: 0.0,
        }
    }

    /// A plan of one knot at rest: the gate reads none of it.
    fn one_knot() -> Trajectory {
        Trajectory {
            theta_o: vec![0.0],
            theta_t: vec![0.0],
            theta_g: vec![0.0],
            w_g: vec![[0.0; 2]],
            w_e: vec![[0.0; 2]],
            w_to: vec![[0.0; 2]],
        }
    }

    /// The default controller on `sc` at this control period (s).
    fn setup<'a>(sc: &'a Scenario, plan: &'a Trajectory, period: f64) -> Setup<'a> {
        Setup {
            sc,
            plan,
            plan_x: &[],
            layout: Layout::new(sc.horizon),
            k_grasp: 500.0,
            period,
            budget: None,
            control: ControllerConfig::default(),
        }
    }

    /// Believing 1 kg: a 5.8 N command (along +y, θ_G = 0) against a
    /// reported 0.3 N. While probing, the cap rises 1 N/s × 0.1 s a step:
    /// 0.4 N, then 0.5 N; the gripper is sent (5.8 − cap) / K less far up.
    /// Once the object turns (2°) the cap holds; a confident 100 g becomes
    /// the mass the MPC steps with, and opens the gate once an answer
    /// solved on it is applied (not one solved on the believed 1 kg).
    #[test]
    fn the_gate_probes_up_holds_once_the_object_turns_and_opens_on_an_answer_for_the_estimate() {
        let sc = Scenario::r1().unwrap().with_object_mass(1.0).unwrap();
        let plan = one_knot();
        let s = setup(&sc, &plan, 0.1);
        let e = EstimatorConfig::for_scenario(&sc);
        let r = reading(Some([0.0, 0.3]));
        let asked = Action::pivot([0.1, 0.3], 0.0, [0.0, 5.8], 0);
        let mut g = Adapt::new(&s);
        let step = |g: &mut Adapt, theta_o: f64, mass| {
            let t = tick(&r, &e, theta_o, mass);
            g.observe(&s, &t);
            g.gate(&s, &t, asked)
        };
        for want in [0.4, 0.5] {
            let a = step(&mut g, 0.0, None);
            assert!((a.w_g[1] - want).abs() < 1e-12, "{:?}", a.w_g);
            assert!((a.p_g[1] - (0.3 - (5.8 - want) / 500.0)).abs() < 1e-12);
        }
        let unsure = MassEstimate {
            kg: 0.1,
            std_error: 0.05,
            samples: 3,
            confident: false,
        };
        let a = step(&mut g, 2f64.to_radians(), Some(unsure));
        assert!((a.w_g[1] - 0.5).abs() < 1e-12, "held: {:?}", a.w_g);
        assert!(!g.integrating() && g.scenario(&s, 0, 0.0).is_none());
        let sure = MassEstimate {
            confident: true,
            ..unsure
        };
        let a = step(&mut g, 3f64.to_radians(), Some(sure));
        assert!((a.w_g[1] - 0.5).abs() < 1e-12, "still held: {:?}", a.w_g);
        let used = g.scenario(&s, 0, 0.0).expect("the estimate is used");
        assert_eq!(used.object.mass, 0.1);
        g.applied(&s, 1.0);
        let a = step(&mut g, 3f64.to_radians(), Some(sure));
        assert!(
            (a.w_g[1] - 0.5).abs() < 1e-12,
            "an answer for 1 kg: {:?}",
            a.w_g
        );
        g.applied(&s, 0.1);
        let a = step(&mut g, 3f64.to_radians(), Some(sure));
        assert_eq!(a.w_g, asked.w_g);
        // Without a wrench nothing is gated.
        let bare = reading(None);
        let mut g = Adapt::new(&s);
        let t = tick(&bare, &e, 0.0, None);
        g.observe(&s, &t);
        assert_eq!(g.gate(&s, &t, asked).w_g, asked.w_g);
    }

    /// The object turns 2° (a bump as the tool lands on B after a slip) and
    /// falls back onto its face: the cap held at 0.4 N rises again, 1 N/s ×
    /// 0.1 s a step, to 0.5 N, and integral action resumes. Held instead, the
    /// force that had not turned the box stayed the cap while the gripper
    /// turned and the tool slid in the grasp (`bench realtime --rate 50`).
    #[test]
    fn an_object_back_on_its_face_is_probed_again() {
        let sc = Scenario::r1().unwrap().with_object_mass(1.0).unwrap();
        let plan = one_knot();
        let s = setup(&sc, &plan, 0.1);
        let e = EstimatorConfig::for_scenario(&sc);
        let r = reading(Some([0.0, 0.3]));
        let asked = Action::pivot([0.1, 0.3], 0.0, [0.0, 5.8], 0);
        let mut g = Adapt::new(&s);
        let mut step = |theta_o: f64| {
            let t = tick(&r, &e, theta_o, None);
            g.observe(&s, &t);
            (g.gate(&s, &t, asked).w_g[1], g.integrating())
        };
        let got: Vec<_> = [
            0.0,
            2f64.to_radians(),
            2f64.to_radians(),
            0.1f64.to_radians(),
        ]
        .into_iter()
        .map(&mut step)
        .collect();
        let want = [(0.4, true), (0.4, false), (0.4, false), (0.5, true)];
        for ((c, i), (wc, wi)) in got.into_iter().zip(want) {
            assert!((c - wc).abs() < 1e-12 && i == wi, "{c} N, integrating {i}");
        }
    }

    /// The same command at 50 Hz (R1's knots are 0.1 s): the first cap is
    /// the reported 0.3 N and a knot's rise, 0.4 N, as at 10 Hz; then it
    /// rises 1 N/s × 0.02 s a step: 0.42, 0.44 N. Five steps later it is
    /// 0.5 N, where the 10 Hz loop's second step has it.
    #[test]
    fn the_gates_rise_in_time_does_not_depend_on_the_control_rate() {
        let sc = Scenario::r1().unwrap().with_object_mass(1.0).unwrap();
        let plan = one_knot();
        let s = setup(&sc, &plan, 0.02);
        assert!((sc.dt - 0.1).abs() < 1e-12);
        let e = EstimatorConfig::for_scenario(&sc);
        let r = reading(Some([0.0, 0.3]));
        let asked = Action::pivot([0.1, 0.3], 0.0, [0.0, 5.8], 0);
        let mut g = Adapt::new(&s);
        let t = tick(&r, &e, 0.0, None);
        for want in [0.4, 0.42, 0.44, 0.46, 0.48, 0.5] {
            g.observe(&s, &t);
            let a = g.gate(&s, &t, asked);
            assert!((a.w_g[1] - want).abs() < 1e-12, "{:?}", a.w_g);
        }
    }
}
