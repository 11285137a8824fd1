//! The control loop as a pipeline, one `Stepper::step` per control step:
//! **sense** (read the robot, check its clock, θ_S from the pads, the
//! estimate, the pivot segment) → the law's **act** → **actuate** (the
//! real-time bridge before a blocking solve, the command and its timing,
//! the wait), with each step's [`StepLog`] handed to an observer.
//!
//! One safe stop for every fault: when the robot's clock cannot be trusted,
//! when a call to the robot fails or times out, or when the planner has
//! been unreachable for `safety.planner_lost_ms`, the loop commands a firm
//! hold where the gripper was last sent (it does not move; its stiffness
//! keeps the force that command carried, so that the object stays where it
//! is rather than falling back) and stops, the cause named.
use super::Recovery;
use super::StepLog;
use crate::daemon::clock::ClockWatch;
use crate::daemon::controller::{Action, Controller, ControllerKind, MpcStats, Setup, Tick};
use crate::daemon::CauseKind;
use crate::estimator::{
    EstimatorConfig, MassEstimate, MassEstimator, Observation, SlidingEstimator, Update,
};
use crate::model::pivots;
use crate::model::Scenario;
use crate::robot::{EncoderHistory, GripperCommand, Reading, Robot, SpeedLimits};
use crate::sim::Grip;
use crate::tactile::{SlipRegression, TactileFrame};
use std::time::Instant;

/// What sensing carries from step to step: the estimator and its inputs.
pub(super) struct Sensing<'a> {
    pub estimator: SlidingEstimator,
    pub regression: &'a SlipRegression,
    pub reference_frame: &'a TactileFrame,
    /// When the episode ends (robot clock).
    pub end: End,
    pub clock: ClockWatch,
    /// The pivot segment the estimator fits.
    pub segment: usize,
    /// The object's mass from the robot's wrench (`estimator.mass`).
    pub mass: Option<MassEstimator>,
    /// The encoders' recent poses: the estimator pairs a frame's θ_S with
    /// the pose at the frame's time.
    pub poses: EncoderHistory,
}

/// One step's sensing: the reading and what the loop derives from it.
struct Sensed {
    reading: Reading,
    read_at: Instant,
    /// Seconds since the episode started (robot clock).
    t: f64,
    theta_s: f64,
    obs: Observation,
    update: Update,
    mass: Option<MassEstimate>,
}

/// Why the loop ends.
enum Stop {
    /// The episode's time is up.
    End,
    /// A fault: the loop has held, and says what and why.
    Fault(CauseKind, String),
}

/// What the loop gives back: the steps' log, the estimator's largest error
/// against the ground truth (rad), the MPC's statistics, the law, and why
/// it stopped early (if it did).
pub(super) struct Run {
    pub log: Vec<StepLog>,
    pub max_err: f64,
    pub stats: MpcStats,
    pub kind: ControllerKind,
    pub stopped: Option<(CauseKind, String)>,
    /// Since when θ̂_O has stayed at the goal (s; `None`: it did not end
    /// there, or no recovery was asked).
    pub settled_at: Option<f64>,
    /// Commands slowed to the robot's speed limits.
    pub slowed: usize,
}

/// When the episode ends: after the plan and the hold, or with a
/// [`Recovery`], once the estimate has settled at the goal after them, at
/// the latest at the recovery's limit.
pub(super) struct End {
    /// The plan and the hold (s).
    min: f64,
    /// The plan's end plus the recovery's limit (s).
    max: f64,
    goal: f64,
    recovery: Option<(Recovery, f64)>,
    settled_since: Option<f64>,
}

impl End {
    pub fn new(sc: &Scenario, hold: f64, recovery: Option<Recovery>) -> Self {
        let plan = sc.horizon as f64 * sc.dt;
        let min = plan + hold;
        Self {
            min,
            max: recovery.map_or(min, |r| (plan + r.limit_knots * sc.dt).max(min)),
            goal: sc.goal,
            recovery: recovery.map(|r| (r, r.settle_knots * sc.dt)),
            settled_since: None,
        }
    }

    /// Takes a step's estimate at `t`.
    fn observe(&mut self, t: f64, theta_o: f64, valid: bool) {
        let Some((r, _)) = self.recovery else {
            return;
        };
        if valid && (theta_o - self.goal).abs() <= r.tolerance {
            self.settled_since.get_or_insert(t);
        } else {
            self.settled_since = None;
        }
    }

    /// Whether the episode is over at `t` (half a control step of slack).
    fn over(&self, t: f64, period: f64) -> bool {
        let t = t - period / 2.0;
        match (self.recovery, self.settled_since) {
            _ if t > self.max => true,
            (None, _) => t > self.min,
            (Some((_, settle)), Some(since)) => t > self.min && t - since >= settle,
            (Some(_), None) => false,
        }
    }
}

/// The loop's state: the law, the robot, the last command.
pub(super) struct Stepper<'s, 'a, 'l, 'r> {
    setup: &'s Setup<'s>,
    sensing: Sensing<'a>,
    law: Box<dyn Controller + 'l>,
    robot: &'r mut dyn Robot,
    t_start: f64,
    /// The last command and when it is reached.
    command: Commands,
    command_until: f64,
    log: Vec<StepLog>,
    max_err: f64,
    /// Since when every call to the planner has failed (our clock, the
    /// robot's).
    planner_down: Option<(Instant, f64)>,
}

impl<'s, 'a, 'l, 'r> Stepper<'s, 'a, 'l, 'r> {
    pub fn new(
        setup: &'s Setup<'s>,
        sensing: Sensing<'a>,
        law: Box<dyn Controller + 'l>,
        robot: &'r mut dyn Robot,
    ) -> anyhow::Result<Self> {
        let start = robot.read()?;
        let limits = robot.speed_limits()?;
        Ok(Self {
            setup,
            sensing,
            law,
            robot,
            t_start: start.t,
            command: Commands {
                last: (start.p_s, start.theta_g),
                limits,
                from: start.commanded.into_iter().collect(),
                slowed: 0,
            },
            command_until: 0.0,
            log: Vec::new(),
            max_err: 0.0,
            planner_down: None,
        })
    }

    /// Steps until the episode's end or a stop, calling `on_step` with each
    /// step's log.
    pub fn run(mut self, on_step: &mut dyn FnMut(&StepLog)) -> anyhow::Result<Run> {
        let stopped = loop {
            match self.step(on_step) {
                Ok(None) => {}
                Ok(Some(Stop::End)) => break None,
                Ok(Some(Stop::Fault(kind, why))) => break Some((kind, why)),
                // Every error here is the robot's (the law does not fail).
                Err(e) => {
                    let why = format!("{e:#}");
                    tracing::warn!("{why}: holding and stopping");
                    // The robot may be gone: the hold is tried, not required.
                    let _ = self.hold();
                    break Some((CauseKind::RobotLost, why));
                }
            }
        };
        Ok(Run {
            stats: self.law.mpc_stats(),
            kind: self.law.kind(),
            log: self.log,
            max_err: self.max_err,
            stopped,
            settled_at: self.sensing.end.settled_since,
            slowed: self.command.slowed,
        })
    }

    /// One control step: sense, act, log, actuate (`Some`: the loop stops).
    fn step(&mut self, on_step: &mut dyn FnMut(&StepLog)) -> anyhow::Result<Option<Stop>> {
        let s = match self.sense()? {
            Ok(s) => s,
            Err(stop) => return Ok(Some(stop)),
        };
        let mut tick = Tick {
            t: s.t,
            reading: &s.reading,
            obs: s.obs,
            theta_o: s.update.theta_o,
            estimate_valid: s.update.valid(),
            estimator: self.sensing.estimator.config(),
            segment: self.sensing.segment,
            mass: s.mass,
            command: self.command.last,
            command_until: self.command_until,
        };
        // On a real-time robot, the command that keeps the gripper moving
        // while a blocking MPC step is solved (a lockstep robot waits for
        // the loop: nothing moves while it solves).
        let bridge = if self.robot.real_time() {
            self.law.bridge(self.setup, &tick)
        } else {
            None
        };
        if let Some((b, ahead)) = bridge {
            let ahead = self
                .command
                .send(self.robot, b.p_g, b.theta_g, b.grip, ahead)?;
            self.command_until = s.t + s.read_at.elapsed().as_secs_f64() + ahead;
            tick.command = self.command.last;
            tick.command_until = self.command_until;
        }
        let a = self.law.act(self.setup, &tick);
        self.record(&s, &a);
        if let Some(l) = self.log.last() {
            on_step(l);
        }
        if let Some(why) = self.planner_lost(&s, &a) {
            tracing::warn!("{why}: holding and stopping");
            self.hold()?;
            return Ok(Some(Stop::Fault(CauseKind::PlannerLost, why)));
        }
        self.actuate(&s, &a)?;
        Ok(None)
    }

    /// Whether the planner has been unreachable at every call for longer
    /// than `safety.planner_lost_ms` since the first such call ended (on our
    /// clock or the robot's, whichever ran longer: a lockstep robot's steps
    /// come fast when calls fail at once), and then why. An answer, even a
    /// failed solve, resets it.
    fn planner_lost(&mut self, s: &Sensed, a: &Action) -> Option<String> {
        let answered = a.solve_ms.is_finite() || a.rt.latency_ms.is_finite();
        if !a.rt.planner_failed {
            if answered {
                self.planner_down = None;
            }
            return None;
        }
        let now = Instant::now();
        let (wall, t) = *self.planner_down.get_or_insert((now, s.t));
        let down = now.duration_since(wall).as_secs_f64().max(s.t - t);
        let limit = self.setup.control.safety.planner_lost_ms / 1e3;
        (down >= limit).then(|| {
            format!("the planner has been unreachable for {down:.2} s (limit {limit:.2} s)")
        })
    }

    /// The safe stop's command: a firm hold where the gripper was last sent.
    fn hold(&mut self) -> anyhow::Result<()> {
        let (p_g, theta_g) = self.command.last;
        let period = self.setup.period;
        self.command
            .send(self.robot, p_g, theta_g, Grip::Firm, period)?;
        Ok(())
    }

    /// Reads the robot, checks its clock (holding firm where the gripper
    /// was last sent when it cannot be trusted), θ_S, the estimate and the
    /// pivot segment.
    fn sense(&mut self) -> anyhow::Result<Result<Sensed, Stop>> {
        let reading = self.robot.read()?;
        let read_at = Instant::now();
        self.command.read(reading.commanded);
        let period = self.setup.period;
        let ctx = &mut self.sensing;
        if let Err(fault) = ctx.clock.check(reading.t, read_at) {
            tracing::warn!("{fault}: holding and stopping");
            self.hold()?;
            return Ok(Err(Stop::Fault(CauseKind::RobotClock, fault.to_string())));
        }
        let t = reading.t - self.t_start;
        if ctx.end.over(t, period) {
            return Ok(Err(Stop::End));
        }
        let theta_s = ctx.regression.predict(&reading.frame, ctx.reference_frame);
        let obs = Observation {
            p_s: reading.p_s,
            theta_g: reading.theta_g,
            theta_s,
        };
        ctx.poses.push(reading.t, reading.p_s, reading.theta_g);
        let (p_s, theta_g) = ctx
            .poses
            .at(reading.frame_t)
            .unwrap_or((reading.p_s, reading.theta_g));
        let update = ctx.estimator.update(Observation {
            p_s,
            theta_g,
            theta_s,
        });
        // A hand-over: the estimator fits the next pivot's circle.
        let sc = self.setup.sc;
        let segment = pivots::segment_tracked(sc.pivots(), ctx.segment, update.theta_o);
        if segment != ctx.segment {
            if let Ok(seg) = sc.segment_for(segment, update.theta_o) {
                ctx.estimator.switch(EstimatorConfig::for_scenario(&seg));
                ctx.segment = segment;
            }
        }
        ctx.end.observe(t, update.theta_o, update.valid());
        let theta_o = update.valid().then_some(update.theta_o);
        let mass = ctx
            .mass
            .as_mut()
            .and_then(|m| m.update(sc, theta_o, reading.wrench));
        Ok(Ok(Sensed {
            reading,
            read_at,
            t,
            theta_s,
            obs,
            update,
            mass,
        }))
    }

    /// The step's log (ground truth NaN without one).
    fn record(&mut self, s: &Sensed, a: &Action) {
        let truth = s.reading.truth;
        let truth_o = truth.map_or(f64::NAN, |tr| tr.theta_o);
        if truth_o.is_finite() {
            self.max_err = self.max_err.max((s.update.theta_o - truth_o).abs());
        }
        self.log.push(StepLog {
            t: s.t,
            knot: self.log.len(),
            theta_o_true: truth_o,
            theta_o_est: s.update.theta_o,
            theta_o_ref: self.setup.plan.theta_o[a.ref_knot],
            theta_s_true: truth.map_or(f64::NAN, |tr| tr.theta_s),
            theta_s_est: s.theta_s,
            theta_g_cmd: a.theta_g,
            w_g_x: a.w_g[0],
            w_g_y: a.w_g[1],
            estimator_valid: s.update.valid(),
            estimator_rms_mm: s.update.estimate.as_ref().map_or(f64::NAN, |e| e.rms * 1e3),
            contact: a.contact,
            solve_ms: a.solve_ms,
            iterations: a.iterations,
            latency_ms: a.rt.latency_ms,
            age_knots: a.rt.age_knots,
            misses: a.rt.misses,
            late: a.rt.late,
            holding: a.rt.holding,
            asked_margin_n: a.asked.map_or(f64::NAN, |h| h.margin),
            asked_binding: a.asked.map(|h| h.binding.name()),
            mass_kg: s.mass.map_or(f64::NAN, |m| m.kg),
            mass_confident: s.mass.is_some_and(|m| m.confident),
            wrench_x: s.reading.wrench.map_or(f64::NAN, |w| w[0]),
            wrench_y: s.reading.wrench.map_or(f64::NAN, |w| w[1]),
        });
    }

    /// Sends the law's command, timed to be reached by the next reading,
    /// and waits out the period.
    fn actuate(&mut self, s: &Sensed, a: &Action) -> anyhow::Result<()> {
        self.sensing.estimator.touching(a.contact);
        let real_time = self.robot.real_time();
        let period = self.setup.period;
        let (duration, until) = command_timing(real_time, s.t, period, s.read_at.elapsed());
        let sent = self
            .command
            .send(self.robot, a.p_g, a.theta_g, a.grip, duration)?;
        self.command_until = until + (sent - duration);
        self.robot.wait(period)?;
        Ok(())
    }
}

/// The commands sent: the last one, and the robot's speed limits with the
/// poses its command may be at when the next one arrives.
struct Commands {
    last: ([f64; 2], f64),
    limits: SpeedLimits,
    /// Where the command was read to be at the step's start, and the
    /// targets sent since: it moves on straight lines between them.
    from: Vec<([f64; 2], f64)>,
    /// Commands sent slower than asked, to keep within `limits`.
    slowed: usize,
}

impl Commands {
    /// A reading's commanded pose (where reported): the command is on its
    /// line from there towards the last target (which a robot that does
    /// not say is taken as reached).
    fn read(&mut self, commanded: Option<([f64; 2], f64)>) {
        self.from.clear();
        self.from.extend(commanded);
        self.from.push(self.last);
    }

    /// Commands the gripper to (p_G, θ_G) over `duration`, or longer where
    /// the robot's speed limits ask (counted), and gives the duration sent.
    fn send(
        &mut self,
        robot: &mut dyn Robot,
        p_g: [f64; 2],
        theta_g: f64,
        grip: Grip,
        duration: f64,
    ) -> Result<f64, crate::robot::RobotError> {
        let to = (p_g, theta_g);
        let sent = self.limits.duration(&self.from, to, duration);
        if sent > duration {
            self.slowed += 1;
            tracing::debug!(
                "command slowed to the robot's speed limits: {duration:.3} → {sent:.3} s"
            );
        }
        robot.command(&GripperCommand {
            p_g,
            theta_g,
            grip,
            duration: sent,
        })?;
        self.last = to;
        self.from.push(to);
        Ok(sent)
    }
}

/// How long the gripper takes to reach a command sent `spent` after the
/// reading at `t` (s), and when it is reached: until the next reading, as on
/// a lockstep robot (which waits for the loop), so that the next step sees
/// the gripper where this one sent it. On a real-time robot the step's own
/// time (the MPC solve) has already used part of the period; a quarter period
/// at least keeps a late command from becoming a jerk.
fn command_timing(real_time: bool, t: f64, period: f64, spent: std::time::Duration) -> (f64, f64) {
    if real_time {
        let spent = spent.as_secs_f64();
        let duration = (period - spent).max(period / 4.0);
        (duration, t + spent + duration)
    } else {
        (period, t + period)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// R1: a 16 s plan, a 1 s hold, so 17 s at least; with the default
    /// recovery, the estimate 1° from 20° for 10 knots (1 s) and at most 100
    /// knots (10 s) after the plan's end, i.e. 26 s.
    #[test]
    fn an_episode_goes_on_until_the_estimate_settles_at_the_goal_or_the_limit() {
        let sc = Scenario::r1().unwrap();
        let (goal, period) = (sc.goal, 0.1);
        let without = End::new(&sc, 1.0, None);
        assert!(!without.over(17.0, period) && without.over(17.1, period));
        // Off the goal at the hold's end: on, until the limit.
        let mut end = End::new(&sc, 1.0, Some(Recovery::default()));
        end.observe(17.0, goal - 5f64.to_radians(), true);
        assert!(!end.over(17.1, period) && !end.over(25.9, period));
        assert!(end.over(26.1, period));
        // Back within 1° at 20 s: over once 1 s has passed since, not before.
        end.observe(20.0, goal - 0.9f64.to_radians(), true);
        assert!(!end.over(20.9, period) && end.over(21.05, period));
        // An invalid estimate, or one that leaves the tolerance, starts over.
        end.observe(21.0, goal, false);
        assert!(!end.over(21.1, period));
        // A run already at the goal when the plan ends stops with the hold.
        let mut end = End::new(&sc, 1.0, Some(Recovery::default()));
        end.observe(12.0, goal, true);
        assert!(!end.over(17.0, period) && end.over(17.1, period));
    }
}
