//! `bench solver`: R1, M1, M2 and R1 at other horizons, with MUMPS and
//! with our LDLᵀ, beside the CasADi peers (`bench/peers/`), in one run:
//! each group of cases by our default linear solver, then by each peer (one
//! process that builds its solvers once), then by the other linear solver.
//! Build with `--release`; timings belong here, not in tests.
use crate::model::mpc::run_cases;
use crate::model::plan::plan;
use crate::model::{Outcome, Report, Scenario, SolveOptions};
use crate::progress::Progress;
use crate::stats::median;
use ipopt_ffi::{LinearSolver, OptionValue};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// What `bench solver` measures.
#[derive(Debug, Clone)]
pub struct SolverBench {
    /// Repetitions of each case (medians are reported).
    pub runs: usize,
    /// M2's receding-horizon steps.
    pub steps: usize,
    /// Horizons N at which R1 is also planned.
    pub horizons: Vec<usize>,
    /// Whether to run the CasADi peers.
    pub peers: bool,
}

/// One case of one solver: medians over its solves.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    solves: usize,
    median_ms: f64,
    median_iterations: f64,
    /// Share of solve time in our callbacks (f, ∇f, g, J, H); peers: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    callback_share: Option<f64>,
    all_solved: bool,
    /// The objective of each solve of the first run, in order.
    objectives: Vec<f64>,
}

/// One solve as a timing counts it: milliseconds, iterations, solved,
/// objective.
type Solve = (f64, f64, bool, f64);

impl Timing {
    /// Medians over `solves`, the objectives of the first run's
    /// `first_run` of them.
    fn of_solves(solves: &[Solve], first_run: usize, callback_share: Option<f64>) -> Self {
        let col = |f: fn(&Solve) -> f64| solves.iter().map(f).collect::<Vec<_>>();
        Self {
            solves: solves.len(),
            median_ms: median(&col(|s| s.0)),
            median_iterations: median(&col(|s| s.1)),
            callback_share,
            all_solved: solves.iter().all(|s| s.2),
            objectives: solves.iter().take(first_run).map(|s| s.3).collect(),
        }
    }

    fn of(reports: &[Report], first_run: usize) -> Self {
        // What a caller waits (NLP built + solved), as the peers are timed.
        let solves: Vec<Solve> = reports
            .iter()
            .map(|r| {
                let ok = r.outcome == Outcome::Solved;
                (r.wall_ms, f64::from(r.iterations), ok, r.objective)
            })
            .collect();
        let total: f64 = reports.iter().map(|r| r.solve_ms).sum();
        let cb: f64 = reports.iter().map(|r| r.callback_ms).sum();
        Self::of_solves(&solves, first_run, Some(cb / total))
    }
}

/// Objectives agree when every pair is within 1e-5 relative (else the time
/// comparison is void: the solvers did not solve the same problem).
const AGREEMENT: f64 = 1e-5;

fn max_rel_diff(a: &[f64], b: &[f64]) -> Option<f64> {
    (a.len() == b.len() && !a.is_empty()).then(|| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs() / x.abs().max(1e-12))
            .fold(0.0, f64::max)
    })
}

#[derive(Debug, Serialize)]
pub struct Comparison {
    peer: String,
    /// Our (default linear solver) median over the peer's.
    ratio: Option<f64>,
    objective_rel_diff: Option<f64>,
    valid: bool,
}

#[derive(Debug, Serialize)]
pub struct Case {
    name: String,
    ours: BTreeMap<String, Timing>,
    peers: BTreeMap<String, Timing>,
    comparisons: Vec<Comparison>,
}

#[derive(Debug, Serialize)]
pub struct Output {
    linear_solver: String,
    cases: Vec<Case>,
    /// time(R1, N = 640) / time(R1, N = 160) with our linear solver.
    scaling_640_over_160: Option<f64>,
    /// M2 with `scheme = rti` (the default linear solver's runs).
    m2_rti: Option<RtiRow>,
    peers_skipped: Vec<String>,
    targets: Vec<Target>,
}

#[derive(Debug, Serialize)]
pub struct Target {
    what: &'static str,
    limit: f64,
    value: Option<f64>,
    met: Option<bool>,
}

/// M2 with one real-time iteration per step (`scheme = rti`), beside the
/// converged M2 of the same runs.
#[derive(Debug, Clone, Serialize)]
pub struct RtiRow {
    steps: usize,
    /// Whole step (what the caller waits), median.
    median_ms: f64,
    median_preparation_ms: f64,
    /// From x̂ to the step, median.
    median_feedback_ms: f64,
    median_qp_iterations: f64,
    /// Steps that fell back to the full solve.
    fallbacks: usize,
    /// The largest |θ_O| difference of a step's prediction from the
    /// converged step's (degrees).
    max_theta_o_dev_deg: f64,
}

impl RtiRow {
    fn of(rti: &[Report], converged: &[Report]) -> Self {
        let stats: Vec<_> = rti.iter().filter_map(|r| r.rti.as_ref()).collect();
        let med = |f: &dyn Fn(&crate::model::rti::RtiStats) -> f64| {
            median(&stats.iter().map(|s| f(s)).collect::<Vec<_>>())
        };
        let dev = rti
            .iter()
            .zip(converged)
            .flat_map(|(a, b)| {
                let (a, b) = (&a.trajectory.theta_o, &b.trajectory.theta_o);
                a.iter().zip(b).map(|(x, y)| (x - y).abs())
            })
            .fold(0.0, f64::max);
        Self {
            steps: rti.len(),
            median_ms: median(&rti.iter().map(|r| r.wall_ms).collect::<Vec<_>>()),
            median_preparation_ms: med(&|s| s.preparation_ms),
            median_feedback_ms: med(&|s| s.feedback_ms),
            median_qp_iterations: med(&|s| s.qp_iterations as f64),
            fallbacks: stats.iter().filter(|s| s.fallback.is_some()).count(),
            max_theta_o_dev_deg: dev.to_degrees(),
        }
    }
}

/// A case's name and its reports.
type NamedCase = (String, Vec<Report>);

/// A group of cases that ours and the peers run back to back: R1 with M1
/// and M2 from its plan, or R1 at one more horizon.
#[derive(Debug, Clone, Copy)]
enum Group {
    Mpc,
    Horizon(usize),
}

impl Group {
    fn all(a: &SolverBench) -> Vec<Self> {
        std::iter::once(Self::Mpc)
            .chain(a.horizons.iter().map(|&n| Self::Horizon(n)))
            .collect()
    }
    /// The peer's name of the group.
    fn request(self) -> String {
        match self {
            Self::Mpc => "mpc".into(),
            Self::Horizon(n) => n.to_string(),
        }
    }
}

/// One group with one linear solver: each case's reports in order (R1,
/// M1, M2's steps; or R1 at N), and for `Mpc` M2's steps in RTI from the
/// same plan.
fn our_group(
    sc: &Scenario,
    a: &SolverBench,
    opts: &SolveOptions,
    g: Group,
) -> anyhow::Result<(Vec<NamedCase>, Vec<Report>)> {
    let n = match g {
        Group::Horizon(n) => {
            let sc_n = sc.clone().with_horizon(n)?;
            let r1 = vec![plan(&sc_n, opts)?.report];
            return Ok((vec![(format!("R1 N={n}"), r1)], Vec::new()));
        }
        Group::Mpc => sc.horizon,
    };
    let ls = opts.linear_solver;
    let rti_opts = SolveOptions {
        scheme: crate::model::rti::Scheme::Rti,
        ..opts.clone()
    };
    let p = plan(sc, opts)?.report;
    anyhow::ensure!(
        p.outcome == Outcome::Solved,
        "R1 (N = {n}) not solved with {ls}: {}",
        p.ipopt_status
    );
    let m1_m2 = |o: &SolveOptions| {
        run_cases(
            sc,
            &p.trajectory,
            &p.x,
            crate::model::mpc::M1_KNOT,
            crate::model::mpc::M1_SLIP_DEG.to_radians(),
            a.steps,
            o,
        )
    };
    let (cases, rti) = (m1_m2(opts)?, m1_m2(&rti_opts)?);
    let out = vec![
        ("R1".to_owned(), vec![p]),
        ("M1".to_owned(), vec![cases.m1]),
        ("M2".to_owned(), cases.m2),
    ];
    Ok((out, rti.m2))
}

/// How many of a case's solves one round makes (M2: one a step).
fn first_round(case: &str, steps: usize) -> usize {
    if case == "M2" {
        steps
    } else {
        1
    }
}

/// One solve as a peer reports it.
#[derive(Debug, serde::Deserialize)]
struct PeerSolve {
    ms: f64,
    iterations: f64,
    objective: f64,
    ok: bool,
}

#[derive(Debug, serde::Deserialize)]
struct PeerRound {
    cases: BTreeMap<String, Vec<PeerSolve>>,
}

/// `bench/peers/casadi_peers.py` of this source tree, or of the working
/// directory.
fn peer_script() -> Option<PathBuf> {
    let rel = "bench/peers/casadi_peers.py";
    [
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(rel),
        PathBuf::from(rel),
    ]
    .into_iter()
    .find(|p| p.exists())
}

/// A peer script in `--serve` mode: its solvers built once, one group of
/// cases per request, so that it runs each group right after ours.
struct Peer {
    label: String,
    child: std::process::Child,
    stdin: std::process::ChildStdin,
    stdout: std::io::BufReader<std::process::ChildStdout>,
    rounds: Vec<PeerRound>,
}

impl Peer {
    fn start(solver: &str, a: &SolverBench) -> Result<Self, String> {
        use std::process::Stdio;
        let script = peer_script().ok_or("bench/peers/casadi_peers.py not found")?;
        let horizons: Vec<String> = a.horizons.iter().map(|n| n.to_string()).collect();
        let mut child = std::process::Command::new("python3")
            .arg(&script)
            .args(["--solver", solver, "--serve"])
            .args(["--steps", &a.steps.to_string()])
            .args(["--horizons", &horizons.join(",")])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("python3: {e}"))?;
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            return Err("the peer's pipes".into());
        };
        let mut peer = Self {
            label: format!("casadi+{solver}"),
            child,
            stdin,
            stdout: std::io::BufReader::new(stdout),
            rounds: Vec::new(),
        };
        match peer.line()?.trim() {
            "ready" => Ok(peer),
            other => Err(format!("{} said {other:?}, not ready", script.display())),
        }
    }

    /// The peer's next line; at its end, the last line of its stderr.
    fn line(&mut self) -> Result<String, String> {
        use std::io::{BufRead, Read};
        let mut l = String::new();
        match self.stdout.read_line(&mut l) {
            Ok(n) if n > 0 => Ok(l),
            _ => {
                let mut err = String::new();
                if let Some(mut e) = self.child.stderr.take() {
                    let _ = e.read_to_string(&mut err);
                }
                let last = err.lines().last().unwrap_or("").trim().to_owned();
                Err(format!("the peer ended ({last}; `pip install casadi`?)"))
            }
        }
    }

    /// Runs one group and keeps its solves.
    fn run(&mut self, g: Group) -> Result<(), String> {
        use std::io::Write;
        writeln!(self.stdin, "{}", g.request()).map_err(|e| format!("the peer's stdin: {e}"))?;
        let l = self.line()?;
        let r = serde_json::from_str(&l).map_err(|e| format!("peer output ({}): {e}", l.trim()))?;
        self.rounds.push(r);
        Ok(())
    }

    /// Each case's timing over the rounds so far.
    fn timings(&self, steps: usize) -> BTreeMap<String, Timing> {
        let mut all: BTreeMap<&str, Vec<&PeerSolve>> = BTreeMap::new();
        for r in &self.rounds {
            for (name, solves) in &r.cases {
                all.entry(name).or_default().extend(solves);
            }
        }
        all.into_iter()
            .map(|(name, s)| {
                let solves: Vec<Solve> = s
                    .iter()
                    .map(|p| (p.ms, p.iterations, p.ok, p.objective))
                    .collect();
                let t = Timing::of_solves(&solves, first_round(name, steps), None);
                (name.to_owned(), t)
            })
            .collect()
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        // Its stdin closes with it: the script ends at end of input.
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs group `g` on each peer; a peer that fails is dropped and named.
fn run_peers(peers: &mut Vec<Peer>, g: Group, skipped: &mut Vec<String>, progress: &mut Progress) {
    let mut i = 0;
    while i < peers.len() {
        let label = peers[i].label.clone();
        match peers[i].run(g) {
            Ok(()) => i += 1,
            Err(e) => {
                skipped.push(format!("{label}: {e}"));
                peers.remove(i);
            }
        }
        progress.step(&format!("{} with {label}", g.request()));
    }
}

/// `bench solver`'s cases (R1, M1, M2, R1 at other horizons) with every
/// linear solver, beside the peers when asked.
pub fn measure(sc: &Scenario, a: &SolverBench, base: &SolveOptions) -> anyhow::Result<Output> {
    let mut skipped = Vec::new();
    let mut peers: Vec<Peer> = Vec::new();
    if a.peers {
        for p in ["ipopt", "fatrop"] {
            match Peer::start(p, a) {
                Ok(peer) => peers.push(peer),
                Err(e) => skipped.push(format!("casadi+{p}: {e}")),
            }
        }
    }
    // The default linear solver first, beside the peers; the others after.
    let mut lss = LinearSolver::available();
    lss.sort_by_key(|&ls| ls != base.linear_solver);
    let groups = Group::all(a);
    let mut progress = Progress::new(a.runs * groups.len() * (lss.len() + peers.len()));
    let mut reports: BTreeMap<&str, Vec<NamedCase>> = BTreeMap::new();
    let mut m2_rti = Vec::new();
    // Each group by ours, then by each peer, then by our other linear
    // solvers: the default's time and the peers' are seconds apart, so
    // that a slow spell of this machine falls on both sides of a ratio.
    for _ in 0..a.runs {
        for &g in &groups {
            for (k, &ls) in lss.iter().enumerate() {
                let opts = SolveOptions {
                    linear_solver: ls,
                    ..base.clone()
                };
                let (cases, rti) = our_group(sc, a, &opts, g)?;
                if ls == base.linear_solver {
                    m2_rti.extend(rti);
                }
                let acc = reports.entry(ls.name()).or_default();
                for (name, more) in cases {
                    match acc.iter_mut().find(|(n, _)| *n == name) {
                        Some((_, all)) => all.extend(more),
                        None => acc.push((name, more)),
                    }
                }
                progress.step(&format!("{} with {ls}", g.request()));
                if k == 0 {
                    run_peers(&mut peers, g, &mut skipped, &mut progress);
                }
            }
        }
    }
    let mut order = Vec::new();
    let mut ours_by: BTreeMap<String, BTreeMap<String, Timing>> = BTreeMap::new();
    for (ls, cases) in &reports {
        for (name, reps) in cases {
            if !order.contains(name) {
                order.push(name.clone());
            }
            ours_by.entry(name.clone()).or_default().insert(
                (*ls).to_owned(),
                Timing::of(reps, first_round(name, a.steps)),
            );
        }
    }
    let rti_row = reports
        .get(base.linear_solver.name())
        .and_then(|c| c.iter().find(|(n, _)| n == "M2"))
        .map(|(_, m2)| RtiRow::of(&m2_rti, m2));
    let mut peer_by: BTreeMap<String, BTreeMap<String, Timing>> = BTreeMap::new();
    for p in &peers {
        for (name, t) in p.timings(a.steps) {
            peer_by.entry(name).or_default().insert(p.label.clone(), t);
        }
    }
    let mine = base.linear_solver.name().to_owned();
    let cases: Vec<Case> = order
        .iter()
        .map(|name| {
            let ours = ours_by.remove(name).unwrap_or_default();
            let peers = peer_by.remove(name).unwrap_or_default();
            let comparisons = peers
                .iter()
                .map(|(label, t)| {
                    let me = ours.get(&mine);
                    let diff = me.and_then(|m| max_rel_diff(&m.objectives, &t.objectives));
                    let valid = diff.is_some_and(|d| d <= AGREEMENT)
                        && t.all_solved
                        && me.is_some_and(|m| m.all_solved);
                    Comparison {
                        peer: label.clone(),
                        ratio: me.map(|m| m.median_ms / t.median_ms),
                        objective_rel_diff: diff,
                        valid,
                    }
                })
                .collect();
            Case {
                name: name.clone(),
                ours,
                peers,
                comparisons,
            }
        })
        .collect();
    let ms = |case: &str| {
        cases
            .iter()
            .find(|c| c.name == case)
            .and_then(|c| c.ours.get(&mine))
            .map(|t| t.median_ms)
    };
    let scaling = ms("R1 N=640").zip(ms("R1 N=160")).map(|(a, b)| a / b);
    let ratio = |case: &str, peer: &str| {
        cases
            .iter()
            .find(|c| c.name == case)
            .and_then(|c| c.comparisons.iter().find(|p| p.peer == peer))
            .filter(|p| p.valid)
            .and_then(|p| p.ratio)
    };
    let target = |what, limit: f64, value: Option<f64>| Target {
        what,
        limit,
        value,
        met: value.map(|v| v <= limit),
    };
    let targets = vec![
        target("M2 / casadi+fatrop", 1.0, ratio("M2", "casadi+fatrop")),
        target("M2 / casadi+ipopt", 0.5, ratio("M2", "casadi+ipopt")),
        target("R1 / casadi+fatrop", 0.5, ratio("R1", "casadi+fatrop")),
        target("time(N=640) / time(N=160)", 4.4, scaling),
        target(
            "M2 RTI feedback median (ms)",
            1.0,
            rti_row.as_ref().map(|r| r.median_feedback_ms),
        ),
        target(
            "M2 RTI step median (ms)",
            3.0,
            rti_row.as_ref().map(|r| r.median_ms),
        ),
        target(
            "M2 RTI θ_O from converged (°)",
            0.2,
            rti_row.as_ref().map(|r| r.max_theta_o_dev_deg),
        ),
    ];
    Ok(Output {
        linear_solver: mine,
        cases,
        scaling_640_over_160: scaling,
        m2_rti: rti_row,
        peers_skipped: skipped,
        targets,
    })
}

/// Ipopt's own timing statistics for one R1 plan with each linear solver
/// (printed by Ipopt).
pub fn ipopt_timing(sc: &Scenario, base: &SolveOptions) -> anyhow::Result<()> {
    for ls in LinearSolver::available() {
        let mut o = base.clone();
        o.linear_solver = ls;
        o.print_level = o.print_level.max(3);
        o.extra.push((
            "print_timing_statistics".into(),
            OptionValue::Str("yes".into()),
        ));
        println!("\nIpopt's timing statistics for one R1 plan with {ls}:");
        plan(sc, &o)?;
    }
    Ok(())
}

/// The cases as a table, the comparisons and the targets.
pub fn print_table(out: &Output) {
    let cols = ["ldl", "mumps", "casadi+ipopt", "casadi+fatrop"];
    print!("{:<10}", "case");
    for c in cols {
        print!(" {c:>20}");
    }
    println!(" {:>9}", "callbacks");
    for case in &out.cases {
        print!("{:<10}", case.name);
        for c in cols {
            let t = case.ours.get(c).or_else(|| case.peers.get(c));
            match t {
                Some(t) => print!(
                    " {:>20}",
                    format!(
                        "{:.2} ms {:>4} it{}",
                        t.median_ms,
                        t.median_iterations,
                        if t.all_solved { "" } else { "!" }
                    )
                ),
                None => print!(" {:>20}", "-"),
            }
        }
        let cb = case
            .ours
            .get(&out.linear_solver)
            .and_then(|t| t.callback_share);
        println!(" {:>8.1}%", 100.0 * cb.unwrap_or(f64::NAN));
        for p in &case.comparisons {
            let verdict = match (p.valid, p.objective_rel_diff) {
                (true, Some(d)) => format!("objectives agree ({d:.1e})"),
                (false, Some(d)) => {
                    format!("VOID: objectives differ by {d:.1e} (or a solve failed)")
                }
                _ => "VOID: objectives not comparable".into(),
            };
            println!(
                "{:<10}   {} / {}: {:.2}×, {verdict}",
                "",
                out.linear_solver,
                p.peer,
                p.ratio.unwrap_or(f64::NAN)
            );
        }
    }
    if let Some(r) = &out.m2_rti {
        println!(
            "M2 rti     {:.2} ms a step (preparation {:.2} ms, feedback {:.3} ms, {} QP iterations; medians of {}), {} fallbacks, θ_O within {:.3}° of the converged steps",
            r.median_ms,
            r.median_preparation_ms,
            r.median_feedback_ms,
            r.median_qp_iterations,
            r.steps,
            r.fallbacks,
            r.max_theta_o_dev_deg
        );
    }
    for s in &out.peers_skipped {
        println!("peer skipped: {s}");
    }
    println!("\ntargets ({} ≤ limit):", out.linear_solver);
    for t in &out.targets {
        let v = t.value.map_or("n/a".into(), |v| format!("{v:.2}"));
        let met = match t.met {
            Some(true) => "met",
            Some(false) => "NOT met",
            None => "not measured",
        };
        println!("  {:<28} {v:>6} (limit {:.2}): {met}", t.what, t.limit);
    }
}
