//! One episode on the simulated robot: plan, then replay the plan (open
//! loop) or run the tactile closed loop (pads → θ_S → estimator → MPC →
//! command), and judge it against the ground truth.
use super::approach::Approach;
pub use super::planner::{Grpc, InProcess, Planner, Step, Warm};
use super::{Grip, Push, Sim, SimConfig, Truth};
use crate::estimator::{estimate, EstimatorConfig, Observation};
use crate::model::geometry::{add, rot_c};
use crate::model::mpc::reference_from_plan;
use crate::model::transcription::{kinematics, Layout};
use crate::model::Scenario;
use crate::tactile::{calibration_run, GelModel, Noise, SlipRegression};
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
    /// The tool's slip in the grasp at t = 0 (rad).
    pub slip: f64,
    pub pushes: Vec<Push>,
    /// The object's mass in the plant, when it differs from the planner's.
    pub plant_mass: Option<f64>,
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
    /// The longest an MPC step may take before the loop holds its last
    /// command (a knot lasts 0.1 s on R1). `None`: no limit, so that runs are
    /// the same whatever the machine's load (tests).
    pub step_budget: Option<std::time::Duration>,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            controller: Controller::Closed,
            slip: 0.0,
            pushes: Vec::new(),
            plant_mass: None,
            seed: 1,
            hold: 1.0,
            max_b_loss: 0.3,
            lead_knots: 4,
            step_budget: Some(std::time::Duration::from_millis(500)),
        }
    }
}

/// One control step, as logged.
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

/// The gripper command for a knot: p_S from the kinematics plus the planned
/// force over the grasp stiffness (the paper's stiffness control).
fn gripper_command(sc: &Scenario, x: [f64; 3], w_g: [f64; 2], k: f64) -> [f64; 2] {
    let f = rot_c(x[2], w_g);
    add(kinematics(sc, x).p_s, [f[0] / k, f[1] / k])
}

/// Runs an episode: `planner_sc` is what the planner believes, `sc` the plant.
pub fn run(
    sc: &Scenario,
    cfg: &EpisodeConfig,
    planner: &mut dyn Planner,
) -> anyhow::Result<EpisodeResult> {
    let (plan, plan_x) = planner.plan(sc)?;
    let sim_cfg = SimConfig {
        object_mass: cfg.plant_mass,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(sc, sim_cfg, cfg.slip);
    cfg.pushes.iter().for_each(|p| sim.add_push(*p));
    let k_grasp = sim.grasp_stiffness();
    let gel = GelModel::default();
    let (regression, _) = SlipRegression::fit(
        &calibration_run(&gel, cfg.seed ^ 0xCA11, 400, 60f64.to_radians()),
        5,
        5,
    )?;
    let mut noise = Noise::new(cfg.seed);
    let reference_frame = gel.frame(0.0, &mut noise);
    let mut est_cfg = EstimatorConfig::for_scenario(sc);
    let mut last_valid = sc.start[0];
    let n = sc.horizon;
    let layout = Layout::new(n);
    let hold_knots = (cfg.hold / sc.dt).round() as usize;
    let mut history: Vec<Observation> = Vec::new();
    let mut log = Vec::new();
    let mut truth = Vec::new();
    let mut warm: Warm = Some((plan_x.clone(), None));
    let mut cmd = sim.commanded();
    // The last MPC command (target state and force), held when a step fails.
    let mut held = (plan.state(0), plan.w_g[0]);
    let mut max_err: f64 = 0.0;
    let mut solve_ms = Vec::new();
    let mut wall = std::time::Duration::ZERO;
    // Closed loop: the knot at which B was (re)touched, the MPC's time zero.
    let mut touched_at: Option<usize> = None;
    let mut approach = Approach::default();
    for j in 0..=n + hold_knots {
        let now = sim.truth();
        let frame = gel.frame(now.theta_s, &mut noise);
        let theta_s_est = regression.predict(&frame, &reference_frame);
        // The encoders read where the stiffness-controlled gripper is (S),
        // not where it was commanded.
        history.push(Observation {
            p_s: now.p_s,
            theta_g: now.theta_g,
            theta_s: theta_s_est,
        });
        let est = estimate(&est_cfg, &history).ok();
        // An invalid estimate (a contact slipped, or B is not yet touched)
        // is not used: hold the last valid angle and start a new history
        // from it, so that the fit recovers once the contacts stick again.
        let theta_o_est = match &est {
            Some(e) if e.valid => {
                last_valid = e.current();
                last_valid
            }
            _ => {
                let newest = history[history.len() - 1];
                history = vec![newest];
                est_cfg.theta_o0 = last_valid;
                last_valid
            }
        };
        max_err = max_err.max((theta_o_est - now.theta_o).abs());
        let valid = est.as_ref().is_some_and(|e| e.valid);
        if cfg.controller == Controller::Closed && touched_at.is_none() && valid {
            touched_at = Some(j);
        }
        let knot = j.min(n);
        // Open loop: the plan assumes a pivoting grasp from the start.
        sim.set_grip(match (cfg.controller, touched_at) {
            (Controller::Closed, None) => Grip::Firm,
            _ => Grip::Pivot,
        });
        let (goal_cmd, theta_g, w_g, ms, its) = match (cfg.controller, touched_at) {
            (Controller::Open, _) => {
                let next = (j + 1).min(n);
                let x = plan.state(next);
                let cmd = gripper_command(sc, x, plan.w_g[knot], k_grasp);
                (cmd, plan.theta_g[next], plan.w_g[knot], 0.0, 0)
            }
            (Controller::Closed, None) => {
                let newest = history[history.len() - 1];
                let s = approach.next(&est_cfg, theta_o_est, cmd.0, &newest);
                (s, cmd.1, [0.0; 2], 0.0, 0)
            }
            (Controller::Closed, Some(j0)) => {
                let knot = (j - j0).min(n);
                let x_hat = [
                    theta_o_est,
                    now.theta_g + theta_s_est + est_cfg.delta,
                    now.theta_g,
                ];
                let reference = reference_from_plan(&plan.theta_o, knot, n);
                let t0 = std::time::Instant::now();
                let answer = planner.step(sc, x_hat, &reference, warm.clone(), cfg.step_budget);
                wall += t0.elapsed();
                match answer {
                    Ok(step) if step.solved => {
                        solve_ms.push(step.solve_ms);
                        let (x, m) = layout.shift(&step.x, &step.multipliers, 1);
                        warm = Some((x, Some(m)));
                        let x1 = step
                            .trajectory
                            .state(cfg.lead_knots.clamp(1, step.trajectory.knots() - 1));
                        held = (x1, step.trajectory.w_g[0]);
                        let cmd = gripper_command(sc, x1, held.1, k_grasp);
                        (cmd, x1[2], held.1, step.solve_ms, step.iterations)
                    }
                    // No answer within the step's budget: hold the last
                    // command; the next step starts from the same warm start.
                    other => {
                        let (ms, its) = other.map_or((f64::NAN, 0), |s| (s.solve_ms, s.iterations));
                        let cmd = gripper_command(sc, held.0, held.1, k_grasp);
                        (cmd, held.0[2], held.1, ms, its)
                    }
                }
            }
        };
        log.push(StepLog {
            t: now.t,
            knot: j,
            theta_o_true: now.theta_o,
            theta_o_est,
            theta_o_ref: plan.theta_o[knot],
            theta_s_true: now.theta_s,
            theta_s_est,
            theta_g_cmd: theta_g,
            w_g,
            estimator_valid: valid,
            contact: cfg.controller == Controller::Open || touched_at.is_some(),
            solve_ms: ms,
            iterations: its,
        });
        // Move the command toward the next knot's over the knot's time.
        let goal_cmd = (goal_cmd, theta_g);
        let chunks = 10;
        for c in 1..=chunks {
            let s = c as f64 / chunks as f64;
            let p = [
                cmd.0[0] + s * (goal_cmd.0[0] - cmd.0[0]),
                cmd.0[1] + s * (goal_cmd.0[1] - cmd.0[1]),
            ];
            sim.command(p, cmd.1 + s * (goal_cmd.1 - cmd.1));
            sim.advance(sc.dt / chunks as f64);
            truth.push(sim.truth());
        }
        cmd = goal_cmd;
    }
    let (success, failure, final_theta_o) = judge(sc, &truth, cfg.max_b_loss);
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
            solve_ms.len() as f64 / wall.as_secs_f64()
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
