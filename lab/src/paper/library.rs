//! The paper's sweep over its object set (Fig. openTO) on the plant
//! (`tactool bench library`): every object × tool × surface of the library
//! planned with R1's task at [`GOAL_DEG`], then run with the open and the
//! closed loop on the rapier2d plant, no disturbance.
use crate::daemon::{
    run_episode, CauseKind, ControllerKind, EpisodeConfig, EpisodeResult, Planner,
};
use crate::model::plan::{hold_margin, holding_tool_angle, plan};
use crate::model::{Scenario, SolveOptions};
use crate::robot::{Disturbances, SimRobot};
use crate::tactile::SlipRegression;
use serde::Serialize;

/// The goal the library is pivoted to (tall objects tip over their pivot
/// before R1's 20°).
pub const GOAL_DEG: f64 = 15.0;

/// One combination's names.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Combo {
    pub object: String,
    pub tool: String,
    pub surface: String,
}

impl Combo {
    pub fn name(&self) -> String {
        format!("{}/{}/{}", self.object, self.tool, self.surface)
    }
}

/// Why a combination failed, in the paper's terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureCase {
    /// No plan: no tool angle holds the object at rest, or the plan is
    /// infeasible (the cones forbid it; the reason says where).
    CannotPlan,
    /// The episode failed at the start: contact B never made, or broken in
    /// its first second.
    AtTheStart,
    /// It failed later: the plant is not the model (the paper's "wrong
    /// parameters": compliance, contact patches, a hand-over on the plant).
    ModelPlant,
    /// Not a physical outcome: the planner or the controller returned an
    /// error (the failure text says which); `bench library` exits 1.
    Error,
}

/// One loop's episode, short.
#[derive(Debug, Clone, Serialize)]
pub struct Run {
    pub success: bool,
    pub failure: Option<String>,
    pub case: Option<FailureCase>,
    pub final_theta_o_deg: f64,
}

impl Run {
    fn of(r: &EpisodeResult) -> Self {
        let case = (!r.summary.success).then(|| {
            let early = r.summary.cause.and_then(|c| c.t).is_some_and(|t| t < 1.0);
            let never = r
                .summary
                .cause
                .is_some_and(|c| c.kind == CauseKind::BNeverMade);
            if early || never {
                FailureCase::AtTheStart
            } else {
                FailureCase::ModelPlant
            }
        });
        Self {
            success: r.summary.success,
            failure: r.summary.failure.clone(),
            case,
            final_theta_o_deg: r.summary.final_theta_o.to_degrees(),
        }
    }

    fn error(e: &anyhow::Error) -> Self {
        Self {
            success: false,
            failure: Some(format!("{e:#}")),
            case: Some(FailureCase::Error),
            final_theta_o_deg: f64::NAN,
        }
    }
}

/// A combination's result: its pivots, its start, the plan, both loops.
#[derive(Debug, Clone, Serialize)]
pub struct ComboResult {
    #[serde(flatten)]
    pub combo: Combo,
    /// The pivot vertices in turn, and the hand-over angles between them.
    pub pivots: Vec<usize>,
    pub hand_overs_deg: Vec<f64>,
    /// θ_T,s = θ_G,s used (R1's 135° when it holds the object at rest).
    pub start_tool_deg: Option<f64>,
    pub planned: bool,
    /// Why there is no plan.
    pub reason: Option<String>,
    /// The planner returned an error (the reason holds it), not a verdict.
    pub error: bool,
    pub open: Option<Run>,
    pub closed: Option<Run>,
    #[serde(skip)]
    pub scenario: Option<Scenario>,
    #[serde(skip)]
    pub episodes: Vec<EpisodeResult>,
}

impl ComboResult {
    /// The planner or a loop returned an error rather than a result.
    pub fn errored(&self) -> bool {
        self.error
            || [&self.open, &self.closed]
                .into_iter()
                .flatten()
                .any(|r| r.case == Some(FailureCase::Error))
    }

    /// The failure case of the combination: the plan's, else the first
    /// failing loop's (open first).
    pub fn case(&self) -> Option<FailureCase> {
        if self.error {
            return Some(FailureCase::Error);
        }
        if !self.planned {
            return Some(FailureCase::CannotPlan);
        }
        [&self.open, &self.closed]
            .into_iter()
            .flatten()
            .find_map(|r| r.case)
    }
}

/// Every combination of the embedded library, filtered by the given names
/// (empty: all), objects first.
pub fn combos(
    objects: &[String],
    tools: &[String],
    surfaces: &[String],
) -> anyhow::Result<Vec<Combo>> {
    let lib = crate::model::scenario::Library::embedded()?;
    let pick = |all: Vec<&String>, want: &[String], kind: &str| -> anyhow::Result<Vec<String>> {
        if want.is_empty() {
            return Ok(all.into_iter().cloned().collect());
        }
        for w in want {
            anyhow::ensure!(
                all.contains(&w),
                "unknown {kind} {w:?} (the library has: {})",
                all.iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        Ok(want.to_vec())
    };
    let os = pick(lib.objects.keys().collect(), objects, "object")?;
    let ts = pick(lib.tools.keys().collect(), tools, "tool")?;
    let ss = pick(lib.surfaces.keys().collect(), surfaces, "surface")?;
    let mut out = Vec::new();
    for o in &os {
        for t in &ts {
            for s in &ss {
                out.push(Combo {
                    object: o.clone(),
                    tool: t.clone(),
                    surface: s.clone(),
                });
            }
        }
    }
    Ok(out)
}

/// The scenario of a combination: R1's task at [`GOAL_DEG`] with its parts,
/// started with R1's tool angle when that holds the object at rest, else
/// with [`holding_tool_angle`]'s; `None` as the angle when none holds it.
pub fn scenario(c: &Combo) -> anyhow::Result<(Scenario, Option<f64>)> {
    let sc = Scenario::r1()?.with_goal_deg(GOAL_DEG)?.with_parts(
        Some(&c.object),
        Some(&c.tool),
        Some(&c.surface),
    )?;
    if hold_margin(&sc, sc.start) > 0.0 {
        let a = sc.start.theta_t;
        return Ok((sc, Some(a)));
    }
    Ok(match holding_tool_angle(&sc) {
        Some(a) => (sc.with_start_tool(a)?, Some(a)),
        None => (sc, None),
    })
}

/// Plans one combination and runs the `loops` on the plant.
pub fn run_combo(
    c: &Combo,
    loops: &[ControllerKind],
    regression: &SlipRegression,
    planner: &mut (dyn Planner + Send),
    opts: &SolveOptions,
    progress: &mut dyn FnMut(&str),
) -> anyhow::Result<ComboResult> {
    let (sc, start) = scenario(c)?;
    let mut out = ComboResult {
        combo: c.clone(),
        pivots: sc.pivots().iter().map(|p| p.vertex).collect(),
        hand_overs_deg: sc.pivots()[1..]
            .iter()
            .map(|p| p.from.to_degrees())
            .collect(),
        start_tool_deg: start.map(f64::to_degrees),
        planned: false,
        reason: None,
        error: false,
        open: None,
        closed: None,
        scenario: None,
        episodes: Vec::new(),
    };
    if start.is_none() {
        out.reason = Some("no tool angle holds the object at rest (the cones at the start)".into());
        progress(&format!("{}: cannot plan", c.name()));
        return Ok(out);
    }
    let p = match plan(&sc, opts) {
        Ok(p) => p,
        Err(e) => {
            (out.error, out.reason) = (true, Some(format!("the planner failed: {e}")));
            progress(&format!("{}: planner error", c.name()));
            return Ok(out);
        }
    };
    out.planned = p.reason.is_none();
    out.reason = p.reason;
    if !out.planned {
        progress(&format!("{}: cannot plan", c.name()));
        return Ok(out);
    }
    for &kind in loops {
        let cfg = EpisodeConfig {
            controller: kind,
            tactile_model: Some(regression.clone()),
            ..EpisodeConfig::default()
        };
        let mut robot = SimRobot::new(&sc, &Disturbances::default(), cfg.seed, 30.0);
        let run = match run_episode(&sc, &cfg, planner, &mut robot) {
            Ok(r) => {
                let run = Run::of(&r);
                out.episodes.push(r);
                run
            }
            Err(e) => Run::error(&e),
        };
        let what = format!(
            "{} {}: {}",
            c.name(),
            kind.name(),
            if run.success { "success" } else { "failed" }
        );
        match kind {
            ControllerKind::Open => out.open = Some(run),
            ControllerKind::Closed => out.closed = Some(run),
        }
        progress(&what);
    }
    out.scenario = Some(sc);
    Ok(out)
}
