//! The blocking loop's tracking: one MPC step at a time, waited for, and
//! what the gripper does between and during them.
use super::tracker::{expected, x_hat, Taken, Tracker};
use super::{Action, MpcStats, RealTimeLog, Setup, Tick};
use crate::daemon::planner::{from_nearest, mpc_step, Planner};
use crate::daemon::realtime::interpolate;
use crate::model::geometry::{add, sub};
use crate::model::holding::holding;
use crate::model::mpc::{reference_from_plan, MpcStep};
use crate::model::transcription::kinematics;
use crate::model::{Scenario, State, Trajectory};
use std::time::Instant;

/// What the blocking loop carries from step to step (beside the
/// [`Tracker`] both loops share).
#[derive(Default)]
pub(super) struct Blocking {
    /// The last solved step.
    solved: Option<Solved>,
    /// The integral action's offset of the commands (W, m;
    /// `command.integral`).
    offset: [f64; 2],
    /// How long the steps took, asked to answered (s).
    waits: Vec<f64>,
    /// The last command sent, through the force gate ([`Blocking::sent`]).
    sent: Option<Action>,
}

/// One solved step of the blocking loop.
struct Solved {
    /// When it was asked (s since tracking began): its knot 0's time.
    at: f64,
    /// The last command's target as a fractional knot of it: its lead, or
    /// [`Blocking::between`]'s.
    target: f64,
    trajectory: Trajectory,
    /// It stepped from x̂, not from the nearest holdable state
    /// (`mpc.nearest`).
    from_x_hat: bool,
    /// The command sent before it, which its own fade in from
    /// ([`Blocking::fade`]).
    before: Option<Action>,
}

impl Solved {
    /// θ_O where this answer puts the object `elapsed` s into tracking,
    /// `dt` s a knot, counted from when its x̂ was read (its knot 0), not
    /// from its stamp: the stamp rounds that time to a knot, and in real time
    /// a loop whose ticks fell half a knot off the knots misread each step's
    /// shortfall by half a knot's motion, the same way for seconds.
    fn theta_o_at(&self, elapsed: f64, dt: f64) -> f64 {
        interpolate(&self.trajectory, self.knots_at(elapsed, dt))
            .0
            .theta_o
    }

    /// Knots of this answer from when it was asked to `elapsed` s into
    /// tracking (0 before).
    fn knots_at(&self, elapsed: f64, dt: f64) -> f64 {
        ((elapsed - self.at) / dt).max(0.0)
    }
}

impl Blocking {
    /// An answer's command `elapsed` s into tracking, faded in from the
    /// command before the answer over the time to the next step (its
    /// commands reach the answer's own when the next is asked). A loop at
    /// the knot rate takes each answer's command at once, as before; a loop
    /// faster than its steps did too and then crept along the answer: each
    /// step's first command turned the gripper up to 2° within one 20 ms
    /// tick at 50 Hz, the tool slipped in the grasp (R1, believed 1000 g:
    /// θ_S 2° → 9° in 0.4 s) and B was lost (`bench paper --cells mass:1.0
    /// --rate 50`).
    fn fade(s: &Setup, last: &Solved, elapsed: f64, a: Action) -> Action {
        let pace = s.control.mpc.every_knots * s.sc.dt;
        let Some(before) = last.before.filter(|_| pace > s.period) else {
            return a;
        };
        // The share of the way the command reached by the next tick has.
        let f = ((elapsed - last.at + s.period) / pace).clamp(0.0, 1.0);
        let mix = |x: f64, y: f64| x + f * (y - x);
        Action {
            p_g: [mix(before.p_g[0], a.p_g[0]), mix(before.p_g[1], a.p_g[1])],
            theta_g: mix(before.theta_g, a.theta_g),
            w_g: [mix(before.w_g[0], a.w_g[0]), mix(before.w_g[1], a.w_g[1])],
            ..a
        }
    }

    /// [`Action::toward`], the gripper moved by the integral action's offset.
    fn toward(&self, s: &Setup, x: State, w_g: [f64; 2], ref_knot: usize) -> Action {
        offset_toward(self.offset, s, x, w_g, ref_knot)
    }

    /// Between the blocking loop's steps (a loop faster than
    /// `mpc.every_knots`): the last answer at the present time plus
    /// the lead, interpolated, counted from when it was asked as
    /// [`Solved::theta_o_at`] does (counted from its stamp, that time rounded
    /// to a knot, an answer asked off the knots was followed up to half a
    /// knot off); `None` when a step is due. No age bound: the next step is
    /// due long before.
    pub(super) fn between(&mut self, s: &Setup, stats: &MpcStats, elapsed: f64) -> Option<Action> {
        let offset = self.offset;
        let last = self.solved.as_mut()?;
        if s.mpc_due(elapsed - last.at) {
            return None;
        }
        let j = s.lead_knots().max(1) as f64 + last.knots_at(elapsed, s.sc.dt);
        last.target = j;
        let (x, w) = interpolate(&last.trajectory, j);
        let a = Action {
            rt: stats.counted(RealTimeLog::default()),
            ..offset_toward(offset, s, x, w, s.knot(elapsed))
        };
        Some(Self::fade(s, last, elapsed, a))
    }

    /// What [`Controller::bridge`](super::Controller::bridge) sends in the blocking
    /// loop when a step is due `elapsed` s into tracking: the last answer followed
    /// on, at its pace, from the last command's target, reached at `until` (s into
    /// tracking), for the step's expected time, the median of the last 9 waits (at
    /// most the step's budget, after which it is dropped). Without it the gripper
    /// stood still while each step was solved and then made the whole step's motion
    /// in what was left of the period (a quarter of it at least): at 4 to 6 times
    /// the plan's speed once steps took most of it, the object rocked and the next
    /// steps took longer still, until B was lost (README, "Real time"). Bridging at
    /// most a period, and from where the target would be a period after the last
    /// command was asked, left the same stop-and-go where steps outlast the period
    /// (20 Hz).
    pub(super) fn bridge(&self, s: &Setup, elapsed: f64, until: f64) -> Option<(Action, f64)> {
        let last = self.solved.as_ref()?;
        if !s.mpc_due(elapsed - last.at) {
            return None;
        }
        let budget = s.budget.map_or(f64::INFINITY, |b| b.as_secs_f64());
        let ahead = expected(&self.waits)?.min(budget);
        let j = last.target + ((elapsed + ahead - until) / s.sc.dt).max(0.0);
        let (x, w) = interpolate(&last.trajectory, j);
        Some((self.toward(s, x, w, s.knot(elapsed)), ahead))
    }

    /// Integral action (`command.integral`,
    /// the blocking loop), once per MPC step `elapsed` s into tracking: adds L
    /// times B's shortfall to the commands' offset, from where the last solved
    /// answer puts B now, without the lead, to where x̂ has it. The model's p_S
    /// lies off the plant's S (x̂'s error, B off the tool's tip), a steady offset
    /// that MODEL.md's MPC, a function of x̂ alone, does not remove. B's shortfall,
    /// not S's: θ̂_T is the tactile reading's, noisier than θ̂_O. Only after an
    /// answer from x̂: one from the nearest holdable state starts off x̂ by that
    /// state's gap, which is no shortfall of the plant (counted, it walked the
    /// gripper back after a 20° slip and lost B).
    /// Not while the force gate holds the force that turned the object
    /// ([`Adapt::integrating`](super::adapt::Adapt::integrating)).
    fn integrate(&mut self, t: &Tracker, s: &Setup, tick: &Tick, x_hat: State, elapsed: f64) {
        let l = s.control.command.integral;
        let Some(last) = self.solved.as_ref() else {
            return;
        };
        if l == 0.0 || !tick.estimate_valid || !last.from_x_hat || !t.adapt.integrating() {
            return;
        }
        let expected = last.theta_o_at(elapsed, s.sc.dt);
        let short = shortfall(s.sc, expected, x_hat);
        self.offset = add(self.offset, [l * short[0], l * short[1]]);
    }

    /// One MPC step at the plan's knot `k` (`elapsed` s into tracking),
    /// waiting for it.
    pub(super) fn track(
        &mut self,
        t: &mut Tracker,
        s: &Setup,
        tick: &Tick,
        elapsed: f64,
        planner: &mut dyn Planner,
    ) -> Action {
        let (k, stamp) = (s.knot(elapsed), s.knot_at(elapsed));
        let x_hat = x_hat(tick);
        let reference = reference_from_plan(&s.plan.theta_o, k, s.last());
        t.move_warm_to(s, stamp);
        self.integrate(t, s, tick, x_hat, elapsed);
        t.stats.since.get_or_insert_with(Instant::now);
        let own = t.adapt.scenario(s, tick.segment, x_hat.theta_o);
        let scenario = own.as_ref().unwrap_or(s.sc);
        let from = holding(scenario, x_hat);
        let step = MpcStep {
            scenario,
            x_hat,
            reference: &reference,
            warm: t.warm.clone(),
            grasp_weight: s.control.mpc.grasp_weight,
        };
        let nearest = from_nearest(&from, s.control.mpc.nearest);
        let asked = Instant::now();
        let answer = mpc_step(planner, step, s.budget, nearest);
        let waited = asked.elapsed();
        self.waits.push(waited.as_secs_f64());
        let (command, solve_ms, iterations, rt) =
            match t.take(s, answer, waited, stamp, scenario.object.mass) {
                Taken::Applied {
                    trajectory,
                    solve_ms,
                    iterations,
                } => {
                    let lead = s.lead_knots().clamp(1, trajectory.knots() - 1);
                    let w = trajectory.w_g[s.force_knot(0, lead)];
                    t.held_force = w;
                    let solved = Solved {
                        at: elapsed,
                        target: lead as f64,
                        trajectory,
                        from_x_hat: !nearest,
                        before: self.sent,
                    };
                    let command = self.toward(s, solved.trajectory.state(lead), w, k);
                    let command = Self::fade(s, &solved, elapsed, command);
                    self.solved = Some(solved);
                    (command, solve_ms, iterations, RealTimeLog::default())
                }
                Taken::Missed {
                    solve_ms,
                    iterations,
                    unreachable,
                } => {
                    self.solved = None;
                    let rt = RealTimeLog {
                        holding: true,
                        planner_failed: unreachable,
                        ..RealTimeLog::default()
                    };
                    (t.hold(s, tick, k), solve_ms, iterations, rt)
                }
            };
        Action {
            solve_ms,
            iterations,
            asked: Some(from),
            rt: t.stats.counted(rt),
            ..command
        }
    }

    /// The command sent, as the robot got it (through the force gate): the
    /// next answer fades in from it.
    pub(super) fn sent(&mut self, a: Action) {
        self.sent = Some(a);
    }
}

/// [`Action::toward`], the gripper moved by the integral action's `offset`.
fn offset_toward(offset: [f64; 2], s: &Setup, x: State, w_g: [f64; 2], k: usize) -> Action {
    let a = Action::toward(s, x, w_g, k);
    Action {
        p_g: add(a.p_g, offset),
        ..a
    }
}

/// How far B falls short (W, m) at x̂ of where it is with θ_O = `expected`:
/// the model's p_S at the two, the angles of the tool and the gripper x̂'s.
fn shortfall(sc: &Scenario, expected: f64, x_hat: State) -> [f64; 2] {
    let at = |theta_o| kinematics(sc, x_hat.with_theta_o(theta_o)).p_s;
    sub(at(expected), at(x_hat.theta_o))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daemon::ControllerConfig;
    use crate::model::transcription::Layout;
    use std::f64::consts::FRAC_PI_2;
    use std::time::Duration;

    /// B turns about A on a circle of radius |^O r_B|: from θ_O to θ_O + Δ
    /// it moves along the chord, 2 |r_B| sin(Δ/2) long, at the angle
    /// β + θ_O + Δ/2 + 90° (β: ^O r_B's angle); the tool's and the gripper's
    /// angles, held, move S as B.
    #[test]
    fn the_shortfall_is_bs_chord_on_its_circle_about_a() {
        let sc = Scenario::r1().unwrap();
        let (r, beta) = (0.06f64.hypot(0.12), 0.12f64.atan2(0.06));
        let (from, by) = (5f64.to_radians(), 1f64.to_radians());
        let x_hat = State::new(from, 140f64.to_radians(), 120f64.to_radians());
        let short = shortfall(&sc, from + by, x_hat);
        let (len, at) = (
            2.0 * r * (by / 2.0).sin(),
            beta + from + by / 2.0 + FRAC_PI_2,
        );
        assert!((short[0] - len * at.cos()).abs() < 1e-12, "{short:?}");
        assert!((short[1] - len * at.sin()).abs() < 1e-12, "{short:?}");
        assert!((len - 2.3416e-3).abs() < 1e-7, "{len}");
    }

    /// An answer asked 0.149 s into tracking (stamped knot 1) and planning
    /// θ_O up 0.25° a knot from 0 puts the object 0.1 s later, at 0.249 s,
    /// one knot on: at 0.25°, not the 0.3725° of 1.49 knots since its stamp.
    #[test]
    fn an_answer_is_followed_from_when_its_estimate_was_read() {
        let knots = 5;
        let rising = Trajectory {
            theta_o: (0..knots).map(|k| (0.25 * k as f64).to_radians()).collect(),
            theta_t: vec![0.0; knots],
            theta_g: vec![0.0; knots],
            w_g: vec![[0.0; 2]; knots],
            w_e: vec![[0.0; 2]; knots],
            w_to: vec![[0.0; 2]; knots],
        };
        let answer = Solved {
            at: 0.149,
            target: 4.0,
            trajectory: rising,
            from_x_hat: true,
            before: None,
        };
        let theta_o = answer.theta_o_at(0.249, 0.1).to_degrees();
        assert!((theta_o - 0.25).abs() < 1e-9, "{theta_o}°");
    }

    /// An answer 21 knots long: θ_O up 0.25° a knot, θ_T 140° + 1° a knot,
    /// θ_G 1° a knot, so that a command's θ_G in degrees is its index.
    fn ramp() -> Trajectory {
        let knots = 21;
        let line = |f: fn(f64) -> f64| (0..knots).map(|k| f(k as f64)).collect();
        Trajectory {
            theta_o: line(|k| (0.25 * k).to_radians()),
            theta_t: line(|k| (140.0 + k).to_radians()),
            theta_g: line(|k| k.to_radians()),
            w_g: vec![[0.1, 0.2]; knots],
            w_e: vec![[0.0; 2]; knots],
            w_to: vec![[0.0; 2]; knots],
        }
    }

    /// R1 with a 4-knot lead, one MPC step a knot, `period` s a control step.
    fn setup<'a>(sc: &'a Scenario, plan: &'a Trajectory, period: f64) -> Setup<'a> {
        Setup {
            sc,
            plan,
            plan_x: &[],
            layout: Layout::new(sc.horizon),
            k_grasp: 500.0,
            period,
            budget: None,
            control: ControllerConfig::paper(),
        }
    }

    /// A blocking loop whose last answer, [`ramp`], was asked `at` s into
    /// tracking and sent the gripper to its knot 4, the lead.
    fn answered_at(at: f64) -> Blocking {
        Blocking {
            solved: Some(Solved {
                at,
                target: 4.0,
                trajectory: ramp(),
                from_x_hat: true,
                before: None,
            }),
            offset: [0.0; 2],
            waits: vec![0.03, 0.05, 0.04],
            sent: None,
        }
    }

    /// That a command turns the gripper to `deg` degrees (1e-9).
    fn assert_theta_g(a: &Action, deg: f64) {
        let got = a.theta_g.to_degrees();
        assert!((got - deg).abs() < 1e-9, "{got}°, not {deg}°");
    }

    /// At 10 Hz with a 4-knot lead, an answer asked at 0.5 s sent the
    /// gripper to its knot 4, reached at 0.6 s. The next step is due then;
    /// while it is solved (the median of the waits, 40 ms) the gripper goes
    /// on to the answer's knot 4.4, where it would be at 0.64 s had the last
    /// command gone on; with θ_G rising 1° a knot, at 4.4°.
    #[test]
    fn while_a_step_is_solved_the_gripper_follows_the_last_answer_on() {
        let (sc, plan) = (Scenario::r1().unwrap(), ramp());
        let s = setup(&sc, &plan, 0.1);
        let mut tracker = answered_at(0.5);
        let (a, ahead) = tracker.bridge(&s, 0.6, 0.6).expect("a step is due");
        assert!((ahead - 0.04).abs() < 1e-12, "{ahead}");
        assert_theta_g(&a, 4.4);
        // A fifth of a period after the answer no step is due (a step is
        // due from half a period before a knot on): nothing to bridge.
        assert!(tracker.bridge(&s, 0.52, 0.6).is_none());
        // Before any step has been timed there is nothing to go by.
        tracker.waits.clear();
        assert!(tracker.bridge(&s, 0.6, 0.6).is_none());
    }

    /// At 50 Hz, one step a knot: an answer asked at 0.5 s after a command
    /// to θ_G = 0° with no force takes over from it over the 0.1 s to the
    /// next step. Between, at 0.52 s, its own command would be knot 4.2
    /// (θ_G 4.2°, force (0.1, 0.2)); reached at 0.54 s, 40 % of the way:
    /// 1.68°, (0.04, 0.08). At 0.58 s (reached at 0.6 s) all of its knot
    /// 4.8. At 10 Hz the step's command is the answer's own, knot 4.
    #[test]
    fn a_faster_loop_fades_each_answer_in_over_the_knot() {
        let (sc, plan) = (Scenario::r1().unwrap(), ramp());
        let s = setup(&sc, &plan, 0.02);
        let before = Action::pivot([0.0; 2], 0.0, [0.0; 2], 0);
        let mut tracker = answered_at(0.5);
        if let Some(solved) = tracker.solved.as_mut() {
            solved.before = Some(before);
        }
        let a = tracker
            .between(&s, &MpcStats::default(), 0.52)
            .expect("between");
        assert_theta_g(&a, 0.4 * 4.2);
        let (x, w) = interpolate(&ramp(), 4.2);
        let own = Action::toward(&s, x, w, 0);
        let faded =
            |got: [f64; 2], own: [f64; 2]| (0..2).all(|i| (got[i] - 0.4 * own[i]).abs() < 1e-12);
        assert!(faded(a.w_g, w), "{:?}", a.w_g);
        assert!(faded(a.p_g, own.p_g), "{:?}", a.p_g);
        let own = Action::toward(&s, ramp().state(4), [0.1, 0.2], 0);
        let a = tracker
            .between(&s, &MpcStats::default(), 0.58)
            .expect("between");
        assert_theta_g(&a, 4.8);
        let s10 = setup(&sc, &plan, 0.1);
        let solved = tracker.solved.as_ref().expect("an answer");
        let a = Blocking::fade(&s10, solved, 0.5, own);
        assert_theta_g(&a, 4.0);
        assert_eq!(a.p_g, own.p_g);
    }

    /// At 20 Hz (a 50 ms period) steps of 150 ms: the answer asked at 0.5 s
    /// came at 0.65 s, its command (knot 4) got a quarter period, reached at
    /// 0.6625 s, and the next step is asked at 0.66 s. The bridge goes on for
    /// the 150 ms the step is expected to take, from knot 4 at 0.6625 s to
    /// knot 4 + 1.475 (θ_G 5.475°). Bridging a period at most, from where
    /// knot 4 would be had it been reached a period after it was asked, sent
    /// the gripper to knot 5.6 in 50 ms, then let it stand for 100 ms.
    #[test]
    fn where_steps_outlast_the_period_the_bridge_covers_the_whole_step() {
        let (sc, plan) = (Scenario::r1().unwrap(), ramp());
        let s = setup(&sc, &plan, 0.05);
        let mut tracker = answered_at(0.5);
        tracker.waits = vec![0.14, 0.15, 0.16];
        let (a, ahead) = tracker.bridge(&s, 0.66, 0.6625).expect("a step is due");
        assert!((ahead - 0.15).abs() < 1e-12, "{ahead}");
        assert_theta_g(&a, 5.475);
        // Never longer than the step's budget, after which it is dropped.
        let budgeted = Setup {
            budget: Some(Duration::from_millis(100)),
            ..setup(&sc, &plan, 0.05)
        };
        let (_, ahead) = tracker.bridge(&budgeted, 0.66, 0.6625).expect("due");
        assert!((ahead - 0.1).abs() < 1e-12, "{ahead}");
    }

    /// At 20 Hz an answer asked at 0.15 s, 1.5 knots in (its stamp rounds
    /// that to knot 1 or 2), is half a knot old at 0.2 s, when no step is due
    /// (the next is, from 0.225 s): the command between is its knot 4 + 0.5,
    /// θ_G 4.5°; counted from the stamp, 5.0° or 4.0°.
    #[test]
    fn between_steps_an_answer_is_followed_from_when_it_was_asked() {
        let (sc, plan) = (Scenario::r1().unwrap(), ramp());
        let s = setup(&sc, &plan, 0.05);
        let mut tracker = answered_at(0.15);
        let a = tracker
            .between(&s, &MpcStats::default(), 0.2)
            .expect("no step is due at 0.2 s");
        assert_theta_g(&a, 4.5);
        // The bridge at the next step goes on from that command's target.
        let target = tracker.solved.as_ref().map_or(f64::NAN, |a| a.target);
        assert!((target - 4.5).abs() < 1e-9, "{target}");
        assert!(
            tracker.between(&s, &MpcStats::default(), 0.25).is_none(),
            "a step is due"
        );
    }
}
