//! What `sim`, `daemon` and `mock-robot` share: the simulated robot's
//! settings, and an episode's summary, logs and plots.
use super::ranges::{count, within};
use crate::daemon::config::ranges;
use crate::daemon::{ControllerConfig, ControllerKind, EpisodeResult, MpcMode, Preset, StepLog};
use crate::model::rti::Scheme;
use crate::model::Scenario;
use crate::report::{line_chart, scene, Series};
use crate::robot::ranges as robot_ranges;
use crate::robot::{Disturbances, SimRobot};
use crate::sim::{Push, SlipAt, Start};
use std::path::{Path, PathBuf};

/// The simulated robot: the plant's disturbances, the pads' rate and noise.
#[derive(Debug, clap::Args)]
pub struct SimRobotArgs {
    /// The tool's slip in the grasp at t = 0, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = super::ranges::slip_deg)]
    pub slip_deg: f64,
    /// When the slip happened: before contact (the tool's tip starts off B)
    /// or after it (the slipped tool's face touches B: the paper's Table I).
    #[arg(long, value_enum, default_value_t = SlipAtArg::Before)]
    pub slip_at: SlipAtArg,
    /// Push the object at these times (s), for --push-duration with --push-force.
    #[arg(long = "push-at", value_name = "SECONDS", value_parser = push_at)]
    pub push_at: Vec<f64>,
    /// How long each push lasts (s).
    #[arg(long, default_value_t = 0.2, value_parser = push_duration)]
    pub push_duration: f64,
    /// Push force (N, world x; within ±20).
    #[arg(long, default_value_t = -0.5, allow_negative_numbers = true, value_parser = push_force)]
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
    #[arg(long, default_value_t = 30.0, value_parser = tactile_hz)]
    pub tactile_hz: f64,
}

impl SimRobotArgs {
    /// The simulated robot for scenario `sc`, with the plant's object mass
    /// when it differs from the scenario's.
    pub fn robot(&self, sc: &Scenario, plant_mass: Option<f64>) -> anyhow::Result<SimRobot> {
        let d = self.disturbances(plant_mass)?;
        Ok(SimRobot::new(sc, &d, self.seed, self.tactile_hz))
    }

    /// The disturbances, with the plant's mass when it differs.
    pub fn disturbances(&self, plant_mass: Option<f64>) -> anyhow::Result<Disturbances> {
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
            crate::model::limits::OBJECT_MASS
                .check("the plant's object mass", m)
                .map_err(|e| super::InvalidArg(e.to_string()))?;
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

/// `--mpc-async`: where the MPC runs (`mpc.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MpcAsync {
    /// The loop waits for each step: "blocking".
    Off,
    /// In its own thread; the loop never waits: "asynchronous" (experimental).
    On,
    /// On for a real-time robot, off for a lockstep one: "auto".
    Auto,
}

impl From<MpcAsync> for MpcMode {
    fn from(m: MpcAsync) -> Self {
        match m {
            MpcAsync::Off => Self::Blocking,
            MpcAsync::On => Self::Asynchronous,
            MpcAsync::Auto => Self::Auto,
        }
    }
}

/// The controller's configuration (sim, daemon, bench paper, bench
/// realtime, config show alike): a preset, optionally a TOML file over it,
/// and flags over both. `docs/CONTROLLER.md` says what each setting does.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ControllerArgs {
    /// The configuration to start from: `default` (the product's, the best
    /// measured) or `paper` (the paper's eq. mpc_opt exactly).
    #[arg(long, value_name = "default|paper", value_parser = preset, help_heading = "Controller")]
    pub preset: Option<Preset>,
    /// A TOML file of the form `tactool config show` prints; its keys
    /// overlay the preset, the flags below overlay it.
    #[arg(long, value_name = "FILE", help_heading = "Controller")]
    pub config: Option<PathBuf>,
    /// The configuration as TOML text (what a bench passes its child
    /// processes).
    #[arg(long, value_name = "TOML", hide = true, conflicts_with_all = ["preset", "config"])]
    pub config_toml: Option<String>,
    /// mpc.mode: off (blocking: the loop waits for each step), on
    /// (asynchronous, with delay compensation), auto (on for a real-time
    /// robot only).
    #[arg(long, value_enum, help_heading = "Controller")]
    pub mpc_async: Option<MpcAsync>,
    /// mpc.max_iter: bound each MPC step's Ipopt iterations (warm-started,
    /// the last iterate is used).
    #[arg(long, value_name = "K", value_parser = max_iter, help_heading = "Controller")]
    pub mpc_max_iter: Option<u32>,
    /// mpc.scheme: full (Ipopt to convergence) or rti (one real-time
    /// iteration per step).
    #[arg(long, value_name = "SCHEME", value_parser = scheme, help_heading = "Controller")]
    pub mpc_scheme: Option<Scheme>,
    /// mpc.rate_hz: control steps per second (default: one per knot, 1/dt).
    #[arg(long, value_name = "HZ", value_parser = rate_hz, help_heading = "Controller")]
    pub rate: Option<f64>,
    /// mpc.every_knots: solve a step at most once per this many knots (0:
    /// at every control step).
    #[arg(long, value_name = "K", value_parser = knots, help_heading = "Controller")]
    pub mpc_every_knots: Option<f64>,
    /// mpc.grasp_weight: W_S, holding the grasp angle θ_T − θ_G the step
    /// starts from (0: the paper's eq. mpc_opt).
    #[arg(long, value_name = "W", value_parser = grasp_weight, help_heading = "Controller")]
    pub mpc_grasp_weight: Option<f64>,
    /// mpc.nearest: step from the nearest state the model can hold when it
    /// cannot hold x̂ (`--mpc-nearest false`: from x̂, as the paper).
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true",
          help_heading = "Controller")]
    pub mpc_nearest: Option<bool>,
    /// command.lead_knots: both loops command the state this many knots
    /// ahead (MODEL.md commands x_1, i.e. 1).
    #[arg(long, value_name = "N", value_parser = lead_knots, help_heading = "Controller")]
    pub lead_knots: Option<usize>,
    /// command.lead_force: command the lead knot's force, not the present
    /// knot's (`--lead-force false`: the paper's).
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true",
          help_heading = "Controller")]
    pub lead_force: Option<bool>,
    /// command.integral: integral action's gain L in [0, 1] (blocking loop
    /// only; 0: none).
    #[arg(long, value_name = "L", value_parser = integral_gain, help_heading = "Controller")]
    pub mpc_integral: Option<f64>,
    /// command.force_rate: until the mass estimate is confident, the
    /// commanded force may grow this many N/s until the object turns, then
    /// not at all (0: unlimited).
    #[arg(long, value_name = "N_PER_S", value_parser = force_rate, help_heading = "Controller")]
    pub force_rate: Option<f64>,
    /// estimator.history: samples in the estimator's sliding history.
    #[arg(long, value_name = "N", value_parser = history, help_heading = "Controller")]
    pub estimator_history: Option<usize>,
    /// estimator.mass: estimate the object's mass from the wrench the robot
    /// reports and step the MPC with it once confident (`--estimate-mass
    /// false`: the believed mass throughout, as the paper).
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true",
          help_heading = "Controller")]
    pub estimate_mass: Option<bool>,
    /// safety.max_age_knots: an MPC answer older than this is not applied.
    #[arg(long, value_name = "N", value_parser = max_age_knots, help_heading = "Controller")]
    pub max_age_knots: Option<usize>,
    /// safety.max_misses: dropped answers in a row after which the
    /// asynchronous loop holds a safe command.
    #[arg(long, value_name = "N", value_parser = max_misses, help_heading = "Controller")]
    pub max_misses: Option<usize>,
}

impl ControllerArgs {
    /// The effective configuration: the preset, the file's keys over it,
    /// the flags over both; validated (the error names the field).
    pub fn resolve(&self) -> anyhow::Result<ControllerConfig> {
        let base = self.preset.unwrap_or_default().config();
        let mut c = match (&self.config, &self.config_toml) {
            (Some(path), _) => {
                let text = super::read_limited(path, "--config")?;
                overlay(base, &text)
                    .map_err(|e| super::InvalidArg(format!("--config {}: {e}", path.display())))?
            }
            (None, Some(text)) => {
                overlay(base, text).map_err(|e| super::InvalidArg(format!("--config-toml: {e}")))?
            }
            (None, None) => base,
        };
        let set = |dst: &mut f64, v: Option<f64>| *dst = v.unwrap_or(*dst);
        if let Some(m) = self.mpc_async {
            c.mpc.mode = m.into();
        }
        c.mpc.max_iter = self.mpc_max_iter.or(c.mpc.max_iter);
        c.mpc.scheme = self.mpc_scheme.unwrap_or(c.mpc.scheme);
        c.mpc.rate_hz = self.rate.or(c.mpc.rate_hz);
        set(&mut c.mpc.every_knots, self.mpc_every_knots);
        set(&mut c.mpc.grasp_weight, self.mpc_grasp_weight);
        c.mpc.nearest = self.mpc_nearest.unwrap_or(c.mpc.nearest);
        c.command.lead_knots = self.lead_knots.unwrap_or(c.command.lead_knots);
        c.command.lead_force = self.lead_force.unwrap_or(c.command.lead_force);
        set(&mut c.command.integral, self.mpc_integral);
        set(&mut c.command.force_rate, self.force_rate);
        c.estimator.history = self.estimator_history.unwrap_or(c.estimator.history);
        c.estimator.mass = self.estimate_mass.unwrap_or(c.estimator.mass);
        c.safety.max_age_knots = self.max_age_knots.unwrap_or(c.safety.max_age_knots);
        c.safety.max_misses = self.max_misses.unwrap_or(c.safety.max_misses);
        c.validate().map_err(|e| super::InvalidArg(e.to_string()))?;
        Ok(c)
    }
}

/// `base` with the keys of the TOML `text` over it, validated.
fn overlay(base: ControllerConfig, text: &str) -> Result<ControllerConfig, String> {
    let over: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    let mut merged: toml::Table = toml::from_str(&base.to_toml()).map_err(|e| e.to_string())?;
    for (section, v) in over {
        match (merged.get_mut(&section), v) {
            (Some(toml::Value::Table(m)), toml::Value::Table(t)) => m.extend(t),
            (_, v) => {
                merged.insert(section, v);
            }
        }
    }
    ControllerConfig::from_toml(&toml::to_string(&merged).map_err(|e| e.to_string())?)
        .map_err(|e| e.to_string())
}

/// A preset by name.
fn preset(v: &str) -> Result<Preset, String> {
    Preset::from_name(v).ok_or_else(|| {
        let names: Vec<_> = Preset::ALL.iter().map(|p| p.name()).collect();
        format!("{v:?}: not a preset (one of {})", names.join(", "))
    })
}

// The simulated robot's flags, each within its range (`robot::ranges`).
fn push_at(v: &str) -> Result<f64, String> {
    within(&robot_ranges::PUSH_AT, "--push-at", v)
}
fn push_duration(v: &str) -> Result<f64, String> {
    within(&robot_ranges::PUSH_DURATION, "--push-duration", v)
}
fn push_force(v: &str) -> Result<f64, String> {
    within(&robot_ranges::PUSH_FORCE, "--push-force", v)
}
fn tactile_hz(v: &str) -> Result<f64, String> {
    within(&robot_ranges::TACTILE_HZ, "--tactile-hz", v)
}

// The controller's flags, each within its setting's range
// (`daemon::config::ranges`, which `ControllerConfig::validate` checks).
fn rate_hz(v: &str) -> Result<f64, String> {
    within(&ranges::RATE_HZ, "--rate", v)
}
fn knots(v: &str) -> Result<f64, String> {
    within(&ranges::EVERY_KNOTS, "--mpc-every-knots", v)
}
fn grasp_weight(v: &str) -> Result<f64, String> {
    within(&crate::model::limits::GRASP_WEIGHT, "--mpc-grasp-weight", v)
}
fn integral_gain(v: &str) -> Result<f64, String> {
    within(&ranges::INTEGRAL, "--mpc-integral", v)
}
fn force_rate(v: &str) -> Result<f64, String> {
    within(&ranges::FORCE_RATE, "--force-rate", v)
}
fn scheme(v: &str) -> Result<Scheme, String> {
    v.parse().map_err(|e| format!("--mpc-scheme: {e}"))
}
fn max_iter(v: &str) -> Result<u32, String> {
    count(&ranges::MAX_ITER, "--mpc-max-iter", v)
}
fn lead_knots(v: &str) -> Result<usize, String> {
    count(&ranges::LEAD_KNOTS, "--lead-knots", v)
}
fn history(v: &str) -> Result<usize, String> {
    count(&ranges::HISTORY, "--estimator-history", v)
}
fn max_age_knots(v: &str) -> Result<usize, String> {
    count(&ranges::MAX_AGE_KNOTS, "--max-age-knots", v)
}
fn max_misses(v: &str) -> Result<usize, String> {
    count(&ranges::MAX_MISSES, "--max-misses", v)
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

/// Prints the summary, writes the files; the exit code (0: success).
pub fn report(sc: &Scenario, r: &EpisodeResult, o: &OutputArgs) -> anyhow::Result<i32> {
    if o.json {
        println!("{}", serde_json::to_string(&r.summary)?);
    } else {
        println!(
            "{:?} loop: {} — θ_O {:.2}° (goal {:.2}°), estimator error ≤ {:.2}°, MPC median {:.1} ms at {:.1} Hz{}, {} steps{}",
            r.summary.controller,
            if r.summary.success { "success" } else { "FAILED" },
            r.summary.final_theta_o.to_degrees(),
            r.summary.goal.to_degrees(),
            r.summary.max_estimator_error_deg,
            r.summary.mpc_median_ms,
            r.summary.mpc_rate_hz,
            if r.summary.mpc_qp_iterations_max > 0 {
                format!(
                    " (QP iterations median {}, max {})",
                    r.summary.mpc_qp_iterations_p50, r.summary.mpc_qp_iterations_max
                )
            } else {
                String::new()
            },
            r.summary.steps,
            r.summary.failure.as_ref().map(|f| format!(": {f}")).unwrap_or_default()
        );
    }
    if let Some(dir) = &o.out {
        write(dir, sc, r)?;
        if !o.json {
            println!("wrote {}", dir.display());
        }
    }
    Ok(if r.summary.success { 0 } else { 1 })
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
    let mut csv = csv::Writer::from_path(dir.join("steps.csv"))?;
    for l in &r.log {
        csv.serialize(l)?;
    }
    csv.flush()?;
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
                points: r.log.iter().map(|l| (l.t, l.w_g_x)).collect(),
            },
            Series {
                name: "w_G y",
                points: r.log.iter().map(|l| (l.t, l.w_g_y)).collect(),
            },
        ],
    )?;
    scene::write(dir, sc, &scene::truth_poses(sc, &r.truth))?;
    Ok(())
}
