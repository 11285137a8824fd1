//! What `sim`, `daemon` and `mock-robot` share: the simulated robot's
//! settings, and an episode's summary, logs and plots.
use crate::daemon::realtime::RealTimeConfig;
use crate::daemon::{ControllerKind, EpisodeConfig, EpisodeResult, OffPaper, StepLog};
use crate::model::Scenario;
use crate::report::{line_chart, scene, Series};
use crate::robot::{Disturbances, SimRobot};
use crate::sim::{Push, SlipAt, Start};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The simulated robot: the plant's disturbances, the pads' rate and noise.
#[derive(Debug, clap::Args)]
pub struct SimRobotArgs {
    /// The tool's slip in the grasp at t = 0, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub slip_deg: f64,
    /// When the slip happened: before contact (the tool's tip starts off B)
    /// or after it (the slipped tool's face touches B: the paper's Table I).
    #[arg(long, value_enum, default_value_t = SlipAtArg::Before)]
    pub slip_at: SlipAtArg,
    /// Push the object at these times (s), for --push-duration with --push-force.
    #[arg(long = "push-at", value_name = "SECONDS")]
    pub push_at: Vec<f64>,
    /// How long each push lasts (s).
    #[arg(long, default_value_t = 0.2)]
    pub push_duration: f64,
    /// Push force (N, world x).
    #[arg(long, default_value_t = -0.5, allow_negative_numbers = true)]
    pub push_force: f64,
    /// Where the push acts, in the object's frame (m from the pivot A;
    /// default: the centre of mass).
    #[arg(
        long,
        value_name = "X,Y",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    pub push_point: Option<Vec<f64>>,
    /// Seed of the tactile noise (and of the regression's calibration run).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Tactile frames per second.
    #[arg(long, default_value_t = 30.0)]
    pub tactile_hz: f64,
}

impl SimRobotArgs {
    /// The simulated robot for scenario `sc`, with the plant's object mass
    /// when it differs from the scenario's.
    pub fn robot(&self, sc: &Scenario, plant_mass: Option<f64>) -> anyhow::Result<SimRobot> {
        super::arg_ensure!(
            self.tactile_hz.is_finite() && self.tactile_hz >= 1.0,
            "--tactile-hz = {}: must be >= 1",
            self.tactile_hz
        );
        let d = self.disturbances(plant_mass)?;
        Ok(SimRobot::new(sc, &d, self.seed, self.tactile_hz))
    }

    /// The disturbances, with the plant's mass when it differs.
    pub fn disturbances(&self, plant_mass: Option<f64>) -> anyhow::Result<Disturbances> {
        super::arg_ensure!(
            self.slip_deg.is_finite() && self.slip_deg.abs() <= 30.0,
            "--slip-deg = {}: must be within ±30",
            self.slip_deg
        );
        for &t in &self.push_at {
            super::arg_ensure!(t.is_finite() && t >= 0.0, "--push-at = {t}: must be >= 0");
        }
        super::arg_ensure!(
            self.push_duration.is_finite() && self.push_duration > 0.0,
            "--push-duration = {}: must be > 0",
            self.push_duration
        );
        super::arg_ensure!(
            self.push_force.is_finite(),
            "--push-force = {}: must be finite",
            self.push_force
        );
        let point = match self.push_point.as_deref() {
            None => None,
            Some(&[x, y]) => {
                super::arg_ensure!(
                    x.is_finite() && y.is_finite() && x.hypot(y) <= 1.0,
                    "--push-point = {x},{y}: must be within 1 m of the pivot"
                );
                Some([x, y])
            }
            Some(other) => {
                let n = other.len();
                return Err(
                    super::InvalidArg(format!("--push-point: two numbers X,Y, got {n}")).into(),
                );
            }
        };
        if let Some(m) = plant_mass {
            super::arg_ensure!(m.is_finite() && m > 0.0, "object mass {m} kg: must be > 0");
        }
        Ok(Disturbances {
            start: Start {
                slip: self.slip_deg.to_radians(),
                slip_at: self.slip_at.into(),
                ..Start::default()
            },
            pushes: self
                .push_at
                .iter()
                .map(|&at| Push {
                    at,
                    duration: self.push_duration,
                    force: [self.push_force, 0.0],
                    point,
                })
                .collect(),
            plant_mass,
            ..Disturbances::default()
        })
    }
}

/// `--slip-at`: when the grasp slipped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SlipAtArg {
    Before,
    Contact,
}

impl From<SlipAtArg> for SlipAt {
    fn from(s: SlipAtArg) -> Self {
        match s {
            SlipAtArg::Before => Self::Before,
            SlipAtArg::Contact => Self::Contact,
        }
    }
}

/// `--controller`: open replays the plan; closed runs the tactile MPC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerArg {
    Open,
    Closed,
}

impl From<ControllerArg> for ControllerKind {
    fn from(c: ControllerArg) -> Self {
        match c {
            ControllerArg::Open => Self::Open,
            ControllerArg::Closed => Self::Closed,
        }
    }
}

/// `--mpc-async`: where the MPC runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MpcAsync {
    /// The loop waits for each step (measured at 10 Hz: 10 of 10 real-time
    /// episodes after a 10° slip and 10 of 10 without, on this machine).
    Off,
    /// In its own thread; the loop never waits (experimental: see README).
    On,
    /// On for a real-time robot, off for a lockstep one.
    Auto,
}

/// How the closed loop runs its MPC, and the lead both loops command
/// (sim, daemon, bench realtime).
#[derive(Debug, clap::Args)]
pub struct MpcLoopArgs {
    /// off: the loop waits for each MPC step; on: the MPC runs in its own
    /// thread with delay compensation and the loop never waits for it; auto:
    /// on for a real-time robot only.
    #[arg(long, value_enum, default_value_t = MpcAsync::Off)]
    pub mpc_async: MpcAsync,
    /// Bound each MPC step's Ipopt iterations (a real-time iteration scheme:
    /// warm-started from the last step, the last iterate is used).
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub mpc_max_iter: Option<u32>,
    /// An MPC answer older than this many knots is not applied.
    #[arg(long, default_value_t = RealTimeConfig::default().max_age_knots, value_name = "N")]
    pub max_age_knots: usize,
    /// After this many dropped MPC answers in a row the asynchronous loop
    /// holds as the blocking one does at a miss (and says so).
    #[arg(long, default_value_t = RealTimeConfig::default().max_misses, value_name = "N")]
    pub max_misses: usize,
    /// Solve an MPC step at most once per this many knots; a loop faster
    /// than the knots (--rate) commands the newest answer, interpolated, in
    /// between (0: at every control step).
    #[arg(
        long,
        default_value_t = RealTimeConfig::default().post_every_knots,
        value_name = "K",
        value_parser = knots
    )]
    pub mpc_every_knots: f64,
    #[command(flatten)]
    pub lead: LeadArgs,
    #[command(flatten)]
    pub off_paper: OffPaperArgs,
}

/// The lead both loops command (sim, daemon, bench realtime, bench paper
/// alike).
#[derive(Debug, clap::Args)]
pub struct LeadArgs {
    /// Both loops command the state this many knots ahead (the plan's, or
    /// the MPC's), a lead for the tool's lag behind the gripper; MODEL.md
    /// commands x_1, i.e. 1 (on R1 the closed loop then ends short of the
    /// goal: README, "The lead and the rate limit").
    #[arg(
        long,
        default_value_t = EpisodeConfig::default().lead_knots,
        value_name = "N",
        value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=40)
    )]
    pub lead_knots: usize,
}

impl LeadArgs {
    /// These settings as command-line arguments, for a child process.
    pub fn args(&self) -> Vec<String> {
        vec!["--lead-knots".into(), self.lead_knots.to_string()]
    }
}

/// Where the closed loop's MPC departs from the paper's (sim, daemon, bench
/// realtime, bench paper alike).
#[derive(Debug, clap::Args)]
pub struct OffPaperArgs {
    /// Off MODEL.md (experimental): add w Σ (θ_T − θ_G − its value at x̂)²
    /// to each MPC step's cost, holding the grasp angle the step starts
    /// from; 0 (the default) solves MODEL.md's SolveMpcStep.
    #[arg(long, default_value_t = 0.0, value_name = "W", value_parser = grasp_weight)]
    pub mpc_grasp_weight: f64,
    /// Off the paper's controller (experimental): when the model cannot
    /// hold x̂ at rest (a step from it is infeasible), step from the nearest
    /// state it can hold instead.
    #[arg(long)]
    pub mpc_nearest: bool,
    /// Off the paper's controller (experimental; both loops): command the
    /// force of the knot whose state is commanded (the lead's), not the
    /// present knot's force.
    #[arg(long)]
    pub lead_force: bool,
    /// Off the paper's controller (experimental; the blocking closed loop,
    /// `--mpc-async off` on a real-time robot): integral action with gain L
    /// in [0, 1]: each MPC step adds L times B's shortfall (where the last
    /// solved answer put B now, less where x̂ has it) to an offset the
    /// gripper is sent by, unless that answer stepped from the nearest
    /// holdable state; 0 (the default) is none.
    #[arg(long, default_value_t = 0.0, value_name = "L", value_parser = integral_gain)]
    pub mpc_integral: f64,
}

impl OffPaperArgs {
    pub fn off_paper(&self) -> OffPaper {
        OffPaper {
            grasp_weight: self.mpc_grasp_weight,
            nearest: self.mpc_nearest,
            lead_force: self.lead_force,
            integral: self.mpc_integral,
        }
    }

    /// These settings as command-line arguments, for a child process (f64's
    /// `Display` round-trips).
    pub fn args(&self) -> Vec<String> {
        let mut a = vec![
            "--mpc-grasp-weight".into(),
            self.mpc_grasp_weight.to_string(),
        ];
        if self.mpc_nearest {
            a.push("--mpc-nearest".into());
        }
        if self.lead_force {
            a.push("--lead-force".into());
        }
        if self.mpc_integral > 0.0 {
            a.extend(["--mpc-integral".into(), self.mpc_integral.to_string()]);
        }
        a
    }
}

impl MpcLoopArgs {
    /// The episode's settings with these.
    pub fn apply(&self, cfg: EpisodeConfig) -> EpisodeConfig {
        EpisodeConfig {
            mpc_async: match self.mpc_async {
                MpcAsync::Auto => None,
                MpcAsync::On => Some(true),
                MpcAsync::Off => Some(false),
            },
            realtime: RealTimeConfig {
                max_age_knots: self.max_age_knots,
                max_misses: self.max_misses.max(1),
                post_every_knots: self.mpc_every_knots,
                ..cfg.realtime
            },
            lead_knots: self.lead.lead_knots,
            off_paper: self.off_paper.off_paper(),
            ..cfg
        }
    }
}

/// A number of knots: finite and at least 0.
fn knots(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(k) if k.is_finite() && k >= 0.0 => Ok(k),
        _ => Err(format!("{v:?}: must be a number of knots, at least 0")),
    }
}

/// The MPC's grasp weight, within [`crate::model::limits::GRASP_WEIGHT`].
fn grasp_weight(v: &str) -> Result<f64, String> {
    within(&crate::model::limits::GRASP_WEIGHT, "--mpc-grasp-weight", v)
}

/// The integral action's gain: a fraction of each step's shortfall, in
/// [0, 1] (above 1 a step would add more than the shortfall).
fn integral_gain(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(l) if (0.0..=1.0).contains(&l) => Ok(l),
        _ => Err(format!("{v:?}: must be a number from 0 to 1")),
    }
}

/// A flag's number, within its physical range (the error names the flag).
pub fn within(limit: &crate::model::limits::Limit, flag: &str, v: &str) -> Result<f64, String> {
    let x = v.parse::<f64>().map_err(|e| format!("{v:?}: {e}"))?;
    limit.check(flag, x).map_err(|e| e.to_string())
}

/// How an episode's result is shown.
#[derive(Debug, clap::Args)]
pub struct OutputArgs {
    /// Print one JSON object (the summary) on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write the step log (CSV, JSON) and plots into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

#[derive(Serialize)]
struct Summary<'a> {
    controller: ControllerKind,
    success: bool,
    failure: &'a Option<String>,
    cause: &'a Option<crate::daemon::Cause>,
    final_theta_o: f64,
    max_estimator_error_deg: f64,
    mpc_median_ms: f64,
    mpc_rate_hz: f64,
    mpc_latency_p50_ms: f64,
    mpc_latency_p95_ms: f64,
    mpc_misses: usize,
    mpc_late: usize,
    max_age_knots: f64,
    steps: usize,
    stopped: &'a Option<String>,
}

/// Prints the summary, writes the files; the exit code (0: success).
pub fn report(sc: &Scenario, r: &EpisodeResult, o: &OutputArgs) -> anyhow::Result<i32> {
    if o.json {
        let s = Summary {
            controller: r.controller,
            success: r.success,
            failure: &r.failure,
            cause: &r.cause,
            final_theta_o: r.final_theta_o,
            max_estimator_error_deg: r.max_estimator_error_deg,
            mpc_median_ms: r.mpc_median_ms,
            mpc_rate_hz: r.mpc_rate_hz,
            mpc_latency_p50_ms: r.mpc_latency_p50_ms,
            mpc_latency_p95_ms: r.mpc_latency_p95_ms,
            mpc_misses: r.mpc_misses,
            mpc_late: r.mpc_late,
            max_age_knots: r.max_age_knots,
            steps: r.steps,
            stopped: &r.stopped,
        };
        println!("{}", serde_json::to_string(&s)?);
    } else {
        println!(
            "{:?} loop: {} — θ_O {:.2}° (goal {:.2}°), estimator error ≤ {:.2}°, MPC median {:.1} ms at {:.1} Hz, {} steps{}",
            r.controller,
            if r.success { "success" } else { "FAILED" },
            r.final_theta_o.to_degrees(),
            r.goal.to_degrees(),
            r.max_estimator_error_deg,
            r.mpc_median_ms,
            r.mpc_rate_hz,
            r.steps,
            r.failure.as_ref().map(|f| format!(": {f}")).unwrap_or_default()
        );
    }
    if let Some(dir) = &o.out {
        write(dir, sc, r)?;
        if !o.json {
            println!("wrote {}", dir.display());
        }
    }
    Ok(if r.success { 0 } else { 1 })
}

/// The step log as CSV and JSON, and the plots.
pub fn write(dir: &Path, sc: &Scenario, r: &EpisodeResult) -> anyhow::Result<()> {
    write_log(dir, r)?;
    plots(dir, sc, r)
}

/// The step log: `steps.csv` (one row per control step) and `episode.json`
/// (the summary, the log and the ground truth) into `dir`, created if need be.
pub fn write_log(dir: &Path, r: &EpisodeResult) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    let mut csv = String::from("t,knot,theta_o_true,theta_o_est,theta_o_ref,theta_s_true,theta_s_est,theta_g_cmd,w_g_x,w_g_y,estimator_valid,estimator_rms_mm,contact,solve_ms,iterations,latency_ms,age_knots,misses,late,holding,asked_margin_n,asked_binding\n");
    for l in &r.log {
        csv += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            l.t,
            l.knot,
            l.theta_o_true,
            l.theta_o_est,
            l.theta_o_ref,
            l.theta_s_true,
            l.theta_s_est,
            l.theta_g_cmd,
            l.w_g[0],
            l.w_g[1],
            l.estimator_valid,
            l.estimator_rms_mm,
            l.contact,
            l.solve_ms,
            l.iterations,
            l.latency_ms,
            l.age_knots,
            l.misses,
            l.late,
            l.holding,
            l.asked_margin_n,
            l.asked_binding.unwrap_or("")
        );
    }
    std::fs::write(dir.join("steps.csv"), csv)?;
    std::fs::write(dir.join("episode.json"), serde_json::to_string(r)?)?;
    Ok(())
}

/// An episode's plots (θ_O, θ_S, θ_G, w_G, the scene) into `dir`.
fn plots(dir: &Path, sc: &Scenario, r: &EpisodeResult) -> anyhow::Result<()> {
    let deg = |name: &'static str, f: &dyn Fn(&StepLog) -> f64| Series {
        name,
        points: r.log.iter().map(|l| (l.t, f(l).to_degrees())).collect(),
    };
    line_chart(
        dir,
        "theta_o",
        "θ_O: estimate, ground truth, reference",
        "degrees",
        &[
            deg("estimate", &|l| l.theta_o_est),
            deg("ground truth", &|l| l.theta_o_true),
            deg("reference (plan)", &|l| l.theta_o_ref),
        ],
    )?;
    line_chart(
        dir,
        "theta_g",
        "Gripper angle θ_G (commanded)",
        "degrees",
        &[deg("θ_G", &|l| l.theta_g_cmd)],
    )?;
    line_chart(
        dir,
        "theta_s",
        "Tool rotation in the grasp θ_S: tactile vs ground truth",
        "degrees",
        &[
            deg("tactile", &|l| l.theta_s_est),
            deg("ground truth", &|l| l.theta_s_true),
        ],
    )?;
    line_chart(
        dir,
        "forces",
        "Gripper force w_G (commanded)",
        "newtons",
        &[
            Series {
                name: "w_G x",
                points: r.log.iter().map(|l| (l.t, l.w_g[0])).collect(),
            },
            Series {
                name: "w_G y",
                points: r.log.iter().map(|l| (l.t, l.w_g[1])).collect(),
            },
        ],
    )?;
    scene::write(dir, sc, &scene::truth_poses(sc, &r.truth))?;
    Ok(())
}
