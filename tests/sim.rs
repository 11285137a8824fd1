//! Episodes on the simulated robot (rapier2d), judged by its ground truth.
mod common;
use common::server::Server;
use std::time::Duration;
use tactool::daemon::{
    run_episode as run, ControllerKind as Controller, EpisodeConfig, EpisodeResult, InProcess,
    Planner, Step,
};
use tactool::daemon::{ControllerConfig, MpcMode};
use tactool::model::holding::holding;
use tactool::model::mpc::MpcStep;
use tactool::model::{Scenario, Trajectory};
use tactool::robot::{Disturbances, SimRobot};
use tactool::service::client::GrpcPlanner;
use tactool::sim::Push;

fn episode(controller: Controller, slip_deg: f64, seed: u64) -> EpisodeResult {
    let cfg = EpisodeConfig {
        controller,
        seed,
        ..EpisodeConfig::paper()
    };
    on_r1(&cfg, slip_deg)
}

/// An episode of `cfg` on R1 in process, the tool slipped `slip_deg` before
/// contact, the robot seeded as the episode.
fn on_r1(cfg: &EpisodeConfig, slip_deg: f64) -> EpisodeResult {
    let sc = Scenario::r1().unwrap();
    run(
        &sc,
        cfg,
        &mut InProcess::default(),
        &mut robot(&sc, slip_deg, cfg.seed),
    )
    .unwrap()
}

fn robot(sc: &Scenario, slip_deg: f64, seed: u64) -> SimRobot {
    let d = Disturbances {
        start: tactool::sim::Start {
            slip: slip_deg.to_radians(),
            ..Default::default()
        },
        ..Disturbances::default()
    };
    SimRobot::new(sc, &d, seed, 30.0)
}

#[test]
fn open_loop_without_disturbance_succeeds_and_the_estimator_follows() {
    let r = episode(Controller::Open, 0.0, 1);
    assert!(r.summary.success, "{:?}", r.summary.failure);
    assert!((r.summary.final_theta_o - 20f64.to_radians()).abs() < 2f64.to_radians());
    // The estimator, from encoders and tactile θ_S only, within 1° of the
    // simulator's ground truth over the whole run.
    assert!(
        r.summary.max_estimator_error_deg < 1.0,
        "{}°",
        r.summary.max_estimator_error_deg
    );
    assert!(r.log.iter().all(|l| l.estimator_valid));
}

#[test]
fn after_a_forced_contact_loss_the_estimator_flags_itself_invalid() {
    // A 1 N push to the left at 3 s drags A across the table (μ_A = 0.6
    // holds only about 0.6 N of friction at that load).
    let sc = Scenario::r1().unwrap();
    let d = Disturbances {
        pushes: vec![Push {
            at: 3.0,
            duration: 0.2,
            force: [-1.0, 0.0],
            point: None,
        }],
        ..Disturbances::default()
    };
    let cfg = EpisodeConfig {
        controller: Controller::Open,
        ..EpisodeConfig::paper()
    };
    let mut robot = SimRobot::new(&sc, &d, 1, 30.0);
    let r = run(&sc, &cfg, &mut InProcess::default(), &mut robot).unwrap();
    assert!(!r.summary.success);
    assert!(r
        .summary
        .failure
        .as_deref()
        .unwrap_or_default()
        .contains("contact A slid"));
    // Valid while the contacts stick; invalid within 0.3 s of the push.
    assert!(r
        .log
        .iter()
        .filter(|l| l.t < 3.0)
        .all(|l| l.estimator_valid));
    let after: Vec<_> = r.log.iter().filter(|l| l.t >= 3.0 && l.t <= 3.3).collect();
    assert!(after.iter().any(|l| !l.estimator_valid));
}

#[test]
fn the_same_seed_gives_the_same_episode() {
    let (a, b) = (
        episode(Controller::Open, 0.0, 7),
        episode(Controller::Open, 0.0, 7),
    );
    assert_eq!(a.summary.final_theta_o, b.summary.final_theta_o);
    assert_eq!(a.log.len(), b.log.len());
    for (x, y) in a.log.iter().zip(&b.log) {
        assert_eq!(
            (x.theta_o_true, x.theta_o_est, x.theta_s_est),
            (y.theta_o_true, y.theta_o_est, y.theta_s_est)
        );
    }
    // Another seed changes the tactile noise, so the estimates differ.
    let c = episode(Controller::Open, 0.0, 8);
    assert!(a
        .log
        .iter()
        .zip(&c.log)
        .any(|(x, y)| x.theta_s_est != y.theta_s_est));
}

#[test]
fn closed_loop_without_disturbance_succeeds() {
    let r = episode(Controller::Closed, 0.0, 1);
    assert!(r.summary.success, "{:?}", r.summary.failure);
    assert!(r.summary.mpc_median_ms > 0.0);
    assert!(
        r.summary.max_estimator_error_deg < 1.5,
        "{}°",
        r.summary.max_estimator_error_deg
    );
}

#[test]
fn after_a_grasp_slip_closed_loop_succeeds_where_open_loop_fails() {
    // The tool turned 10° in the grasp: its tip is 3 cm off B. Replaying the
    // plan never brings the tool's face onto B; the closed loop sees θ_S on
    // the pads, re-approaches B along the tool's axis and re-plans from the
    // slipped tool angle (MODEL.md's M1 situation, at knot 0).
    let open = episode(Controller::Open, 10.0, 1);
    assert!(!open.summary.success);
    let f = open.summary.failure.clone().unwrap_or_default();
    assert!(f.contains("contact B"), "{f}");
    assert!((open.summary.final_theta_o - 20f64.to_radians()).abs() > 2f64.to_radians());
    let closed = episode(Controller::Closed, 10.0, 1);
    assert!(closed.summary.success, "{:?}", closed.summary.failure);
    // The approach took some knots before the MPC started.
    let first = closed.log.iter().position(|l| l.contact).unwrap_or(0);
    assert!(first > 0 && !closed.log[0].estimator_valid);
    assert_hands_over_pressing_on_b(&closed);
}

#[test]
fn after_a_slip_the_other_way_the_closed_loop_hands_over_only_with_the_face_on_b() {
    // Turned −10°, the tool's tip starts 3 cm off B on the other side. The
    // estimator's fit is valid a few millimetres short of B; the MPC must
    // not start before the face presses on B, or B slides along the face.
    let closed = episode(Controller::Closed, -10.0, 1);
    assert!(closed.summary.success, "{:?}", closed.summary.failure);
    assert_hands_over_pressing_on_b(&closed);
}

/// The re-approach moves at most a knot's way a knot, whatever the loop's
/// rate: from the stand-off 1 cm back along the tool's axis, at 1 mm a knot
/// of 0.1 s, the tool's face reaches B no sooner than 1 s after the start.
/// A 50 Hz loop that moved a knot's way at every step reached it at 0.3 s,
/// 5 mm along the face from B, and its estimate of θ_O started 2.6° off.
#[test]
fn at_50_hz_the_re_approach_after_a_slip_is_as_slow_as_at_the_knot_rate() {
    let mut control = ControllerConfig::default();
    control.mpc.rate_hz = Some(50.0);
    control.mpc.scheme = tactool::model::rti::Scheme::Rti;
    let cfg = EpisodeConfig {
        controller: Controller::Closed,
        seed: 1,
        control,
        ..EpisodeConfig::paper()
    };
    let r = on_r1(&cfg, 10.0);
    assert!(r.summary.success, "{:?}", r.summary.failure);
    let touched = r.truth.iter().find(|t| t.contact_b).expect("B touched");
    assert!(touched.t >= 1.0, "B touched at {} s", touched.t);
    assert_hands_over_pressing_on_b(&r);
}

/// At the first tracking step the plant's B is touched, and it stays within
/// 2.5 mm of the tool's tip from then on (half the judge's 5 mm).
fn assert_hands_over_pressing_on_b(r: &EpisodeResult) {
    let Some(first) = r.log.iter().find(|l| l.contact) else {
        panic!("never tracked");
    };
    let after = || r.truth.iter().filter(|t| t.t >= first.t);
    let at = after().next().expect("truth after the hand-over");
    assert!(
        at.contact_b,
        "B not touched at the hand-over, t = {}",
        first.t
    );
    let slide = after().map(|t| t.slide_b).fold(0.0, f64::max);
    assert!(slide < 2.5e-3, "B slid {} mm along the face", slide * 1e3);
}

#[test]
fn closed_loop_over_grpc_is_the_in_process_episode() {
    // Two processes: the Planner service, and this controller asking it for
    // every plan and MPC step (each step's warm start travels both ways).
    let server = Server::start(&["--workers", "1"]);
    let sc = Scenario::r1().unwrap();
    let cfg = EpisodeConfig {
        ..EpisodeConfig::paper()
    };
    let mut planner = GrpcPlanner::connect(&server.url()).unwrap();
    let remote = run(&sc, &cfg, &mut planner, &mut robot(&sc, 0.0, cfg.seed)).unwrap();
    assert_is_the_in_process_episode(&remote, cfg.seed);
}

/// `remote` (planned over gRPC) succeeded and is, step for step, the
/// in-process closed-loop episode of `seed`.
fn assert_is_the_in_process_episode(remote: &EpisodeResult, seed: u64) {
    let local = episode(Controller::Closed, 0.0, seed);
    assert!(remote.summary.success, "{:?}", remote.summary.failure);
    assert_eq!(remote.summary.steps, local.summary.steps);
    assert!((remote.summary.final_theta_o - local.summary.final_theta_o).abs() < 1e-9);
    // A step the solver could not finish reports no iterations over gRPC
    // (the status is an error); compare the answered ones.
    for (a, b) in remote.log.iter().zip(&local.log) {
        assert_eq!(a.theta_o_est, b.theta_o_est, "step {}", a.knot);
        if a.iterations > 0 {
            assert_eq!(a.iterations, b.iterations, "step {}", a.knot);
        }
    }
}

#[test]
fn two_replicas_balance_the_steps_and_one_stopped_mid_episode_costs_nothing() {
    // Two servers; the controller spreads its steps over both and, when the
    // first is killed at step 40, goes on with the second.
    let metrics = common::server::free_addr();
    let mut a = Server::start(&["--workers", "1"]);
    let b = Server::start(&["--workers", "1", "--metrics", &metrics]);
    let sc = Scenario::r1().unwrap();
    let cfg = EpisodeConfig::paper();
    let mut planner = GrpcPlanner::connect(&format!("{},{}", a.addr, b.addr)).unwrap();
    assert_eq!(planner.replicas().len(), 2);
    let mut robot = robot(&sc, 0.0, cfg.seed);
    let r = tactool::daemon::run_episode_with(&sc, &cfg, &mut planner, &mut robot, &mut |l| {
        if l.knot == 40 {
            let _ = a.child.kill();
            let _ = a.child.wait();
        }
    })
    .unwrap();
    // The stateless service gives the same episode whichever replica
    // answers each step, and no step was lost to the stopped one.
    assert_is_the_in_process_episode(&r, cfg.seed);
    let solved = r.log.iter().filter(|l| l.iterations > 0).count();
    // B answered every step after the kill and about half of those before.
    let body = common::http_get(&metrics, "/metrics");
    let served: usize = body
        .lines()
        .find(|l| l.starts_with(r#"tactool_requests_total{method="SolveMpcStep",code="Ok"}"#))
        .and_then(|l| l.rsplit(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    assert!(
        served > solved - 40 && served < solved - 10,
        "B served {served} of {solved} steps"
    );
}

/// A planner whose MPC steps take far longer than a knot.
struct Stalled(InProcess);

impl tactool::daemon::Planner for Stalled {
    fn plan(&mut self, sc: &Scenario) -> anyhow::Result<(tactool::model::Trajectory, Vec<f64>)> {
        self.0.plan(sc)
    }
    fn step(
        &mut self,
        step: tactool::model::mpc::MpcStep<'_>,
        budget: Option<std::time::Duration>,
    ) -> anyhow::Result<tactool::daemon::Step> {
        std::thread::sleep(std::time::Duration::from_millis(400));
        self.0.step(step, budget)
    }
}

/// R1's closed loop with the MPC off the loop, on the lockstep plant.
fn asynchronous_on_lockstep(planner: &mut (dyn Planner + Send)) -> EpisodeResult {
    let sc = Scenario::r1().unwrap();
    let mut cfg = EpisodeConfig::paper();
    cfg.control.mpc.mode = MpcMode::Asynchronous;
    // The plan and its hold only, whatever the object does (171 steps).
    cfg.recovery = None;
    run(&sc, &cfg, planner, &mut robot(&sc, 0.0, 1)).unwrap()
}

#[test]
fn a_stalled_solver_makes_the_async_loop_hold_not_block() {
    let t0 = std::time::Instant::now();
    let r = asynchronous_on_lockstep(&mut Stalled(InProcess::default()));
    // Every step of the episode ran: the loop did not wait for the solver
    // (171 steps at 0.4 s would take over a minute).
    assert_eq!(r.summary.steps, 171);
    assert!(t0.elapsed().as_secs_f64() < 40.0, "{:?}", t0.elapsed());
    // On the lockstep plant an answer is many knots old when it arrives:
    // none is applied, and the loop says it holds.
    let max_age = ControllerConfig::default().safety.max_age_knots as f64;
    assert!(r
        .log
        .iter()
        .all(|l| l.age_knots.is_nan() || l.age_knots <= max_age));
    assert!(r.log.iter().any(|l| l.holding), "never reported holding");
    assert!(
        r.summary.mpc_latency_p50_ms >= 400.0,
        "{}",
        r.summary.mpc_latency_p50_ms
    );
}

/// The lockstep simulator reporting a real-time clock: the loop gives each MPC
/// step its budget, and the robot's time still moves only when waited for
/// (0.1 s a step, whatever the step took: the episode's clock check is off).
struct RealTimeClaim(SimRobot);

impl tactool::robot::Robot for RealTimeClaim {
    fn real_time(&self) -> bool {
        true
    }
    fn tactile_reference(
        &mut self,
    ) -> Result<tactool::tactile::TactileFrame, tactool::robot::RobotError> {
        self.0.tactile_reference()
    }
    fn grasp_stiffness(&mut self) -> Result<f64, tactool::robot::RobotError> {
        self.0.grasp_stiffness()
    }
    fn speed_limits(&mut self) -> Result<tactool::robot::SpeedLimits, tactool::robot::RobotError> {
        self.0.speed_limits()
    }
    fn read(&mut self) -> Result<tactool::robot::Reading, tactool::robot::RobotError> {
        self.0.read()
    }
    fn command(
        &mut self,
        c: &tactool::robot::GripperCommand,
    ) -> Result<(), tactool::robot::RobotError> {
        self.0.command(c)
    }
    fn wait(&mut self, seconds: f64) -> Result<(), tactool::robot::RobotError> {
        self.0.wait(seconds)
    }
    fn truth_log(&mut self) -> Result<Vec<tactool::sim::Truth>, tactool::robot::RobotError> {
        self.0.truth_log()
    }
}

/// Answers every MPC step `delay` after it is asked, whatever the loop's
/// budget (as over a slow link): solved in full, or with `replay` the first
/// step's solution again (solved, and cheap: answers dropped at every step
/// leave each step far from its warm start); or at once with an error when
/// `fail`. Counts the steps asked.
struct Answering {
    delay: Duration,
    replay: bool,
    fail: bool,
    asked: usize,
    first: Option<Step>,
}

impl Answering {
    fn new(delay_ms: u64, replay: bool, fail: bool) -> Self {
        Self {
            delay: Duration::from_millis(delay_ms),
            replay,
            fail,
            asked: 0,
            first: None,
        }
    }
}

impl Planner for Answering {
    fn plan(&mut self, sc: &Scenario) -> anyhow::Result<(Trajectory, Vec<f64>)> {
        InProcess::default().plan(sc)
    }
    fn step(&mut self, step: MpcStep<'_>, _budget: Option<Duration>) -> anyhow::Result<Step> {
        self.asked += 1;
        anyhow::ensure!(!self.fail, "refused");
        std::thread::sleep(self.delay);
        if !self.replay {
            return InProcess::default().step(step, None);
        }
        let first = match self.first.take() {
            Some(s) => s,
            None => InProcess::default().step(step, None)?,
        };
        anyhow::ensure!(first.solved, "the first step failed");
        let again = Step {
            trajectory: first.trajectory.clone(),
            x: first.x.clone(),
            multipliers: first.multipliers.clone(),
            ..first
        };
        self.first = Some(first);
        Ok(again)
    }
}

/// A closed-loop episode on R1 (tool slipped `slip_deg` before contact) with
/// this planner and step budget, blocking or asynchronous, on the lockstep
/// plant claiming real time, with the clock checks off.
fn claimed_real_time(
    planner: &mut Answering,
    budget: Duration,
    asynchronous: bool,
    slip_deg: f64,
) -> EpisodeResult {
    let sc = Scenario::r1().unwrap();
    let mut cfg = EpisodeConfig::paper();
    // The plan and its hold only: these runs count steps and misses, and
    // the object, its steps refused, never reaches the goal.
    cfg.recovery = None;
    let c = &mut cfg.control;
    c.mpc.mode = if asynchronous {
        MpcMode::Asynchronous
    } else {
        MpcMode::Blocking
    };
    c.safety.step_budget_ms = budget.as_secs_f64() * 1e3;
    // The clock checks off (the lockstep plant only claims real time).
    c.safety.clock_max_jump_s = f64::INFINITY;
    c.safety.clock_max_stall_s = f64::INFINITY;
    let robot = &mut RealTimeClaim(robot(&sc, slip_deg, 1));
    let r = run(&sc, &cfg, planner, robot).unwrap();
    assert!(r.summary.stopped.is_none(), "{:?}", r.summary.stopped);
    r
}

/// (misses, late) of such an episode without slip.
fn misses(planner: &mut Answering, budget: Duration, asynchronous: bool) -> (usize, usize) {
    let r = claimed_real_time(planner, budget, asynchronous, 0.0);
    let last = r.log.last().unwrap();
    assert_eq!(
        (last.misses, last.late),
        (r.summary.mpc_misses, r.summary.mpc_late)
    );
    (r.summary.mpc_misses, r.summary.mpc_late)
}

#[test]
fn a_miss_is_counted_late_only_when_its_answer_came_after_the_step_budget() {
    let budget = Duration::from_millis(10);
    for asynchronous in [false, true] {
        // Every answer, solved, 12 ms after it was asked with a 10 ms budget:
        // every one dropped, and late (the asynchronous loop may end with one
        // still on its way).
        let mut slow = Answering::new(12, true, false);
        let (m, late) = misses(&mut slow, budget, asynchronous);
        assert!(slow.asked > 10, "{} steps asked", slow.asked);
        assert_eq!(m, late, "asynchronous: {asynchronous}");
        assert!(
            slow.asked - m <= usize::from(asynchronous),
            "{m} of {}",
            slow.asked
        );
        // Refused at once: every step a miss, none late.
        let mut refusing = Answering::new(0, false, true);
        let (m, late) = misses(&mut refusing, budget, asynchronous);
        assert!(refusing.asked > 10, "{} steps asked", refusing.asked);
        assert_eq!(late, 0, "asynchronous: {asynchronous}");
        assert!(
            refusing.asked - m <= usize::from(asynchronous),
            "{m} of {}",
            refusing.asked
        );
    }
    // Slow answers within a generous budget: none late, and the steps that
    // fail are few (R1's nominal run).
    let mut slow = Answering::new(12, false, false);
    let (m, late) = misses(&mut slow, Duration::from_secs(10), false);
    assert_eq!(late, 0);
    assert!(
        slow.asked > 100 && m * 10 < slow.asked,
        "{m} of {} missed",
        slow.asked
    );
}

#[test]
fn with_every_step_refused_both_loops_turn_the_grasp_back_to_the_plans_angle() {
    let sc = Scenario::r1().unwrap();
    let (plan, _) = InProcess::default().plan(&sc).unwrap();
    let last = plan.knots() - 1;
    let plan_grasp = |k: usize| plan.theta_t[k.min(last)] - plan.theta_g[k.min(last)];
    // How far the estimated grasp angle θ_T − θ_G is from the plan's (°), at
    // each step the loop holds.
    let off = |asynchronous| -> Vec<f64> {
        let refusing = &mut Answering::new(0, false, true);
        let r = claimed_real_time(refusing, Duration::from_secs(10), asynchronous, 10.0);
        r.log
            .iter()
            .filter(|l| l.holding)
            .map(|l| (l.theta_s_est - plan_grasp(l.knot)).to_degrees())
            .collect()
    };
    let mean = |v: &[f64]| tactool::stats::mean_ci95(v).0;
    let (blocking, asynchronous) = (off(false), off(true));
    for (name, off) in [("blocking", &blocking), ("asynchronous", &asynchronous)] {
        // The 10° slip before contact leaves the grasp well off the plan's
        // when tracking begins; holding turns it back at the rate limit, to
        // within the pads' compliance (the hold aims the command, not the
        // measured angle, at the plan's).
        assert!(off.len() > 100, "{name}: {} steps held", off.len());
        assert!(off[0].abs() > 10.0, "{name}: {:.1}° off at first", off[0]);
        let end = mean(&off[off.len() - 20..]);
        assert!(end.abs() < 3.0, "{name}: {end:.1}° off at the end");
    }
    // One hold for both loops: they end at the same angle.
    let gap =
        mean(&blocking[blocking.len() - 20..]) - mean(&asynchronous[asynchronous.len() - 20..]);
    assert!(gap.abs() < 0.5, "the loops end {gap:.2}° apart");
}

#[test]
fn after_the_plans_end_the_async_loop_still_applies_its_answers() {
    // Answers at once (the first solution, replayed): each is about a knot
    // old when applied, on the plateau after the plan's last knot too, where
    // answers stamped with that knot grew older every step and none was
    // applied once --max-age-knots had passed.
    let r = asynchronous_on_lockstep(&mut Answering::new(0, true, false));
    // The steps more than --max-age-knots after the plan's last knot: an
    // answer stamped with that knot would be too old at every one of them.
    let (horizon, max_age) = (
        Scenario::r1().unwrap().horizon,
        ControllerConfig::default().safety.max_age_knots,
    );
    let late: Vec<_> = r
        .log
        .iter()
        .filter(|l| l.knot > horizon + max_age)
        .collect();
    assert!(late.len() >= 5, "{} steps that late", late.len());
    // One holds only when no answer came for max_age knots: with answers at
    // once, only on a busy machine.
    let held = late.iter().filter(|l| l.holding).count();
    assert!(held <= 1, "{held} of {} steps held", late.len());
}

/// The simulator run at the wall clock's pace (each wait sleeps), reporting
/// the wall clock's time since its start (as a real-time robot does, whatever
/// the machine's load), which misbehaves from `from` s on: it jumps ahead, or
/// stands still.
struct BadClock {
    inner: SimRobot,
    start: std::time::Instant,
    from: f64,
    /// Readings made since the fault began.
    reads_after: usize,
    /// The stalled clock's time: the first faulty reading's.
    stalled_at: Option<f64>,
    fault: ClockFault,
    commands: Vec<tactool::robot::GripperCommand>,
}

#[derive(Clone, Copy)]
enum ClockFault {
    Jump(f64),
    Stall,
}

impl tactool::robot::Robot for BadClock {
    fn real_time(&self) -> bool {
        true
    }
    fn tactile_reference(
        &mut self,
    ) -> Result<tactool::tactile::TactileFrame, tactool::robot::RobotError> {
        self.inner.tactile_reference()
    }
    fn grasp_stiffness(&mut self) -> Result<f64, tactool::robot::RobotError> {
        self.inner.grasp_stiffness()
    }
    fn speed_limits(&mut self) -> Result<tactool::robot::SpeedLimits, tactool::robot::RobotError> {
        self.inner.speed_limits()
    }
    fn read(&mut self) -> Result<tactool::robot::Reading, tactool::robot::RobotError> {
        let mut r = self.inner.read()?;
        r.t = self.start.elapsed().as_secs_f64();
        if r.t >= self.from {
            self.reads_after += 1;
            r.t = match self.fault {
                ClockFault::Jump(by) => r.t + by,
                ClockFault::Stall => *self.stalled_at.get_or_insert(r.t),
            };
        }
        Ok(r)
    }
    fn command(
        &mut self,
        c: &tactool::robot::GripperCommand,
    ) -> Result<(), tactool::robot::RobotError> {
        self.commands.push(*c);
        self.inner.command(c)
    }
    fn wait(&mut self, seconds: f64) -> Result<(), tactool::robot::RobotError> {
        std::thread::sleep(std::time::Duration::from_secs_f64(seconds));
        self.inner.wait(seconds)
    }
    fn truth_log(&mut self) -> Result<Vec<tactool::sim::Truth>, tactool::robot::RobotError> {
        self.inner.truth_log()
    }
}

#[test]
fn a_robot_clock_that_jumps_or_stalls_stops_the_loop_with_a_firm_hold() {
    let sc = Scenario::r1().unwrap();
    for fault in [ClockFault::Jump(2.0), ClockFault::Stall] {
        let mut robot = BadClock {
            inner: robot(&sc, 0.0, 1),
            start: std::time::Instant::now(),
            from: 1.0,
            reads_after: 0,
            stalled_at: None,
            fault,
            commands: Vec::new(),
        };
        let cfg = EpisodeConfig {
            controller: Controller::Open,
            ..EpisodeConfig::paper()
        };
        let r = run(&sc, &cfg, &mut InProcess::default(), &mut robot).unwrap();
        let why = r.summary.stopped.clone().expect("the loop did not stop");
        let expected = match fault {
            ClockFault::Jump(_) => "jumped",
            ClockFault::Stall => "stalled",
        };
        assert!(why.contains(expected), "{why}");
        assert!(!r.summary.success);
        assert!(r
            .summary
            .failure
            .as_deref()
            .is_some_and(|f| f.contains(expected)));
        // It stopped soon after the fault, not at the episode's end (171
        // steps): a jump at its first reading, a stall once it lasted 0.5 s
        // (5 readings 0.1 s apart; 8 with margin).
        let (lo, hi) = match fault {
            ClockFault::Jump(_) => (1, 1),
            ClockFault::Stall => (2, 8),
        };
        assert!(
            (lo..=hi).contains(&robot.reads_after),
            "{} readings after the fault",
            robot.reads_after
        );
        assert!(r.summary.steps < 40, "{} steps", r.summary.steps);
        // Its last command holds the previous one's pose with a firm grip.
        let n = robot.commands.len();
        let (last, before) = (robot.commands[n - 1], robot.commands[n - 2]);
        assert_eq!(last.grip, tactool::sim::Grip::Firm);
        assert_eq!((last.p_g, last.theta_g), (before.p_g, before.theta_g));
    }
}

#[test]
fn at_twice_the_knot_rate_the_mpc_solves_once_per_knot_and_the_loop_interpolates_between() {
    // R1's knots are 0.1 s; the loop commands every 0.05 s. A step is solved
    // at every other control step, and the steps between command from the
    // newest answer (no solve, no hold).
    let mut cfg = EpisodeConfig::paper();
    cfg.control.mpc.rate_hz = Some(20.0);
    let r = on_r1(&cfg, 10.0);
    assert!(r.summary.success, "{:?}", r.summary.failure);
    let tracking: Vec<_> = r.log.iter().filter(|l| l.contact).collect();
    let solves = tracking.iter().filter(|l| l.iterations > 0).count();
    let ratio = tracking.len() as f64 / solves as f64;
    assert!(
        (ratio - 2.0).abs() < 0.05,
        "{} steps, {solves} solves",
        tracking.len()
    );
    for w in tracking.windows(2) {
        assert!(
            w[0].iterations > 0 || w[1].iterations > 0,
            "two steps without a solve at t = {}",
            w[1].t
        );
        if w[1].iterations == 0 {
            assert!(w[1].solve_ms.is_nan() && !w[1].holding);
        }
    }
}

/// Counts the steps asked from an x̂ the model cannot hold.
struct CountingUnholdable {
    inner: InProcess,
    unholdable: usize,
}

impl Planner for CountingUnholdable {
    fn plan(&mut self, sc: &Scenario) -> anyhow::Result<(Trajectory, Vec<f64>)> {
        self.inner.plan(sc)
    }
    fn step(&mut self, step: MpcStep<'_>, budget: Option<Duration>) -> anyhow::Result<Step> {
        if !holding(step.scenario, step.x_hat).holds() {
            self.unholdable += 1;
        }
        self.inner.step(step, budget)
    }
}

#[test]
fn on_the_lockstep_plant_every_failed_step_starts_from_a_state_the_model_cannot_hold() {
    // R1's slip-free closed loop misses steps on the plateau and, in some
    // episodes (seed 2 with Ipopt 3.11: from knot 76), well before it. Each is
    // a step asked from an x̂ outside what the model holds at rest (its knot 0
    // is pinned there), none a solve that failed from a state that holds.
    // The step log says so too, and names the inequality crossed: the pads'
    // cone C, as on the plateau (tests/mpc.rs).
    let sc = Scenario::r1().unwrap();
    let cfg = EpisodeConfig {
        controller: Controller::Closed,
        seed: 2,
        ..EpisodeConfig::paper()
    };
    let mut planner = CountingUnholdable {
        inner: InProcess::default(),
        unholdable: 0,
    };
    let r = run(&sc, &cfg, &mut planner, &mut robot(&sc, 0.0, 2)).unwrap();
    assert!(r.summary.success, "{:?}", r.summary.failure);
    assert!(r.summary.mpc_misses > 0, "no step missed");
    assert_eq!(planner.unholdable, r.summary.mpc_misses);
    let mut before = 0;
    for l in &r.log {
        let missed = l.misses > before;
        before = l.misses;
        assert_eq!(missed, l.asked_margin_n < 0.0, "knot {}: {l:?}", l.knot);
        if missed {
            assert_eq!(l.asked_binding, Some("cone C"), "knot {}", l.knot);
        }
    }
    // `steps.csv` carries both, row for row.
    let dir = std::env::temp_dir().join(format!("tactool-asked-{}", std::process::id()));
    tactool::cli::episode::write_log(&dir, &r).unwrap();
    let text = std::fs::read_to_string(dir.join("steps.csv")).unwrap();
    assert_eq!(text.lines().count(), r.log.len() + 1);
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name| header.iter().position(|c| *c == name).unwrap();
    let (m, b) = (col("asked_margin_n"), col("asked_binding"));
    for (line, l) in lines.zip(&r.log) {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), header.len(), "{line}");
        let margin: f64 = cells[m].parse().unwrap();
        assert!(margin == l.asked_margin_n || margin.is_nan() && l.asked_margin_n.is_nan());
        assert_eq!(cells[b], l.asked_binding.unwrap_or(""));
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn at_twice_the_knot_rate_iteration_limited_steps_start_from_a_state_the_model_holds() {
    // With 8 iterations a step from an x̂ the model cannot hold (the grasp's
    // cone C just crossed on the plateau) still returns an iterate, whose
    // first forces hold nothing. Without --mpc-nearest such steps are asked
    // and some seeds lose B on the plateau; with it every step starts from a
    // state that holds and those seeds succeed. Which seeds fail depends on
    // the last digits of the solves (with Ipopt 3.11 seeds 10 and 5, at 9.5
    // and 15.5 s; with 3.14 seed 10 succeeds), so the first two that fail
    // without the flag are taken, looked for among ten.
    let sc = Scenario::r1().unwrap();
    let episode = |seed, nearest| {
        let mut cfg = EpisodeConfig {
            seed,
            ..EpisodeConfig::paper()
        };
        cfg.control.mpc.rate_hz = Some(20.0);
        cfg.control.mpc.grasp_weight = 0.01;
        cfg.control.mpc.nearest = nearest;
        let mut planner = CountingUnholdable {
            inner: InProcess {
                mpc_max_iter: Some(8),
                ..InProcess::default()
            },
            unholdable: 0,
        };
        let r = run(&sc, &cfg, &mut planner, &mut robot(&sc, 0.0, seed)).unwrap();
        (r, planner.unholdable)
    };
    let mut failing = Vec::new();
    for seed in [10, 5, 1, 2, 3, 4, 6, 7, 8, 9] {
        let (without, asked) = episode(seed, false);
        if !without.summary.success {
            assert!(
                asked > 0,
                "seed {seed} failed without an unholdable x̂: {:?}",
                without.summary.failure
            );
            failing.push(seed);
            if failing.len() == 2 {
                break;
            }
        }
    }
    assert!(
        !failing.is_empty(),
        "no seed of ten fails without --mpc-nearest: the test shows nothing (look further)"
    );
    for seed in failing {
        let (with, asked) = episode(seed, true);
        assert!(
            with.summary.success,
            "seed {seed}: {:?}",
            with.summary.failure
        );
        assert_eq!(asked, 0, "seed {seed}: steps asked from an unholdable x̂");
        assert!(with.log.iter().all(|l| l.iterations <= 8));
    }
}

/// Believing 15 g (Table II's planner; the plant has R1's 100 g) the
/// blocking closed loop on the lockstep plant barely tips the object: the
/// offset of the model's p_S from the plant's S (`bench/PAPER.md`, "Table II").
/// Integral action on B's shortfall tips it. The asynchronous loop, where
/// it was not shown to work, refuses it before planning.
#[test]
fn integral_action_tips_a_believed_15_g_object_and_the_async_loop_refuses_it() {
    let r1 = Scenario::r1().unwrap();
    let believed = tactool::paper::trial::believed_mass(&r1, 0.015).unwrap();
    let episode = |asynchronous: bool, integral: f64| {
        let mut cfg = EpisodeConfig::paper();
        cfg.control.mpc.mode = if asynchronous {
            MpcMode::Asynchronous
        } else {
            MpcMode::Blocking
        };
        cfg.control.command.integral = integral;
        run(
            &believed,
            &cfg,
            &mut InProcess::default(),
            &mut robot(&r1, 0.0, 1),
        )
    };
    let most = |integral: f64| {
        let r = episode(false, integral).unwrap();
        r.log
            .iter()
            .map(|l| l.theta_o_true)
            .fold(f64::MIN, f64::max)
    };
    let (paper, integral) = (most(0.0), most(0.5));
    assert!(paper < 1f64.to_radians(), "θ_O reached {paper} rad");
    assert!(integral > 10f64.to_radians(), "θ_O reached {integral} rad");
    let Err(refused) = episode(true, 0.5) else {
        panic!("the asynchronous loop ran with integral action")
    };
    assert!(refused.to_string().contains("--mpc-async off"), "{refused}");
}
