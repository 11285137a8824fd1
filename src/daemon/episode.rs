//! One episode of the control daemon: plan, then run a control law
//! ([`super::controller`]: replay the plan, or the tactile closed loop of
//! pads → θ_S → estimator → MPC → command) on a [`Robot`], and judge it
//! against the robot's ground truth when it has one (a simulator).
use super::controller::{controller, ControllerKind, Setup, Tick};
use super::planner::Planner;
use super::verdict::Verdict;
use crate::estimator::{EstimatorConfig, Observation, SlidingEstimator};
use crate::model::transcription::Layout;
use crate::model::Scenario;
use crate::robot::{GripperCommand, Robot};
use crate::sim::Truth;
use crate::tactile::{calibration_run, GelModel, SlipRegression};
use serde::Serialize;

/// How an episode runs.
#[derive(Debug, Clone)]
pub struct EpisodeConfig {
    pub controller: ControllerKind,
    /// Control steps per second; `None`: one per knot (1 / dt).
    pub rate_hz: Option<f64>,
    /// The θ_S regression; `None`: fitted on a simulated calibration run
    /// with `seed`.
    pub tactile_model: Option<SlipRegression>,
    pub seed: u64,
    /// Seconds the last command is held after the plan's end.
    pub hold: f64,
    /// Longest contact loss at B that still counts as success (s).
    pub max_b_loss: f64,
    /// The closed loop commands the MPC's predicted state this many knots
    /// ahead: the stiffness-controlled gripper lags its command, and with
    /// x_1 alone (a quarter degree ahead) it never pushes the object over
    /// (measured with K = 2000 N/m: θ_O stayed at 0.1° with x_1, reached the
    /// goal with x_4).
    pub lead_knots: usize,
    /// On a real-time robot, the longest an MPC step may take before the
    /// loop holds its last command (a knot lasts 0.1 s on R1). A lockstep
    /// robot waits for the loop, so its steps have no limit and its runs are
    /// the same whatever the machine's load.
    pub step_budget: Option<std::time::Duration>,
    /// Samples in the estimator's sliding history (one per control step;
    /// it also restarts after an invalid estimate). The default covers R1's
    /// whole episode: measured on R1's closed loop, windows of 20 or 50
    /// samples kept the estimator's error (0.5–0.7°) but made the estimate
    /// jitter, and the MPC took twice the iterations (4082 against 2177).
    pub history: usize,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            controller: ControllerKind::Closed,
            rate_hz: None,
            tactile_model: None,
            seed: 1,
            hold: 1.0,
            max_b_loss: 0.3,
            lead_knots: 4,
            step_budget: Some(std::time::Duration::from_millis(500)),
            history: 200,
        }
    }
}

/// One control step, as logged (ground truth NaN without one).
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
    pub w_g: [f64; 2],
    pub estimator_valid: bool,
    /// The estimator's RMS residual (mm; NaN when it failed).
    pub estimator_rms_mm: f64,
    /// The controller believes B is touched (closed loop: it approaches
    /// until then, with a firm grip).
    pub contact: bool,
    pub solve_ms: f64,
    pub iterations: u32,
}

/// The outcome, with the judge's verdict.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeResult {
    pub controller: ControllerKind,
    pub success: bool,
    /// Which contact failed and when, or the final angle's miss.
    pub failure: Option<String>,
    pub final_theta_o: f64,
    pub goal: f64,
    pub max_estimator_error_deg: f64,
    pub mpc_median_ms: f64,
    pub mpc_rate_hz: f64,
    pub steps: usize,
    pub log: Vec<StepLog>,
    pub truth: Vec<Truth>,
}

/// The θ_S regression of an episode.
fn tactile_model(cfg: &EpisodeConfig) -> anyhow::Result<SlipRegression> {
    if let Some(m) = &cfg.tactile_model {
        return Ok(m.clone());
    }
    let samples = calibration_run(
        &GelModel::default(),
        cfg.seed ^ 0xCA11,
        400,
        60f64.to_radians(),
    );
    Ok(SlipRegression::fit(&samples, 5, 5)?.0)
}

/// Runs an episode of scenario `sc` (what the planner believes) on `robot`.
pub fn run_episode(
    sc: &Scenario,
    cfg: &EpisodeConfig,
    planner: &mut dyn Planner,
    robot: &mut dyn Robot,
) -> anyhow::Result<EpisodeResult> {
    run_episode_with(sc, cfg, planner, robot, &mut |_| {})
}

/// [`run_episode`], calling `on_step` after every control step.
pub fn run_episode_with(
    sc: &Scenario,
    cfg: &EpisodeConfig,
    planner: &mut dyn Planner,
    robot: &mut dyn Robot,
    on_step: &mut dyn FnMut(&StepLog),
) -> anyhow::Result<EpisodeResult> {
    let (plan, plan_x) = planner.plan(sc)?;
    let n = sc.horizon;
    let layout = Layout::new(n);
    anyhow::ensure!(
        plan_x.len() == layout.num_variables() && plan.knots() == n + 1,
        "the plan has {} variables and {} knots; the scenario needs {} and {}",
        plan_x.len(),
        plan.knots(),
        layout.num_variables(),
        n + 1
    );
    let k_grasp = robot.grasp_stiffness()?;
    let budget = cfg.step_budget.filter(|_| robot.real_time());
    let regression = tactile_model(cfg)?;
    let reference_frame = robot.tactile_reference()?;
    let mut estimator =
        SlidingEstimator::new(EstimatorConfig::for_scenario(sc), cfg.history, sc.start[0]);
    let period = 1.0 / cfg.rate_hz.unwrap_or(1.0 / sc.dt);
    anyhow::ensure!(
        period.is_finite() && period > 0.0,
        "the control rate must be > 0"
    );
    // The episode lasts the plan and the hold, on the robot's clock (a
    // real-time loop that falls behind takes fewer steps, not more time).
    let duration = n as f64 * sc.dt + cfg.hold;
    let setup = Setup {
        sc,
        plan: &plan,
        plan_x: &plan_x,
        layout,
        k_grasp,
        period,
        budget,
        lead_knots: cfg.lead_knots,
    };
    let mut law = controller(cfg.controller, &setup);
    let mut log = Vec::new();
    let mut max_err: f64 = 0.0;
    let start = robot.read()?;
    let t_start = start.t;
    let mut command = (start.p_s, start.theta_g);
    for i in 0.. {
        let now = robot.read()?;
        let t = now.t - t_start;
        if t > duration + period / 2.0 {
            break;
        }
        let theta_s_est = regression.predict(&now.frame, &reference_frame);
        let obs = Observation {
            p_s: now.p_s,
            theta_g: now.theta_g,
            theta_s: theta_s_est,
        };
        let update = estimator.update(obs);
        let truth_o = now.truth.map_or(f64::NAN, |tr| tr.theta_o);
        if truth_o.is_finite() {
            max_err = max_err.max((update.theta_o - truth_o).abs());
        }
        let tick = Tick {
            t,
            reading: &now,
            obs,
            theta_o: update.theta_o,
            estimate_valid: update.valid(),
            estimator: estimator.config(),
            command,
        };
        let a = law.act(&setup, &tick, planner);
        log.push(StepLog {
            t,
            knot: i,
            theta_o_true: truth_o,
            theta_o_est: update.theta_o,
            theta_o_ref: plan.theta_o[a.ref_knot],
            theta_s_true: now.truth.map_or(f64::NAN, |tr| tr.theta_s),
            theta_s_est,
            theta_g_cmd: a.theta_g,
            w_g: a.w_g,
            estimator_valid: update.valid(),
            estimator_rms_mm: update.estimate.as_ref().map_or(f64::NAN, |e| e.rms * 1e3),
            contact: a.contact,
            solve_ms: a.solve_ms,
            iterations: a.iterations,
        });
        if let Some(l) = log.last() {
            on_step(l);
        }
        command = (a.p_g, a.theta_g);
        robot.command(&GripperCommand {
            p_g: a.p_g,
            theta_g: a.theta_g,
            grip: a.grip,
            duration: period,
        })?;
        robot.wait(period)?;
    }
    let truth = robot.truth_log()?;
    let verdict = Verdict::judge(sc.goal, &truth, cfg.max_b_loss);
    let stats = law.mpc_stats();
    Ok(EpisodeResult {
        controller: law.kind(),
        success: verdict.success,
        failure: verdict.failure,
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
        steps: log.len(),
        log,
        truth,
    })
}
