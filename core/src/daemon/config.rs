//! The controller's one configuration: every setting of the closed loop
//! (and the open loop's lead), in four sections, as `--config FILE` reads
//! it and `tactool config show` prints it (TOML). Plain data, validated once
//! ([`ControllerConfig::validate`]: the error names the field); two named
//! presets ([`Preset`]). `docs/CONTROLLER.md` says what each setting does
//! and what it measured.
use crate::model::limits::{OutOfRange, GRASP_WEIGHT};
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// The closed loop's settings (`Default`: the product's preset).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    pub mpc: MpcConfig,
    pub command: CommandConfig,
    pub estimator: EstimatorSection,
    pub safety: SafetyConfig,
}

/// Where the MPC runs and what each step solves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    /// W_S, the grasp weight of SolveMpcStep's cost (`docs/MODEL.md`): it
    /// holds θ_T − θ_G at the step's start; 0 is the paper's eq. (mpc_opt).
    pub grasp_weight: f64,
    /// When the model cannot hold x̂ at rest (a step from it is
    /// infeasible), step from the nearest state it can hold instead.
    pub nearest: bool,
    /// Ipopt iterations per step (absent: to convergence); a bound makes
    /// each step a real-time iterate from the warm start.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_iter: Option<u32>,
    /// How each step is solved: "full" (Ipopt to convergence) or "rti"
    /// (one real-time iteration, docs/MODEL.md X-RTI).
    pub scheme: crate::model::rti::Scheme,
    /// Control steps per second (absent: one per knot, 1/dt).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    /// Solve a step at most once per this many knots (0: every control
    /// step); a loop faster than the knots commands the newest answer,
    /// interpolated, in between.
    pub every_knots: f64,
    /// Whether the loop waits for each step.
    pub mode: MpcMode,
    /// The asynchronous loop's solve latency assumed before one is measured (ms).
    pub assumed_latency_ms: f64,
}

/// Where the MPC runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MpcMode {
    /// The loop waits for each step (the measured default).
    Blocking,
    /// In its own thread with delay compensation; the loop never waits
    /// (experimental; refuses integral action).
    Asynchronous,
    /// Asynchronous on a real-time robot, blocking on a lockstep one.
    Auto,
}

/// What the loop sends the gripper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandConfig {
    /// Both loops command the state this many knots ahead (the plan's or
    /// the MPC's): a lead for the tool's lag behind the stiffness-controlled
    /// gripper. MODEL.md commands x_1, i.e. 1.
    pub lead_knots: usize,
    /// Command the lead knot's force with its state, not the present
    /// knot's (MODEL.md: f_0 with x_1).
    pub lead_force: bool,
    /// Integral action's gain L in [0, 1] (the blocking loop only): each
    /// step adds L times B's shortfall (where the last answer put B now,
    /// less where x̂ has it) to an offset the gripper is sent by; 0: none.
    pub integral: f64,
    /// While the mass estimate is not yet confident (`estimator.mass`),
    /// the commanded force may grow by this many N a second until the
    /// object turns, and not at all after, until it is (0: unlimited).
    pub force_rate: f64,
}

/// The tactile estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSection {
    /// Samples in the sliding history (one per control step).
    pub history: usize,
    /// Estimate the object's mass from the wrench the robot reports, step
    /// the MPC with it once confident, and send no more force than probing
    /// allows before (`command.force_rate`; docs/MODEL.md, X5).
    pub mass: bool,
}

/// When the loop stops trusting an answer or the robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// On a real-time robot, the longest an MPC step may take (ms): a later
    /// answer is dropped as a miss. A lockstep robot waits, with no limit.
    pub step_budget_ms: f64,
    /// An MPC answer older than this many knots is not applied.
    pub max_age_knots: usize,
    /// Misses in a row after which the asynchronous loop holds a safe command.
    pub max_misses: usize,
    /// The most the robot's clock may differ from the monotonic clock over
    /// one control step (s; inf: unchecked).
    pub clock_max_jump_s: f64,
    /// The longest the robot's clock may stand still while ours runs (s;
    /// inf: unchecked).
    pub clock_max_stall_s: f64,
    /// The longest a call to the robot (a read, a command, a step of its
    /// clock) may take before the robot counts as lost (ms).
    pub robot_timeout_ms: f64,
    /// The longest an MPC step's call to the planner may take, whatever
    /// the robot (ms; a real-time robot's step budget is the tighter).
    pub planner_timeout_ms: f64,
    /// The longest the plan's call may take, before the robot moves (ms).
    pub plan_timeout_ms: f64,
    /// How long the planner may be unreachable at every call (no answer in
    /// time, no connection; not a refused request or a failed solve),
    /// counted from the first such call's end, before the loop stops (ms;
    /// on the robot's clock or ours, whichever ran longer).
    pub planner_lost_ms: f64,
}

/// A named configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Preset {
    /// The product's controller: the best measured (`docs/CONTROLLER.md`).
    #[default]
    Default,
    /// The paper's eq. (mpc_opt) exactly: W_S = 0, x̂ as it is, the present
    /// knot's force, no integral action.
    Paper,
}

impl Preset {
    pub const ALL: [Preset; 2] = [Preset::Default, Preset::Paper];

    /// As `--preset` spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Default => "default",
            Self::Paper => "paper",
        }
    }

    /// The preset named `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The preset `c` is, if any.
    pub fn of(c: &ControllerConfig) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.config() == *c)
    }

    pub fn config(self) -> ControllerConfig {
        match self {
            Self::Default => ControllerConfig::default(),
            Self::Paper => ControllerConfig::paper(),
        }
    }
}

impl Default for MpcConfig {
    fn default() -> Self {
        Self {
            grasp_weight: 0.01,
            nearest: true,
            max_iter: None,
            scheme: crate::model::rti::Scheme::Full,
            rate_hz: None,
            every_knots: 1.0,
            mode: MpcMode::Blocking,
            assumed_latency_ms: 50.0,
        }
    }
}

impl Default for CommandConfig {
    fn default() -> Self {
        Self {
            lead_knots: 4,
            lead_force: true,
            integral: 0.25,
            force_rate: 1.0,
        }
    }
}

impl Default for EstimatorSection {
    fn default() -> Self {
        Self {
            history: 200,
            mass: true,
        }
    }
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            step_budget_ms: 500.0,
            max_age_knots: 5,
            max_misses: 3,
            clock_max_jump_s: 0.25,
            clock_max_stall_s: 0.5,
            robot_timeout_ms: 800.0,
            planner_timeout_ms: 750.0,
            plan_timeout_ms: 10_000.0,
            planner_lost_ms: 500.0,
        }
    }
}

/// A configuration that cannot be used: the field, its value, why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error(transparent)]
    Range(#[from] OutOfRange),
    #[error("{0}")]
    File(String),
}

impl ControllerConfig {
    /// The paper's controller (eq. mpc_opt, MODEL.md's SolveMpcStep with
    /// W_S = 0), the rest as the default's.
    pub fn paper() -> Self {
        let d = Self::default();
        Self {
            mpc: MpcConfig {
                grasp_weight: 0.0,
                nearest: false,
                ..d.mpc
            },
            command: CommandConfig {
                lead_force: false,
                integral: 0.0,
                force_rate: 0.0,
                ..d.command
            },
            estimator: EstimatorSection {
                mass: false,
                ..d.estimator
            },
            ..d
        }
    }

    /// Every value within its range (the error names the field as the
    /// TOML file spells it), and the sections consistent.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use ranges::*;
        let (m, c, e, s) = (&self.mpc, &self.command, &self.estimator, &self.safety);
        GRASP_WEIGHT.check("mpc.grasp_weight", m.grasp_weight)?;
        if let Some(k) = m.max_iter {
            MAX_ITER.check("mpc.max_iter", k as f64)?;
        }
        if let Some(r) = m.rate_hz {
            RATE_HZ.check("mpc.rate_hz", r)?;
        }
        EVERY_KNOTS.check("mpc.every_knots", m.every_knots)?;
        LATENCY_MS.check("mpc.assumed_latency_ms", m.assumed_latency_ms)?;
        LEAD_KNOTS.check("command.lead_knots", c.lead_knots as f64)?;
        INTEGRAL.check("command.integral", c.integral)?;
        FORCE_RATE.check("command.force_rate", c.force_rate)?;
        HISTORY.check("estimator.history", e.history as f64)?;
        BUDGET_MS.check("safety.step_budget_ms", s.step_budget_ms)?;
        MAX_AGE_KNOTS.check("safety.max_age_knots", s.max_age_knots as f64)?;
        MAX_MISSES.check("safety.max_misses", s.max_misses as f64)?;
        TIMEOUT_MS.check("safety.robot_timeout_ms", s.robot_timeout_ms)?;
        TIMEOUT_MS.check("safety.planner_timeout_ms", s.planner_timeout_ms)?;
        PLAN_TIMEOUT_MS.check("safety.plan_timeout_ms", s.plan_timeout_ms)?;
        LOST_MS.check("safety.planner_lost_ms", s.planner_lost_ms)?;
        // inf turns a clock check off (a plant that only claims real time).
        clock_limit("safety.clock_max_jump_s", s.clock_max_jump_s)?;
        clock_limit("safety.clock_max_stall_s", s.clock_max_stall_s)?;
        if m.mode == MpcMode::Asynchronous && c.integral > 0.0 {
            return Err(ConfigError::File(
                "command.integral > 0 needs mpc.mode = \"blocking\" (--mpc-async off): the asynchronous loop refuses integral action".into(),
            ));
        }
        Ok(())
    }

    /// Reads a TOML file of this form (missing keys keep the default's),
    /// validated.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let c: Self = toml::from_str(text).map_err(|e| ConfigError::File(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// As `--config` reads it.
    pub fn to_toml(&self) -> String {
        // Plain numbers, bools, enums and tables: serialising cannot fail.
        toml::to_string(self).unwrap_or_default()
    }

    /// Whether the MPC runs off the loop on a robot that is (or not) real-time.
    pub fn asynchronous(&self, real_time: bool) -> bool {
        match self.mpc.mode {
            MpcMode::Blocking => false,
            MpcMode::Asynchronous => true,
            MpcMode::Auto => real_time,
        }
    }

    pub fn step_budget(&self) -> Duration {
        Duration::from_secs_f64(self.safety.step_budget_ms / 1e3)
    }

    /// `safety.*_ms` as a duration.
    pub fn ms(ms: f64) -> Duration {
        Duration::from_secs_f64(ms / 1e3)
    }

    pub fn clock_limits(&self) -> super::clock::ClockLimits {
        super::clock::ClockLimits {
            max_jump: self.safety.clock_max_jump_s,
            max_stall: self.safety.clock_max_stall_s,
        }
    }
}

/// `field = v` at least `lo` (infinity allowed).
/// A clock limit: within [`ranges::CLOCK_S`], or inf (off).
fn clock_limit(field: &str, v: f64) -> Result<(), OutOfRange> {
    if v == f64::INFINITY {
        return Ok(());
    }
    ranges::CLOCK_S.check(field, v).map(|_| ())
}

/// The settings' ranges: what [`ControllerConfig::validate`] checks and
/// the command line's flags parse with (one table for both).
pub mod ranges {
    use crate::model::limits::Limit;

    const fn setting(fields: &'static str, lo: f64, hi: f64, unit: &'static str) -> Limit {
        Limit::new("controller setting", fields, lo, hi, unit)
    }

    pub const MAX_ITER: Limit = setting("mpc.max_iter", 1.0, 10_000.0, "");
    pub const RATE_HZ: Limit = setting("mpc.rate_hz", 0.5, 1000.0, "Hz");
    pub const EVERY_KNOTS: Limit = setting("mpc.every_knots", 0.0, 100.0, "knots");
    pub const LATENCY_MS: Limit = setting("mpc.assumed_latency_ms", 0.0, 10_000.0, "ms");
    pub const LEAD_KNOTS: Limit = setting("command.lead_knots", 1.0, 40.0, "knots");
    pub const INTEGRAL: Limit = setting("command.integral", 0.0, 1.0, "");
    pub const FORCE_RATE: Limit = setting("command.force_rate", 0.0, 100.0, "N/s");
    pub const HISTORY: Limit = setting("estimator.history", 2.0, 100_000.0, "samples");
    pub const BUDGET_MS: Limit = setting("safety.step_budget_ms", 1.0, 60_000.0, "ms");
    pub const MAX_AGE_KNOTS: Limit = setting("safety.max_age_knots", 0.0, 1000.0, "knots");
    pub const MAX_MISSES: Limit = setting("safety.max_misses", 1.0, 1000.0, "");
    pub const TIMEOUT_MS: Limit = setting(
        "safety.robot_timeout_ms, safety.planner_timeout_ms",
        10.0,
        60_000.0,
        "ms",
    );
    pub const PLAN_TIMEOUT_MS: Limit = setting("safety.plan_timeout_ms", 100.0, 600_000.0, "ms");
    pub const LOST_MS: Limit = setting("safety.planner_lost_ms", 0.0, 60_000.0, "ms");
    /// The clocks' limits (s; inf turns a check off).
    pub const CLOCK_S: Limit = setting(
        "safety.clock_max_jump_s, safety.clock_max_stall_s",
        0.001,
        f64::MAX,
        "s",
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_preset_is_eq_mpc_opt() {
        let p = ControllerConfig::paper();
        assert_eq!(p.mpc.grasp_weight, 0.0);
        assert!(!p.mpc.nearest && !p.command.lead_force);
        assert_eq!(p.command.integral, 0.0);
        // Nor does it estimate the mass or limit the force's rise.
        assert!(!p.estimator.mass && p.command.force_rate == 0.0);
        // Only those departures differ from the default.
        let d = ControllerConfig::default();
        assert_eq!(p.safety, d.safety);
        assert_eq!(p.estimator.history, d.estimator.history);
        assert_eq!(p.command.lead_knots, d.command.lead_knots);
    }

    #[test]
    fn toml_round_trips_and_partial_files_keep_the_defaults() {
        for c in [ControllerConfig::default(), ControllerConfig::paper()] {
            assert_eq!(ControllerConfig::from_toml(&c.to_toml()), Ok(c));
        }
        let c = ControllerConfig::from_toml("[command]\nintegral = 0.5\n").unwrap();
        assert_eq!(c.command.integral, 0.5);
        assert_eq!(c.mpc, MpcConfig::default());
        let c = ControllerConfig::from_toml("[mpc]\nmax_iter = 8\nrate_hz = 20.0\n").unwrap();
        assert_eq!((c.mpc.max_iter, c.mpc.rate_hz), (Some(8), Some(20.0)));
    }

    #[test]
    fn errors_name_the_field() {
        for (text, field) in [
            ("[mpc]\ngrasp_weight = -1.0", "mpc.grasp_weight"),
            ("[command]\nintegral = 1.5", "command.integral"),
            ("[command]\nlead_knots = 0", "command.lead_knots"),
            ("[estimator]\nhistory = 1", "estimator.history"),
            ("[safety]\nmax_misses = 0", "safety.max_misses"),
            ("[mpc]\nrate_hz = 1e9", "mpc.rate_hz"),
            ("[mpc]\ngrasp_wieght = 1.0", "grasp_wieght"),
            ("[mpc]\nmode = \"asynchronous\"", "command.integral"),
        ] {
            let e = ControllerConfig::from_toml(text).unwrap_err().to_string();
            assert!(e.contains(field), "{text}: {e}");
        }
    }
}
