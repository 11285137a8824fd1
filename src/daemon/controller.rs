//! The control laws, one type each: [`OpenLoop`] replays the plan;
//! [`ClosedLoop`] approaches B with a firm grip ([`Phase::Approaching`]),
//! then tracks the plan with the tactile MPC ([`Phase::Tracking`]).
use super::approach::Approach;
use super::planner::{from_nearest, mpc_step, OffPaper, Planner, Step, Warm};
use super::realtime::{arrived, index_in, interpolate, predict, Job, RealTimeConfig};
use crate::estimator::EstimatorConfig;
use crate::estimator::Observation;
use crate::model::geometry::{add, rot_c, sub};
use crate::model::holding::{holding, Holding};
use crate::model::mpc::{reference_from_plan, MpcStep, WarmStart};
use crate::model::pivots;
use crate::model::transcription::{kinematics, Layout};
use crate::model::{Scenario, Trajectory};
use crate::robot::Reading;
use crate::sim::Grip;
use std::time::{Duration, Instant};

/// Which control law an episode runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    Open,
    Closed,
}

impl ControllerKind {
    /// As serialized: "open" or "closed".
    pub fn name(self) -> &'static str {
        match self {
            Self::Open => "open",
            Self::Closed => "closed",
        }
    }
}

/// What every control law knows for the whole episode.
pub struct Setup<'a> {
    /// What the planner believes.
    pub sc: &'a Scenario,
    pub plan: &'a Trajectory,
    /// The plan's primal solution (the MPC's first warm start).
    pub plan_x: &'a [f64],
    pub layout: Layout,
    /// The gripper's translational stiffness K (N/m).
    pub k_grasp: f64,
    /// Seconds per control step.
    pub period: f64,
    /// The longest an MPC step may take (real-time robots only).
    pub budget: Option<Duration>,
    /// The MPC's predicted state this many knots ahead is commanded.
    pub lead_knots: usize,
    /// An MPC step is solved at most once per this many knots; a loop
    /// faster than the knots commands from the newest answer in between.
    pub mpc_every_knots: f64,
    /// Where the controller departs from the paper's.
    pub off_paper: OffPaper,
}

impl Setup<'_> {
    /// Whether an MPC step is due `since_last` seconds after the last one
    /// (half a control step of slack: a loop at the knot rate solves at
    /// every step whatever its jitter).
    fn mpc_due(&self, since_last: f64) -> bool {
        since_last >= self.mpc_every_knots * self.sc.dt - self.period / 2.0
    }

    /// Which knot's force a command carries: the present one's (MODEL.md:
    /// f_0 with x_1), or with [`OffPaper::lead_force`] the lead's, whose
    /// state it is sent to.
    fn force_knot<T>(&self, present: T, lead: T) -> T {
        if self.off_paper.lead_force {
            lead
        } else {
            present
        }
    }

    /// The plan's last knot.
    fn last(&self) -> usize {
        self.sc.horizon
    }

    /// The knot at `t` seconds, counted on past the plan's end: what an MPC
    /// answer is stamped with, so that its age is the time since. (Stamped
    /// with the plan's last knot instead, every answer on the plateau after
    /// the plan's end was too old to apply after `--max-age-knots`.)
    fn knot_at(&self, t: f64) -> usize {
        (t / self.sc.dt).round() as usize
    }

    /// The plan's knot at `t` seconds (its last after the end).
    fn knot(&self, t: f64) -> usize {
        self.knot_at(t).min(self.last())
    }

    /// The segment's scenario an MPC step from θ_O solves when the loop is
    /// on segment `current` (`None`: the episode's, one pivot). A hand-over
    /// counts as reached a little before its angle
    /// ([`pivots::segment_tracked`]).
    fn segment(&self, current: usize, theta_o: f64) -> Option<Scenario> {
        if self.sc.pivots().len() == 1 {
            return None;
        }
        let i = pivots::segment_tracked(self.sc.pivots(), current, theta_o);
        self.sc.segment_for(i, theta_o).ok()
    }

    /// Whether an answer `latency` after its step was asked came too late:
    /// past the step budget (never on a lockstep robot, which has none).
    fn late(&self, latency: Duration) -> bool {
        self.budget.is_some_and(|b| latency > b)
    }

    /// Whether an MPC answer can be used: solved, with this layout's sizes.
    fn usable(&self, step: &Step) -> bool {
        step.solved && self.layout.fits(&step.x, &step.multipliers)
    }

    /// The gripper position for a knot: p_S from the kinematics plus the
    /// planned force over the grasp stiffness (the paper's stiffness control).
    fn gripper_position(&self, x: [f64; 3], w_g: [f64; 2]) -> [f64; 2] {
        let f = rot_c(x[2], w_g);
        add(
            kinematics(self.sc, x).p_s,
            [f[0] / self.k_grasp, f[1] / self.k_grasp],
        )
    }
}

/// What a control law sees at one step.
pub struct Tick<'a> {
    /// Seconds since the episode started (robot clock).
    pub t: f64,
    pub reading: &'a Reading,
    /// Encoders and tactile θ_S.
    pub obs: Observation,
    /// θ_O the estimator gives (the last valid one when it is invalid).
    pub theta_o: f64,
    pub estimate_valid: bool,
    pub estimator: &'a EstimatorConfig,
    /// The pivot segment the loop is on (its estimator's model).
    pub segment: usize,
    /// The last command: gripper position and angle, and when it is to be
    /// reached (s since the episode started).
    pub command: ([f64; 2], f64),
    pub command_until: f64,
}

/// What a control law decides at one step.
#[derive(Debug, Clone, Copy)]
pub struct Action {
    pub p_g: [f64; 2],
    pub theta_g: f64,
    /// The force the command carries (frame G).
    pub w_g: [f64; 2],
    pub grip: Grip,
    /// The plan's knot the law follows now.
    pub ref_knot: usize,
    /// Whether the law believes B is touched.
    pub contact: bool,
    /// The MPC step's time and iterations (NaN / 0 without one).
    pub solve_ms: f64,
    pub iterations: u32,
    /// How the state an MPC step was asked from at this tick (x̂, or the
    /// asynchronous loop's prediction) sits against what the model can hold
    /// (None: no step asked).
    pub asked: Option<Holding>,
    pub rt: RealTimeLog,
}

impl Action {
    /// A pivot-grip command with B touched, following the plan's knot
    /// `ref_knot` (no MPC step in it, nothing asynchronous): what the open
    /// loop and tracking send.
    fn pivot(p_g: [f64; 2], theta_g: f64, w_g: [f64; 2], ref_knot: usize) -> Self {
        Self {
            p_g,
            theta_g,
            w_g,
            grip: Grip::Pivot,
            ref_knot,
            contact: true,
            solve_ms: f64::NAN,
            iterations: 0,
            asked: None,
            rt: RealTimeLog::default(),
        }
    }

    /// [`Action::pivot`] towards the state `x` carrying `w_g`.
    fn toward(s: &Setup, x: [f64; 3], w_g: [f64; 2], ref_knot: usize) -> Self {
        Self::pivot(s.gripper_position(x, w_g), x[2], w_g, ref_knot)
    }
}

/// What the asynchronous MPC did at one step (defaults: nothing).
#[derive(Debug, Clone, Copy)]
pub struct RealTimeLog {
    /// Latency of the answer that arrived at this step (ms; NaN: none).
    pub latency_ms: f64,
    /// Knots since the applied answer's knot 0 (NaN: none applied).
    pub age_knots: f64,
    /// Answers dropped so far (late or failed), and of them the late ones
    /// (past the step budget; the rest came in time, failed).
    pub misses: usize,
    pub late: usize,
    /// The loop holds a safe command (too many misses in a row, or no
    /// answer young enough).
    pub holding: bool,
}

impl Default for RealTimeLog {
    fn default() -> Self {
        Self {
            latency_ms: f64::NAN,
            age_knots: f64::NAN,
            misses: 0,
            late: 0,
            holding: false,
        }
    }
}

/// Statistics of the MPC steps a law made.
#[derive(Debug, Clone, Default)]
pub struct MpcStats {
    /// Times of the solved steps (ms).
    pub solve_ms: Vec<f64>,
    /// Wall-clock time of the first step.
    pub since: Option<Instant>,
    /// Latencies of the asynchronous MPC's answers (ms), and its misses
    /// ([`RealTimeLog::misses`], [`RealTimeLog::late`]).
    pub latency_ms: Vec<f64>,
    pub misses: usize,
    pub late: usize,
}

impl MpcStats {
    /// Counts a dropped answer.
    fn miss(&mut self, late: bool) {
        self.misses += 1;
        self.late += usize::from(late);
    }

    /// A step's log with the counts so far.
    fn counted(&self, rt: RealTimeLog) -> RealTimeLog {
        RealTimeLog {
            misses: self.misses,
            late: self.late,
            ..rt
        }
    }
}

/// A control law: one [`Action`] per control step.
pub trait Controller {
    fn kind(&self) -> ControllerKind;
    fn act(&mut self, setup: &Setup, tick: &Tick) -> Action;
    /// On a real-time robot, before [`act`](Self::act) blocks on an MPC
    /// step: a command to keep the gripper moving while the step is solved,
    /// and how long that is expected to take (s). `None`: no step is due, or
    /// nothing to follow.
    fn bridge(&self, _setup: &Setup, _tick: &Tick) -> Option<(Action, f64)> {
        None
    }
    fn mpc_stats(&self) -> MpcStats {
        MpcStats::default()
    }
}

/// How the closed loop reaches its MPC.
pub enum MpcLink<'p> {
    /// Waits for each step (a lockstep robot waits for the loop too).
    Blocking(&'p mut dyn Planner),
    /// Posts steps to a solver thread and goes on (a real-time robot).
    Async(Box<AsyncMpc>),
}

/// The law for `kind`; the closed loop asks `mpc`.
pub fn controller<'p>(
    kind: ControllerKind,
    setup: &Setup,
    mpc: MpcLink<'p>,
) -> Box<dyn Controller + 'p> {
    match kind {
        ControllerKind::Open => Box::new(OpenLoop { anchor: None }),
        ControllerKind::Closed => Box::new(ClosedLoop::new(setup, mpc)),
    }
}

/// Replays the plan with the pivot grip, commanding the knot
/// `lead_knots` ahead (as the closed loop commands its MPC's), from where
/// the gripper starts: the plan's gripper motion is offset by where the
/// encoders put S at t = 0 against the plan's start (a robot replaying a
/// trajectory does not re-localise; after a slip in the grasp this offset
/// is the slipped tool's).
pub struct OpenLoop {
    anchor: Option<[f64; 2]>,
}

impl Controller for OpenLoop {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Open
    }

    fn act(&mut self, s: &Setup, tick: &Tick) -> Action {
        let knot = s.knot(tick.t);
        let next = (knot + s.lead_knots).min(s.last());
        let x = s.plan.state(next);
        let anchor = *self
            .anchor
            .get_or_insert_with(|| sub(tick.reading.p_s, kinematics(s.sc, s.plan.state(0)).p_s));
        let w = s.plan.w_g[s.force_knot(knot, next)];
        Action {
            solve_ms: 0.0,
            ..Action::pivot(add(s.gripper_position(x, w), anchor), x[2], w, knot)
        }
    }
}

/// Where the closed loop is.
#[derive(Debug, Clone, Copy)]
pub enum Phase {
    /// B is not (yet) touched: re-approach along the tool's axis with a firm
    /// grip, the plan's reference held at its start, until the estimate is
    /// valid and the face presses on B ([`Approach::done`]).
    Approaching(Approach),
    /// B was touched at `since` (s): the MPC tracks the plan from then on.
    Tracking { since: f64 },
}

/// The tactile closed loop: estimator → MPC → command.
pub struct ClosedLoop<'p> {
    mpc: MpcLink<'p>,
    phase: Phase,
    tracker: Tracker,
}

/// What the tracking phase carries from step to step.
struct Tracker {
    /// The next MPC step's warm start, at knot `warm_knot` (as answers are
    /// stamped: [`Setup::knot_at`]).
    warm: Warm,
    warm_knot: usize,
    /// The force of the last MPC command, which [`Tracker::hold`] keeps.
    held_force: [f64; 2],
    /// The blocking loop's last solved step.
    solved: Option<Solved>,
    /// The integral action's offset of the blocking loop's commands (W, m;
    /// [`OffPaper::integral`]).
    offset: [f64; 2],
    /// How long the blocking loop's steps took, asked to answered (s).
    waits: Vec<f64>,
    stats: MpcStats,
}

/// One solved step of the blocking loop.
struct Solved {
    /// When it was asked (s since tracking began): its knot 0's time.
    at: f64,
    /// The last command's target as a fractional knot of it: its lead, or
    /// [`Tracker::between`]'s.
    target: f64,
    trajectory: Trajectory,
    /// It stepped from x̂, not from the nearest holdable state
    /// ([`OffPaper::nearest`]).
    from_x_hat: bool,
}

impl Solved {
    /// θ_O where this answer puts the object `elapsed` s into tracking,
    /// `dt` s a knot, counted from when its x̂ was read (its knot 0), not
    /// from its stamp: the stamp rounds that time to a knot, and in real time
    /// a loop whose ticks fell half a knot off the knots misread each step's
    /// shortfall by half a knot's motion, the same way for seconds.
    fn theta_o_at(&self, elapsed: f64, dt: f64) -> f64 {
        interpolate(&self.trajectory, self.knots_at(elapsed, dt)).0[0]
    }

    /// Knots of this answer from when it was asked to `elapsed` s into
    /// tracking (0 before).
    fn knots_at(&self, elapsed: f64, dt: f64) -> f64 {
        ((elapsed - self.at) / dt).max(0.0)
    }
}

impl<'p> ClosedLoop<'p> {
    pub fn new(s: &Setup, mpc: MpcLink<'p>) -> Self {
        Self {
            mpc,
            phase: Phase::Approaching(Approach::default()),
            tracker: Tracker {
                warm: Some(WarmStart::at(s.plan_x.to_vec(), None)),
                warm_knot: 0,
                held_force: s.plan.w_g[0],
                solved: None,
                offset: [0.0; 2],
                waits: Vec::new(),
                stats: MpcStats::default(),
            },
        }
    }
}

impl Tracker {
    /// Moves the warm start from `warm_knot` to knot `k`.
    fn move_warm_to(&mut self, s: &Setup, k: usize) {
        if let Some(w) = self.warm.take() {
            let by = k.saturating_sub(self.warm_knot);
            self.warm = Some(WarmStart::shifted(s.layout, w.x(), w.multipliers(), by));
        }
        self.warm_knot = k;
    }

    /// After a dropped answer for knot `k`, the next step starts from the
    /// plan at that knot, as M1 does (a stale warm start, shifted further at
    /// every miss, kept real-time runs from recovering).
    fn restart_from_plan(&mut self, s: &Setup, k: usize) {
        self.warm = Some(WarmStart::shifted(s.layout, s.plan_x, None, k));
        self.warm_knot = k;
    }

    /// Between the blocking loop's steps (a loop faster than
    /// [`Setup::mpc_every_knots`]): the last answer at the present time plus
    /// the lead, interpolated, counted from when it was asked as
    /// [`Solved::theta_o_at`] does (counted from its stamp, that time rounded
    /// to a knot, an answer asked off the knots was followed up to half a
    /// knot off); `None` when a step is due. No age bound: the next step is
    /// due long before.
    fn between(&mut self, s: &Setup, elapsed: f64) -> Option<Action> {
        let last = self.solved.as_mut()?;
        if s.mpc_due(elapsed - last.at) {
            return None;
        }
        let j = s.lead_knots.max(1) as f64 + last.knots_at(elapsed, s.sc.dt);
        last.target = j;
        let (x, w) = interpolate(&last.trajectory, j);
        Some(Action {
            rt: self.stats.counted(RealTimeLog::default()),
            ..self.toward(s, x, w, s.knot(elapsed))
        })
    }

    /// What [`Controller::bridge`] sends in the blocking loop when a step is
    /// due `elapsed` s into tracking: the last answer followed on, at its
    /// pace, from the last command's target, reached at `until` (s into
    /// tracking), for the step's expected time, the median of the last 9
    /// waits (at most the step's budget, after which it is dropped). Without
    /// it the gripper stood still while each step was solved and then made
    /// the whole step's motion in what was left of the period (a quarter of
    /// it at least): at 4 to 6 times the plan's speed once steps took most of
    /// it, the object rocked and the next steps took longer still, until B
    /// was lost (README, "Real time"). Bridging at most a period, and from
    /// where the target would be a period after the last command was asked,
    /// left the same stop-and-go where steps outlast the period (20 Hz).
    fn bridge(&self, s: &Setup, elapsed: f64, until: f64) -> Option<(Action, f64)> {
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

    /// [`Action::toward`], the gripper moved by the integral action's offset.
    fn toward(&self, s: &Setup, x: [f64; 3], w_g: [f64; 2], ref_knot: usize) -> Action {
        let a = Action::toward(s, x, w_g, ref_knot);
        Action {
            p_g: add(a.p_g, self.offset),
            ..a
        }
    }

    /// Integral action ([`OffPaper::integral`], the blocking loop), once
    /// per MPC step `elapsed` s into tracking: adds L times B's shortfall to
    /// the commands' offset, from where the last solved answer puts B now,
    /// without the lead, to where x̂ has it. The model's p_S lies off the
    /// plant's S (x̂'s error, B off the tool's tip), a steady offset that
    /// MODEL.md's MPC, a function of x̂ alone, does not remove. B's
    /// shortfall, not S's: θ̂_T is the tactile reading's, noisier than θ̂_O.
    /// Only after an answer from x̂: one from the nearest holdable state
    /// starts off x̂ by that state's gap, which is no shortfall of the plant
    /// (counted, it walked the gripper back after a 20° slip and lost B).
    fn integrate(&mut self, s: &Setup, tick: &Tick, elapsed: f64) {
        let l = s.off_paper.integral;
        let Some(last) = self.solved.as_ref() else {
            return;
        };
        if l == 0.0 || !tick.estimate_valid || !last.from_x_hat {
            return;
        }
        let expected = last.theta_o_at(elapsed, s.sc.dt);
        let short = shortfall(s.sc, expected, x_hat(tick));
        self.offset = add(self.offset, [l * short[0], l * short[1]]);
    }

    /// What either loop commands with no answer to apply: the gripper kept
    /// where it was sent, with the force last applied, and turned so that the
    /// grasp's angle θ_T − θ_G goes back towards the plan's at knot `k`, at
    /// the rate limit. Holding the last answer instead kept failing: after a
    /// contact the MPC had let the grasp turn to θ_T − θ_G ≈ 54° (the plan
    /// keeps it within 27°), where no step from x̂ could be solved, and the
    /// loop held a stale force until the end (measured on R1 with a 0.5 N
    /// contact for 1.5 s).
    fn hold(&self, s: &Setup, tick: &Tick, k: usize) -> Action {
        let target = x_hat(tick)[1] - (s.plan.theta_t[k] - s.plan.theta_g[k]);
        let max_turn = s.sc.rate[2] * s.period / s.sc.dt;
        let turn = (target - tick.command.1).clamp(-max_turn, max_turn);
        Action::pivot(tick.command.0, tick.command.1 + turn, self.held_force, k)
    }

    /// One MPC step at the plan's knot `k` (`elapsed` s into tracking),
    /// waiting for it.
    fn track(&mut self, s: &Setup, tick: &Tick, elapsed: f64, planner: &mut dyn Planner) -> Action {
        let (k, stamp) = (s.knot(elapsed), s.knot_at(elapsed));
        let x_hat = x_hat(tick);
        let reference = reference_from_plan(&s.plan.theta_o, k, s.last());
        self.move_warm_to(s, stamp);
        self.integrate(s, tick, elapsed);
        self.stats.since.get_or_insert_with(Instant::now);
        let segment = s.segment(tick.segment, x_hat[0]);
        let scenario = segment.as_ref().unwrap_or(s.sc);
        let from = holding(scenario, x_hat);
        let step = MpcStep {
            scenario,
            x_hat,
            reference: &reference,
            warm: self.warm.clone(),
            grasp_weight: s.off_paper.grasp_weight,
        };
        let nearest = from_nearest(&from, s.off_paper.nearest);
        let asked = Instant::now();
        let answer = mpc_step(planner, step, s.budget, nearest);
        let waited = asked.elapsed();
        self.waits.push(waited.as_secs_f64());
        let late = s.late(waited);
        let (command, solve_ms, iterations, held) = match answer {
            Ok(step) if !late && s.usable(&step) => {
                self.stats.solve_ms.push(step.solve_ms);
                self.warm = Some(WarmStart::at(step.x, Some(step.multipliers)));
                let lead = s.lead_knots.clamp(1, step.trajectory.knots() - 1);
                let x1 = step.trajectory.state(lead);
                let w = step.trajectory.w_g[s.force_knot(0, lead)];
                self.held_force = w;
                self.solved = Some(Solved {
                    at: elapsed,
                    target: lead as f64,
                    trajectory: step.trajectory,
                    from_x_hat: !nearest,
                });
                let command = self.toward(s, x1, w, k);
                (command, step.solve_ms, step.iterations, false)
            }
            // No answer within the step's budget, or a failed one.
            other => {
                self.stats.miss(late);
                self.solved = None;
                self.restart_from_plan(s, stamp);
                let (ms, its) = other.map_or((f64::NAN, 0), |s| (s.solve_ms, s.iterations));
                (self.hold(s, tick, k), ms, its, true)
            }
        };
        Action {
            solve_ms,
            iterations,
            asked: Some(from),
            rt: self.stats.counted(RealTimeLog {
                holding: held,
                ..RealTimeLog::default()
            }),
            ..command
        }
    }
}

impl Controller for ClosedLoop<'_> {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Closed
    }

    fn act(&mut self, s: &Setup, tick: &Tick) -> Action {
        if tick.estimate_valid && matches!(self.phase, Phase::Approaching(a) if a.done()) {
            self.phase = Phase::Tracking { since: tick.t };
        }
        match self.phase {
            // Only the approach grips firmly: the plan and the MPC assume a
            // pivoting grasp.
            Phase::Approaching(ref mut approach) => Action {
                p_g: approach.next(tick.estimator, tick.theta_o, tick.command.0, &tick.obs),
                theta_g: tick.command.1,
                w_g: [0.0; 2],
                grip: Grip::Firm,
                ref_knot: 0,
                contact: false,
                solve_ms: 0.0,
                iterations: 0,
                asked: None,
                rt: RealTimeLog::default(),
            },
            // The closed loop's clock starts when B is touched.
            Phase::Tracking { since } => match &mut self.mpc {
                MpcLink::Blocking(planner) => {
                    let elapsed = tick.t - since;
                    match self.tracker.between(s, elapsed) {
                        Some(a) => a,
                        None => self.tracker.track(s, tick, elapsed, &mut **planner),
                    }
                }
                MpcLink::Async(link) => self.tracker.track_async(s, tick, since, link),
            },
        }
    }

    fn bridge(&self, s: &Setup, tick: &Tick) -> Option<(Action, f64)> {
        match (&self.mpc, &self.phase) {
            (MpcLink::Blocking(_), Phase::Tracking { since }) => {
                self.tracker
                    .bridge(s, tick.t - since, tick.command_until - since)
            }
            _ => None,
        }
    }

    fn mpc_stats(&self) -> MpcStats {
        self.tracker.stats.clone()
    }
}

/// How far B falls short (W, m) at x̂ of where it is with θ_O = `expected`:
/// the model's p_S at the two, the angles of the tool and the gripper x̂'s.
fn shortfall(sc: &Scenario, expected: f64, x_hat: [f64; 3]) -> [f64; 2] {
    let at = |theta_o| kinematics(sc, [theta_o, x_hat[1], x_hat[2]]).p_s;
    sub(at(expected), at(x_hat[0]))
}

/// x̂ = (θ_O estimated, θ_T = θ_G + θ_S + δ, θ_G) from a tick.
fn x_hat(tick: &Tick) -> [f64; 3] {
    let r = tick.reading;
    [
        tick.theta_o,
        r.theta_g + tick.obs.theta_s + tick.estimator.delta,
        r.theta_g,
    ]
}

/// What the next MPC step is expected to take, in `times`' unit: the
/// median of the last 9 (`None` before the first).
fn expected(times: &[f64]) -> Option<f64> {
    let recent = &times[times.len().saturating_sub(9)..];
    (!recent.is_empty()).then(|| crate::stats::median(recent))
}

/// The closed loop's end of the solver thread.
pub struct AsyncMpc {
    pub jobs: std::sync::mpsc::Sender<(Job, Instant)>,
    pub answers: std::sync::mpsc::Receiver<super::realtime::Answer>,
    pub config: RealTimeConfig,
    in_flight: bool,
    /// The newest answer applied: its knot and trajectory.
    newest: Option<(usize, Trajectory)>,
    consecutive_misses: usize,
    /// When the last step was posted (s since tracking began).
    posted_at: Option<f64>,
}

impl AsyncMpc {
    pub fn new(
        jobs: std::sync::mpsc::Sender<(Job, Instant)>,
        answers: std::sync::mpsc::Receiver<super::realtime::Answer>,
        config: RealTimeConfig,
    ) -> Self {
        Self {
            jobs,
            answers,
            config,
            in_flight: false,
            newest: None,
            consecutive_misses: 0,
            posted_at: None,
        }
    }
}

impl Tracker {
    /// The real-time step: take what arrived, post the next step if none is
    /// being solved, command from the newest answer at the present knot.
    fn track_async(&mut self, s: &Setup, tick: &Tick, since: f64, link: &mut AsyncMpc) -> Action {
        let mut rt = RealTimeLog::default();
        let mut asked = None;
        let (answers, gone) = arrived(&link.answers);
        for a in answers {
            link.in_flight = false;
            let ms = a.latency.as_secs_f64() * 1e3;
            self.stats.latency_ms.push(ms);
            rt.latency_ms = ms;
            let late = s.late(a.latency);
            match a.result {
                Ok(step) if !late && s.usable(&step) => {
                    self.stats.solve_ms.push(step.solve_ms);
                    self.warm = Some(WarmStart::at(step.x, Some(step.multipliers)));
                    self.warm_knot = a.knot;
                    link.newest = Some((a.knot, step.trajectory));
                    link.consecutive_misses = 0;
                }
                _ => {
                    self.stats.miss(late);
                    link.consecutive_misses += 1;
                    self.restart_from_plan(s, a.knot);
                }
            }
        }
        let elapsed = tick.t - since;
        let k_now = s.knot(elapsed);
        let due = link.posted_at.is_none_or(|t0| s.mpc_due(elapsed - t0));
        if !link.in_flight && !gone && due {
            link.posted_at = Some(elapsed);
            // Post for the knot the answer is expected at, from the state
            // predicted for then.
            let latency =
                expected(&self.stats.latency_ms).map_or(link.config.initial_latency, |ms| ms / 1e3);
            let (k_at, k_then) = (s.knot_at(elapsed), s.knot_at(elapsed + latency));
            let x0 = x_hat(tick);
            let x_pred = match &link.newest {
                Some((k0, traj)) => predict(x0, traj, *k0, k_at, k_then),
                None => predict(x0, s.plan, 0, k_at, k_then),
            };
            self.move_warm_to(s, k_then);
            let segment = s.segment(tick.segment, x_pred[0]);
            let from = holding(segment.as_ref().unwrap_or(s.sc), x_pred);
            let job = Job {
                x_hat: x_pred,
                reference: reference_from_plan(&s.plan.theta_o, k_then, s.last()),
                warm: self.warm.clone(),
                knot: k_then,
                budget: s.budget,
                segment,
                off_paper: s.off_paper,
                nearest: from_nearest(&from, s.off_paper.nearest),
            };
            asked = Some(from);
            self.stats.since.get_or_insert_with(Instant::now);
            link.in_flight = link.jobs.send((job, Instant::now())).is_ok();
        }
        let kf = elapsed / s.sc.dt;
        let applied = link
            .newest
            .as_ref()
            .filter(|_| link.consecutive_misses < link.config.max_misses)
            .and_then(|(k0, traj)| {
                let j = index_in(*k0, kf, s.lead_knots, link.config.max_age_knots)?;
                let age = (kf - *k0 as f64).max(0.0);
                Some((
                    interpolate(traj, j).0,
                    interpolate(traj, s.force_knot(age, j)).1,
                    age,
                ))
            });
        let command = match applied {
            Some((x, w, age)) => {
                rt.age_knots = age;
                self.held_force = w;
                self.toward(s, x, w, k_now)
            }
            // Nothing young enough yet (the first answer is on its way):
            // keep the gripper where it is commanded.
            None if link.newest.is_none() && self.stats.misses == 0 => {
                Action::pivot(tick.command.0, tick.command.1, [0.0; 2], k_now)
            }
            None => {
                rt.holding = true;
                self.hold(s, tick, k_now)
            }
        };
        Action {
            asked,
            rt: self.stats.counted(rt),
            ..command
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    /// B turns about A on a circle of radius |^O r_B|: from θ_O to θ_O + Δ
    /// it moves along the chord, 2 |r_B| sin(Δ/2) long, at the angle
    /// β + θ_O + Δ/2 + 90° (β: ^O r_B's angle); the tool's and the gripper's
    /// angles, held, move S as B.
    #[test]
    fn the_shortfall_is_bs_chord_on_its_circle_about_a() {
        let sc = Scenario::r1().unwrap();
        let (r, beta) = (0.06f64.hypot(0.12), 0.12f64.atan2(0.06));
        let (from, by) = (5f64.to_radians(), 1f64.to_radians());
        let x_hat = [from, 140f64.to_radians(), 120f64.to_radians()];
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
            lead_knots: 4,
            mpc_every_knots: 1.0,
            off_paper: OffPaper::default(),
        }
    }

    /// A tracker whose last answer, [`ramp`], was asked `at` s into tracking
    /// and sent the gripper to its knot 4, the lead.
    fn answered_at(at: f64) -> Tracker {
        Tracker {
            warm: None,
            warm_knot: 0,
            held_force: [0.0; 2],
            solved: Some(Solved {
                at,
                target: 4.0,
                trajectory: ramp(),
                from_x_hat: true,
            }),
            offset: [0.0; 2],
            waits: vec![0.03, 0.05, 0.04],
            stats: MpcStats::default(),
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
        let a = tracker.between(&s, 0.2).expect("no step is due at 0.2 s");
        assert_theta_g(&a, 4.5);
        // The bridge at the next step goes on from that command's target.
        let target = tracker.solved.as_ref().map_or(f64::NAN, |a| a.target);
        assert!((target - 4.5).abs() < 1e-9, "{target}");
        assert!(tracker.between(&s, 0.25).is_none(), "a step is due");
    }
}
