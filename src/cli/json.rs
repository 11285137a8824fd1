//! The JSON shapes the CLI prints.
use crate::model::{Report, Trajectory};
use serde::Serialize;

/// One solve as `plan --json` prints it.
#[derive(Debug, Serialize)]
pub struct SolveJson<'a> {
    pub status: &'static str,
    pub ipopt_status: &'static str,
    pub iterations: u32,
    pub objective: f64,
    pub solve_ms: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<&'a str>,
    pub trajectory: &'a Trajectory,
}

impl<'a> SolveJson<'a> {
    pub fn new(r: &'a Report, reason: Option<&'a str>) -> Self {
        Self {
            status: r.outcome.name(),
            ipopt_status: r.ipopt_status.name(),
            iterations: r.iterations,
            objective: r.objective,
            solve_ms: r.solve_ms,
            reason,
            trajectory: &r.trajectory,
        }
    }
}
