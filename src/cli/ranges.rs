//! Numeric flags parsed within a range ([`within`], [`count`]): a value out
//! of range exits 3 naming the flag, before anything runs. Below, the
//! ranges of the command line's own flags and their parsers, and the
//! parsers of flags that more than one command takes (the controller's,
//! the simulated robot's and the server's ranges are their crates':
//! `config::ranges`, `robot::ranges`, `service::ranges`).
use crate::model::limits::Limit;

/// A flag's whole number, within its range (the error names the flag).
pub fn count<T: TryFrom<u64>>(limit: &Limit, flag: &str, v: &str) -> Result<T, String> {
    let n = v
        .parse::<u64>()
        .map_err(|e| format!("{v:?}: {e} (a whole number)"))?;
    limit.check(flag, n as f64).map_err(|e| e.to_string())?;
    T::try_from(n).map_err(|_| format!("{flag} = {n}: too large"))
}

/// A flag's number, within its physical range (the error names the flag).
pub fn within(limit: &Limit, flag: &str, v: &str) -> Result<f64, String> {
    let x = v.parse::<f64>().map_err(|e| format!("{v:?}: {e}"))?;
    limit.check(flag, x).map_err(|e| e.to_string())
}

const fn flag(fields: &'static str, lo: f64, hi: f64, unit: &'static str) -> Limit {
    Limit::new("command-line flag", fields, lo, hi, unit)
}

/// Repetitions of a bench's case, trials, episodes.
pub const RUNS: Limit = flag("--runs", 1.0, 10_000.0, "");
/// M2's receding-horizon steps.
pub const STEPS: Limit = flag("--steps", 1.0, 10_000.0, "");
pub const GHZ_REQUESTS: Limit = flag("--ghz-requests", 1.0, 1_000_000.0, "");
pub const SAMPLES: Limit = flag("--samples", 10.0, 100_000.0, "");
pub const RANGE_DEG: Limit = flag("--range-deg", 0.1, 45.0, "°");
pub const MAX_DEGREE: Limit = flag("--max-degree", 1.0, 8.0, "");
pub const TIMEOUT_S: Limit = flag("--timeout-secs", 0.01, 3600.0, "s");
pub const PRINT_LEVEL: Limit = flag("--print-level", 0.0, 12.0, "");

pub fn runs(v: &str) -> Result<usize, String> {
    count(&RUNS, "--runs", v)
}
pub fn steps(v: &str) -> Result<usize, String> {
    count(&STEPS, "--steps", v)
}
/// The server's worker processes (`serve`, and the server `bench-grpc`
/// starts).
pub fn workers(v: &str) -> Result<usize, String> {
    count(&crate::service::ranges::WORKERS, "--workers", v)
}
pub fn ghz_requests(v: &str) -> Result<usize, String> {
    count(&GHZ_REQUESTS, "--ghz-requests", v)
}
pub fn samples(v: &str) -> Result<usize, String> {
    count(&SAMPLES, "--samples", v)
}
pub fn range_deg(v: &str) -> Result<f64, String> {
    within(&RANGE_DEG, "--range-deg", v)
}
pub fn max_degree(v: &str) -> Result<usize, String> {
    count(&MAX_DEGREE, "--max-degree", v)
}
pub fn timeout_s(v: &str) -> Result<f64, String> {
    within(&TIMEOUT_S, "--timeout-secs", v)
}
pub fn print_level(v: &str) -> Result<i32, String> {
    count(&PRINT_LEVEL, "--print-level", v)
}
/// The grasp's slip at the start (`sim`, `daemon`, `mock-robot`, `bench
/// realtime`, `mpc-step`).
pub fn slip_deg(v: &str) -> Result<f64, String> {
    within(&crate::robot::ranges::SLIP_DEG, "--slip-deg", v)
}
/// A believed object mass, within an object's range.
pub fn mass_kg(v: &str) -> Result<f64, String> {
    within(&crate::model::limits::OBJECT_MASS, "--planner-mass-kg", v)
}
