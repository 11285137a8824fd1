//! One episode of the control daemon: plan, then run a control law
//! ([`super::controller`]: replay the plan, or the tactile closed loop of
//! pads → θ_S → estimator → MPC → command) on a [`Robot`], and judge it
//! against the robot's ground truth when it has one (a simulator).
mod step;

use super::clock::ClockWatch;
use super::config::ControllerConfig;
use super::controller::{controller, AsyncMpc, ControllerKind, MpcLink, Setup};
use super::planner::Planner;
use super::realtime::solver_thread;
use super::verdict::{Cause, CauseKind, Verdict};
use crate::estimator::{EstimatorConfig, MassConfig, MassEstimator, SlidingEstimator};
use crate::model::transcription::Layout;
use crate::model::Scenario;
use crate::robot::{EncoderHistory, Robot};
use crate::sim::Truth;
use crate::tactile::{calibration_run, Calibration, GelModel, SlipRegression};
use serde::Serialize;
use std::sync::mpsc;

/// How an episode runs: the control law and its settings, and how the
/// episode is judged.
#[derive(Debug, Clone)]
pub struct EpisodeConfig {
    pub controller: ControllerKind,
    /// The closed loop's settings (and the open loop's lead).
    pub control: ControllerConfig,
    /// The θ_S regression; `None`: fitted on a simulated calibration run
    /// with `seed`.
    pub tactile_model: Option<SlipRegression>,
    pub seed: u64,
    /// Seconds the episode runs on after the plan's end (the open loop holds
    /// the plan's last knot; the closed loop's reference is the goal).
    pub hold: f64,
    /// Longest contact loss at B that still counts as success (s).
    pub max_b_loss: f64,
    /// Going on past the hold until the object is back at the goal, both
    /// loops alike (`None`: the episode ends with the hold).
    pub recovery: Option<Recovery>,
}

/// How an episode goes on after the plan's end and its hold: until the
/// estimated θ_O has stayed within `tolerance` of the goal for
/// `settle_knots` knots, at most `limit_knots` knots after the plan's end.
/// The loop judges by its estimate (it has no ground truth), so the
/// tolerance is half the judge's 2°.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recovery {
    pub tolerance: f64,
    pub settle_knots: f64,
    pub limit_knots: f64,
}

impl Default for Recovery {
    /// 1°, 10 knots (1 s on R1), 100 knots after the plan's end: enough
    /// to turn R1's box from 0° back to 20° at its rate limit (80 knots).
    fn default() -> Self {
        Self {
            tolerance: 1f64.to_radians(),
            settle_knots: 10.0,
            limit_knots: 100.0,
        }
    }
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self::with(ControllerConfig::default())
    }
}

impl EpisodeConfig {
    /// The closed loop with `control`, judged as every bench judges.
    pub fn with(control: ControllerConfig) -> Self {
        Self {
            controller: ControllerKind::Closed,
            control,
            tactile_model: None,
            seed: 1,
            hold: 1.0,
            max_b_loss: 0.3,
            recovery: Some(Recovery::default()),
        }
    }

    /// With the paper's controller ([`ControllerConfig::paper`]).
    pub fn paper() -> Self {
        Self::with(ControllerConfig::paper())
    }
}

/// One control step, as logged (ground truth NaN without one): a row of
/// `steps.csv` and an element of `episode.json`'s `log`, both written from
/// this type by serde (so its fields are scalars).
#[derive(Debug, Clone, Serialize)]
pub struct StepLog {
    pub t: f64,
    pub knot: usize,
    pub theta_o_true: f64,
    pub theta_o_est: f64,
    pub theta_o_ref: f64,
    pub theta_s_true: f64,
    pub theta_s_est: f64,
    pub theta_g_cmd: f64,
    /// The commanded force w_G (frame G, N).
    pub w_g_x: f64,
    pub w_g_y: f64,
    pub estimator_valid: bool,
    /// The estimator's RMS residual (mm; NaN when it failed).
    pub estimator_rms_mm: f64,
    /// The controller believes B is touched (closed loop: it approaches
    /// until then, with a firm grip).
    pub contact: bool,
    pub solve_ms: f64,
    pub iterations: u32,
    /// The asynchronous MPC: the latency of an answer that arrived at this
    /// step (ms; NaN: none) and the age of the applied answer (knots; NaN:
    /// none applied). Either loop: the misses so far and of them the late
    /// ones (past the step budget; the others failed), and whether the loop
    /// holds a safe command.
    pub latency_ms: f64,
    pub age_knots: f64,
    pub misses: usize,
    pub late: usize,
    pub holding: bool,
    /// The state an MPC step was asked from at this step (x̂; the
    /// asynchronous loop's prediction): its margin against what the model
    /// can hold (N, negative: it cannot, and the step is infeasible) and
    /// the inequality that sets it (NaN / None: no step asked).
    pub asked_margin_n: f64,
    pub asked_binding: Option<&'static str>,
    /// The object's mass estimated from the robot's wrench so far (kg;
    /// NaN: none yet), and whether it is confident enough to be used.
    pub mass_kg: f64,
    pub mass_confident: bool,
    /// The gripper's force on the tool as the robot reports it (W, N; NaN:
    /// not reported).
    pub wrench_x: f64,
    pub wrench_y: f64,
}

/// The outcome: the summary, the step log and the ground truth
/// (`episode.json`, the summary's fields at its top level).
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeResult {
    #[serde(flatten)]
    pub summary: Summary,
    pub log: Vec<StepLog>,
    pub truth: Vec<Truth>,
}

/// What an episode came to, with the judge's verdict (`--json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub controller: ControllerKind,
    pub success: bool,
    /// Which contact failed and when, or the final angle's miss.
    pub failure: Option<String>,
    /// The same, as data.
    pub cause: Option<Cause>,
    pub final_theta_o: f64,
    pub goal: f64,
    pub max_estimator_error_deg: f64,
    pub mpc_median_ms: f64,
    pub mpc_rate_hz: f64,
    /// The asynchronous MPC's answer latency, median and p95 (ms; NaN when
    /// blocking); the answers either loop dropped (late or failed) and of
    /// them the late ones (past the step budget); the oldest answer the
    /// asynchronous loop applied (knots).
    pub mpc_latency_p50_ms: f64,
    pub mpc_latency_p95_ms: f64,
    pub mpc_misses: usize,
    pub mpc_late: usize,
    pub max_age_knots: f64,
    pub steps: usize,
    /// Since when (s) the estimated θ_O has stayed within the recovery's
    /// tolerance of the goal, to the end (NaN: it did not end there; without
    /// a recovery, the time is not tracked).
    pub settled_at_s: f64,
    /// QP iterations of the applied real-time iterations (`mpc.scheme =
    /// "rti"`), median and largest (NaN and 0 without one).
    pub mpc_qp_iterations_p50: f64,
    pub mpc_qp_iterations_max: u32,
    /// Commands sent slower than the controller asked, to keep within the
    /// robot's speed limits (`Info.max_speed`, `max_turn`).
    pub slowed_commands: usize,
    /// The object's mass as estimated at the end (kg; NaN: never
    /// estimated, e.g. a robot that reports no wrench), and whether it was
    /// confident.
    pub mass_estimate_kg: f64,
    pub mass_confident: bool,
    /// Why the loop stopped before the episode's end (the robot's clock
    /// jumped or stalled, a call to the robot failed, the planner failed
    /// every call; `cause` names which), having commanded a firm hold;
    /// `None`: it ran to the end.
    pub stopped: Option<String>,
}

/// The θ_S regression of an episode.
fn tactile_model(cfg: &EpisodeConfig) -> anyhow::Result<SlipRegression> {
    match &cfg.tactile_model {
        Some(m) => Ok(m.clone()),
        None => calibrated_regression(cfg.seed),
    }
}

/// The θ_S regression fitted on a calibration run of the default pads
/// (seeded from `seed`): what an episode uses without a tactile model.
pub fn calibrated_regression(seed: u64) -> anyhow::Result<SlipRegression> {
    let run = calibration_run(
        &GelModel::default(),
        seed ^ 0xCA11,
        CALIBRATION.0,
        CALIBRATION.1.to_radians(),
    );
    fitted_regression(&run)
}

/// The calibration run an episode's regression is fitted on, whatever the
/// robot: frames, and the ± range of θ_S they sweep (degrees).
pub const CALIBRATION: (usize, f64) = (400, 60.0);

/// The regression an episode fits on a calibration run (any robot's pads):
/// degree up to 5, picked by 5-fold cross-validation.
pub fn fitted_regression(run: &Calibration) -> anyhow::Result<SlipRegression> {
    Ok(SlipRegression::fit(run, 5, 5)?.0)
}

/// Runs an episode of scenario `sc` (what the planner believes) on `robot`.
pub fn run_episode(
    sc: &Scenario,
    cfg: &EpisodeConfig,
    planner: &mut (dyn Planner + Send),
    robot: &mut dyn Robot,
) -> anyhow::Result<EpisodeResult> {
    run_episode_with(sc, cfg, planner, robot, &mut |_| {})
}

/// [`run_episode`], calling `on_step` after every control step: plan, set
/// the law up, step the robot to the episode's end ([`step::Stepper`]),
/// judge.
pub fn run_episode_with(
    sc: &Scenario,
    cfg: &EpisodeConfig,
    planner: &mut (dyn Planner + Send),
    robot: &mut dyn Robot,
    on_step: &mut dyn FnMut(&StepLog),
) -> anyhow::Result<EpisodeResult> {
    let control = &cfg.control;
    control.validate()?;
    let asynchronous =
        cfg.controller == ControllerKind::Closed && control.asynchronous(robot.real_time());
    // Integral action is shown to work in the blocking loop only
    // (docs/CONTROLLER.md).
    anyhow::ensure!(
        !(asynchronous && control.command.integral > 0.0),
        "command.integral (--mpc-integral) needs the blocking MPC loop (--mpc-async off)"
    );
    let (plan, plan_x) = planner.plan(sc)?;
    let layout = Layout::new(sc.horizon);
    anyhow::ensure!(
        plan_x.len() == layout.num_variables() && plan.knots() == sc.horizon + 1,
        "the plan has {} variables and {} knots; the scenario needs {} and {}",
        plan_x.len(),
        plan.knots(),
        layout.num_variables(),
        sc.horizon + 1
    );
    let period = 1.0 / control.mpc.rate_hz.unwrap_or(1.0 / sc.dt);
    anyhow::ensure!(
        period.is_finite() && period > 0.0,
        "the control rate must be > 0"
    );
    let setup = Setup {
        sc,
        plan: &plan,
        plan_x: &plan_x,
        layout,
        k_grasp: robot.grasp_stiffness()?,
        period,
        budget: Some(control.step_budget()).filter(|_| robot.real_time()),
        control: *control,
    };
    let regression = tactile_model(cfg)?;
    let reference_frame = robot.tactile_reference()?;
    let sensing = step::Sensing {
        estimator: SlidingEstimator::new(
            EstimatorConfig::for_scenario(sc),
            control.estimator.history,
            sc.start.theta_o,
        ),
        regression: &regression,
        reference_frame: &reference_frame,
        // The plan and the hold, on the robot's clock (a real-time loop
        // that falls behind takes fewer steps, not more time), and the
        // recovery after them.
        end: step::End::new(sc, cfg.hold, cfg.recovery),
        clock: ClockWatch::new(control.clock_limits(), robot.real_time()),
        segment: 0,
        mass: control
            .estimator
            .mass
            .then(|| MassEstimator::new(MassConfig::default())),
        poses: EncoderHistory::default(),
    };
    let run = if asynchronous {
        let (job_tx, job_rx) = mpsc::channel();
        let (answer_tx, answer_rx) = mpsc::channel();
        std::thread::scope(|scope| {
            scope.spawn(|| solver_thread(planner, sc, job_rx, answer_tx));
            let link = MpcLink::Async(Box::new(AsyncMpc::new(job_tx, answer_rx, *control)));
            // The law holds the jobs' sender: dropping it ends the thread.
            let law = controller(cfg.controller, &setup, link);
            step::Stepper::new(&setup, sensing, law, robot)?.run(on_step)
        })?
    } else {
        let law = controller(cfg.controller, &setup, MpcLink::Blocking(planner));
        step::Stepper::new(&setup, sensing, law, robot)?.run(on_step)?
    };
    // A lost robot has no truth to give (and asking would cost another
    // time-out); the stop says why.
    let truth = match &run.stopped {
        Some((CauseKind::RobotLost, _)) => Vec::new(),
        _ => robot.truth_log()?,
    };
    Ok(result(sc, cfg, run, truth))
}

/// The episode's result: the run's log and statistics, judged on `truth`.
fn result(sc: &Scenario, cfg: &EpisodeConfig, run: step::Run, truth: Vec<Truth>) -> EpisodeResult {
    let verdict = Verdict::judge(sc.goal, &truth, cfg.max_b_loss);
    let step::Run {
        log,
        max_err,
        stats,
        kind,
        stopped,
        settled_at,
        slowed,
    } = run;
    let summary = Summary {
        controller: kind,
        // An episode the loop abandoned is no success, whatever the truth.
        success: verdict.success && stopped.is_none(),
        failure: stopped
            .as_ref()
            .map(|(_, why)| format!("stopped: {why}"))
            .or(verdict.failure),
        cause: match &stopped {
            Some((kind, _)) => Some(Cause::new(*kind, None)),
            None => verdict.cause,
        },
        final_theta_o: verdict.final_theta_o,
        goal: sc.goal,
        max_estimator_error_deg: max_err.to_degrees(),
        mpc_median_ms: crate::stats::median(&stats.solve_ms),
        mpc_rate_hz: if stats.solve_ms.is_empty() {
            f64::NAN
        } else {
            stats.solve_ms.len() as f64
                / stats.since.map_or(f64::NAN, |s| s.elapsed().as_secs_f64())
        },
        mpc_latency_p50_ms: crate::stats::median(&stats.latency_ms),
        mpc_latency_p95_ms: crate::stats::percentile(&stats.latency_ms, 0.95),
        mpc_misses: stats.misses,
        mpc_late: stats.late,
        mpc_qp_iterations_p50: crate::stats::median(
            &stats
                .qp_iterations
                .iter()
                .map(|&i| f64::from(i))
                .collect::<Vec<_>>(),
        ),
        mpc_qp_iterations_max: stats.qp_iterations.iter().copied().max().unwrap_or(0),
        max_age_knots: log
            .iter()
            .map(|l| l.age_knots)
            .filter(|a| a.is_finite())
            .fold(f64::NAN, f64::max),
        steps: log.len(),
        settled_at_s: settled_at.unwrap_or(f64::NAN),
        slowed_commands: slowed,
        mass_estimate_kg: log.last().map_or(f64::NAN, |l| l.mass_kg),
        mass_confident: log.last().is_some_and(|l| l.mass_confident),
        stopped: stopped.map(|(_, why)| why),
    };
    EpisodeResult {
        summary,
        log,
        truth,
    }
}
