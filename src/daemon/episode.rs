//! One episode of the control daemon: plan, then replay the plan (open
//! loop) or run the tactile closed loop (pads → θ_S → estimator → MPC →
//! command) on a [`Robot`], and judge it against the robot's ground truth
//! when it has one (a simulator).
use super::approach::Approach;
use super::planner::{Planner, Warm};
use crate::estimator::{estimate, EstimatorConfig, Observation};
use crate::model::geometry::{add, rot_c};
use crate::model::mpc::{reference_from_plan, WarmStart};
use crate::model::transcription::{kinematics, Layout};
use crate::model::Scenario;
use crate::robot::{Command, Robot};
use crate::sim::{Grip, Truth};
use crate::tactile::{calibration_run, GelModel, SlipRegression};
use serde::Serialize;

/// Open loop replays the plan; closed loop runs the tactile MPC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Controller {
    Open,
    Closed,
}

/// How an episode runs.
#[derive(Debug, Clone)]
pub struct EpisodeConfig {
    pub controller: Controller,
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
            controller: Controller::Closed,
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
    pub controller: Controller,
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

/// The gripper position for a knot: p_S from the kinematics plus the planned
/// force over the grasp stiffness (the paper's stiffness control).
fn gripper_position(sc: &Scenario, x: [f64; 3], w_g: [f64; 2], k: f64) -> [f64; 2] {
    let f = rot_c(x[2], w_g);
    add(kinematics(sc, x).p_s, [f[0] / k, f[1] / k])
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
pub fn run(
    sc: &Scenario,
    cfg: &EpisodeConfig,
    planner: &mut dyn Planner,
    robot: &mut dyn Robot,
) -> anyhow::Result<EpisodeResult> {
    run_with(sc, cfg, planner, robot, &mut |_| {})
}

/// [`run`], calling `on_step` after every control step.
pub fn run_with(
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
    let mut est_cfg = EstimatorConfig::for_scenario(sc);
    let mut last_valid = sc.start[0];
    let period = 1.0 / cfg.rate_hz.unwrap_or(1.0 / sc.dt);
    anyhow::ensure!(
        period.is_finite() && period > 0.0,
        "the control rate must be > 0"
    );
    // The episode lasts the plan and the hold, on the robot's clock (a
    // real-time loop that falls behind takes fewer steps, not more time).
    let duration = n as f64 * sc.dt + cfg.hold;
    let mut history: Vec<Observation> = Vec::new();
    let mut log = Vec::new();
    let mut warm: Warm = Some(WarmStart::at(plan_x.clone(), None));
    // The last MPC command (target state and force), held when a step fails.
    let mut held = (plan.state(0), plan.w_g[0]);
    let mut max_err: f64 = 0.0;
    let mut solve_ms = Vec::new();
    // Wall-clock time from the first MPC step on: the rate the loop ran at.
    let mut mpc_since: Option<std::time::Instant> = None;
    // Closed loop: when B was (re)touched, the MPC's time zero, and the
    // knot of the last solve (the warm start shifts by the knots since).
    let mut touched_at: Option<f64> = None;
    let mut last_knot = 0;
    let mut approach = Approach::default();
    let start = robot.read()?;
    let t_start = start.t;
    let mut cmd = (start.p_s, start.theta_g);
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
        history.push(obs);
        let est = estimate(&est_cfg, &history).ok();
        // An invalid estimate (a contact slipped, or B is not yet touched)
        // is not used: hold the last valid angle and start a new history
        // from it, so that the fit recovers once the contacts stick again.
        let theta_o_est = match &est {
            Some(e) if e.valid => {
                last_valid = e.current();
                // A sliding history: the oldest sample leaves, and the fit's
                // angle at the new oldest one becomes the prior θ_O,0.
                if history.len() >= cfg.history && e.theta_o.len() > 1 {
                    history.remove(0);
                    est_cfg.theta_o0 = e.theta_o[1];
                }
                last_valid
            }
            _ => {
                history = vec![obs];
                est_cfg.theta_o0 = last_valid;
                last_valid
            }
        };
        let truth_o = now.truth.map_or(f64::NAN, |tr| tr.theta_o);
        if truth_o.is_finite() {
            max_err = max_err.max((theta_o_est - truth_o).abs());
        }
        let valid = est.as_ref().is_some_and(|e| e.valid);
        if cfg.controller == Controller::Closed && touched_at.is_none() && valid {
            touched_at = Some(t);
        }
        let knot = ((t / sc.dt).round() as usize).min(n);
        // The plan's knot the controller follows: the closed loop's clock
        // starts when B is touched, and stays at 0 while it approaches.
        let ref_knot = match (cfg.controller, touched_at) {
            (Controller::Open, _) => knot,
            (Controller::Closed, None) => 0,
            (Controller::Closed, Some(t0)) => (((t - t0) / sc.dt).round() as usize).min(n),
        };
        // Only the approach grips firmly: the plan and the MPC assume a
        // pivoting grasp.
        let approaching = cfg.controller == Controller::Closed && touched_at.is_none();
        let grip = if approaching { Grip::Firm } else { Grip::Pivot };
        let (goal, theta_g, w_g, ms, its) = match (cfg.controller, touched_at) {
            (Controller::Open, _) => {
                let next = (((t + period) / sc.dt).round() as usize).min(n);
                let x = plan.state(next);
                let p = gripper_position(sc, x, plan.w_g[knot], k_grasp);
                (p, plan.theta_g[next], plan.w_g[knot], 0.0, 0)
            }
            (Controller::Closed, None) => {
                let p = approach.next(&est_cfg, theta_o_est, cmd.0, &obs);
                (p, cmd.1, [0.0; 2], 0.0, 0)
            }
            (Controller::Closed, Some(_)) => {
                let k = ref_knot;
                let x_hat = [
                    theta_o_est,
                    now.theta_g + theta_s_est + est_cfg.delta,
                    now.theta_g,
                ];
                let reference = reference_from_plan(&plan.theta_o, k, n);
                // The warm start is at `last_knot`: move it to this one.
                if let Some(w) = warm.take() {
                    let by = k.saturating_sub(last_knot);
                    warm = Some(WarmStart::shifted(layout, w.x(), w.multipliers(), by));
                }
                last_knot = k;
                mpc_since.get_or_insert_with(std::time::Instant::now);
                let answer = planner.step(sc, x_hat, &reference, warm.clone(), budget);
                match answer {
                    Ok(step) if step.solved && layout.fits(&step.x, &step.multipliers) => {
                        solve_ms.push(step.solve_ms);
                        warm = Some(WarmStart::at(step.x, Some(step.multipliers)));
                        let x1 = step
                            .trajectory
                            .state(cfg.lead_knots.clamp(1, step.trajectory.knots() - 1));
                        held = (x1, step.trajectory.w_g[0]);
                        let p = gripper_position(sc, x1, held.1, k_grasp);
                        (p, x1[2], held.1, step.solve_ms, step.iterations)
                    }
                    // No answer within the step's budget: hold the last
                    // command; the next step starts from the plan at its
                    // knot, as M1 does (a stale warm start, shifted further
                    // at every miss, kept real-time runs from recovering).
                    other => {
                        warm = Some(WarmStart::shifted(layout, &plan_x, None, k));
                        let (ms, its) = other.map_or((f64::NAN, 0), |s| (s.solve_ms, s.iterations));
                        let p = gripper_position(sc, held.0, held.1, k_grasp);
                        (p, held.0[2], held.1, ms, its)
                    }
                }
            }
        };
        log.push(StepLog {
            t,
            knot: i,
            theta_o_true: truth_o,
            theta_o_est,
            theta_o_ref: plan.theta_o[ref_knot],
            theta_s_true: now.truth.map_or(f64::NAN, |tr| tr.theta_s),
            theta_s_est,
            theta_g_cmd: theta_g,
            w_g,
            estimator_valid: valid,
            estimator_rms_mm: est.as_ref().map_or(f64::NAN, |e| e.rms * 1e3),
            contact: !approaching,
            solve_ms: ms,
            iterations: its,
        });
        if let Some(l) = log.last() {
            on_step(l);
        }
        cmd = (goal, theta_g);
        robot.command(&Command {
            p_g: goal,
            theta_g,
            grip,
            duration: period,
        })?;
        robot.wait(period)?;
    }
    let truth = robot.truth_log()?;
    let (success, failure, final_theta_o) = if truth.is_empty() {
        (
            false,
            Some("not judged: the robot reports no ground truth".to_string()),
            f64::NAN,
        )
    } else {
        judge(sc, &truth, cfg.max_b_loss)
    };
    let steps = log.len();
    let median = crate::stats::median(&solve_ms);
    Ok(EpisodeResult {
        controller: cfg.controller,
        success,
        failure,
        final_theta_o,
        goal: sc.goal,
        max_estimator_error_deg: max_err.to_degrees(),
        mpc_median_ms: median,
        mpc_rate_hz: if solve_ms.is_empty() {
            f64::NAN
        } else {
            solve_ms.len() as f64 / mpc_since.map_or(f64::NAN, |s| s.elapsed().as_secs_f64())
        },
        steps,
        log,
        truth,
    })
}

/// Success: θ_O within 2° of the goal at the end, contact B never lost
/// longer than `max_b_loss`, A never sliding more than 5 mm.
fn judge(sc: &Scenario, truth: &[Truth], max_b_loss: f64) -> (bool, Option<String>, f64) {
    let final_theta_o = truth.last().map_or(f64::NAN, |t| t.theta_o);
    // B is touched when the tool touches the object within 5 mm of the
    // vertex (nominal runs stay within 2 mm); the tool's face elsewhere on
    // the object is no contact B. Before B is first touched the tool is
    // approaching (after a slip in the grasp it starts off B): no loss.
    let at_b = |t: &Truth| t.contact_b && t.slide_b < 5e-3;
    let Some(first) = truth.iter().position(at_b) else {
        let closest = truth
            .iter()
            .map(|t| t.slide_b)
            .fold(f64::INFINITY, f64::min);
        return (
            false,
            Some(format!(
                "contact B never made (the tool's face came within {:.1} mm of B)",
                closest * 1e3
            )),
            final_theta_o,
        );
    };
    let mut lost_since: Option<f64> = None;
    for (i, t) in truth.iter().enumerate() {
        if t.slide_a > 5e-3 {
            return (
                false,
                Some(format!(
                    "contact A slid {:.1} mm at t = {:.2} s",
                    t.slide_a * 1e3,
                    t.t
                )),
                final_theta_o,
            );
        }
        match (at_b(t) || i < first, lost_since) {
            (false, None) => lost_since = Some(t.t),
            (false, Some(s)) if t.t - s > max_b_loss => {
                return (
                    false,
                    Some(format!(
                        "contact B lost at t = {s:.2} s for over {max_b_loss} s"
                    )),
                    final_theta_o,
                );
            }
            (true, _) => lost_since = None,
            _ => {}
        }
    }
    let miss = (final_theta_o - sc.goal).abs();
    if miss > 2f64.to_radians() {
        return (
            false,
            Some(format!(
                "θ_O ended at {:.2}°, {:.2}° from the goal",
                final_theta_o.to_degrees(),
                miss.to_degrees()
            )),
            final_theta_o,
        );
    }
    (true, None, final_theta_o)
}
