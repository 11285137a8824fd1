//! The solve: options, Ipopt run on the [`crate::trampolines`], results.
use crate::problem::{Multipliers, Problem, StartingPoint};
use crate::status::Status;
use crate::sys::{self, IpBool};
use crate::trampolines::{eval_f, eval_g, eval_grad_f, eval_h, eval_jac_g, intermediate, Ctx};
use crate::{hsllib, ma27};
use std::ffi::CString;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Ipopt 3.11 + sequential MUMPS crashes when two solves overlap in one
/// process: every solve holds this lock from problem creation to free.
static SOLVE_LOCK: Mutex<()> = Mutex::new(());

/// A typed Ipopt option value.
#[derive(Debug, Clone, PartialEq)]
pub enum OptionValue {
    Str(String),
    Int(i32),
    Num(f64),
}

impl std::fmt::Display for OptionValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Str(s) => write!(f, "{s}"),
            Self::Int(i) => write!(f, "{i}"),
            Self::Num(x) => write!(f, "{x}"),
        }
    }
}

/// Which sparse symmetric indefinite solver factors Ipopt's KKT systems.
///
/// The default is `Ldl` where this Ipopt can take it (3.11's LSL_setMA27,
/// or the `tactool-hsl` library for 3.14's `hsllib`), else `Mumps`: `Ldl`
/// matches MUMPS in status, objective and iterations on the project's
/// problems and is several times faster (`bench/RESULTS.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinearSolver {
    /// Debian's sequential MUMPS (`linear_solver mumps`).
    Mumps,
    /// Our LDLᵀ (crate `kkt`) behind MA27's interface (`linear_solver ma27`).
    Ldl,
}

impl Default for LinearSolver {
    fn default() -> Self {
        if Self::Ldl.is_available() {
            Self::Ldl
        } else {
            Self::Mumps
        }
    }
}

impl LinearSolver {
    pub const ALL: [Self; 2] = [Self::Mumps, Self::Ldl];

    /// Whether this build can use it: `Ldl` reaches Ipopt through
    /// `LSL_setMA27` (HSLLoader.h, Ipopt 3.11); without it (Ipopt 3.14) it
    /// is the `tactool-hsl` library, loaded by Ipopt's `hsllib` option, when
    /// this process finds one (`$TACTOOL_HSLLIB`, else the places next to
    /// the executable that `ipopt-ffi/src/hsllib.rs` lists).
    pub fn is_available(self) -> bool {
        self != Self::Ldl || ma27::AVAILABLE || hsllib::path().is_some()
    }

    /// Why this build cannot use it (`None` when it can): what the refusal
    /// of a solve with it says.
    pub fn unavailable(self) -> Option<&'static str> {
        (!self.is_available()).then(hsllib::missing)
    }

    /// Whether a failure inside our LDLᵀ comes back as
    /// [`StopReason::LinearSolver`]: through `LSL_setMA27` it runs in this
    /// process's registry; loaded by Ipopt through `hsllib` it is another
    /// copy, which reports through its hooks (a library without them says
    /// why on stderr; Ipopt still ends with an error). Opens the library.
    pub fn reports_own_failures(self) -> bool {
        self == Self::Ldl
            && (ma27::AVAILABLE || self.hsllib().is_some_and(|(_, hooks)| hooks.is_some()))
    }

    /// The library Ipopt loads for this solver (`hsllib`), pinned, and its
    /// hooks: only for `Ldl` without `LSL_setMA27`, and only when found.
    fn hsllib(self) -> Option<(&'static Path, Option<&'static hsllib::Hooks>)> {
        (self == Self::Ldl && !ma27::AVAILABLE)
            .then(hsllib::pinned)
            .flatten()
    }

    /// The solvers of [`Self::ALL`] this build can use.
    pub fn available() -> Vec<Self> {
        Self::ALL.into_iter().filter(|s| s.is_available()).collect()
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Mumps => "mumps",
            Self::Ldl => "ldl",
        }
    }
}

impl std::fmt::Display for LinearSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for LinearSolver {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|l| l.name() == s)
            .ok_or_else(|| format!("{s:?}: expected mumps or ldl"))
    }
}

/// Why a solve was stopped before Ipopt finished on its own.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StopReason {
    /// The deadline given with [`Solver::deadline`] passed.
    Deadline,
    /// The flag given with [`Solver::cancel_flag`] was set.
    Cancelled,
    /// The iteration callback returned `false`.
    Callback,
    /// A callback panicked; the message is kept.
    Panic(String),
    /// Our linear solver failed (an error or a panic inside it); Ipopt then
    /// ends with an error status. The message says what failed.
    LinearSolver(String),
}

/// What Ipopt reports once per iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iteration {
    /// 0 regular, 1 restoration phase.
    pub alg_mod: i32,
    pub iter: i32,
    pub objective: f64,
    pub inf_pr: f64,
    pub inf_du: f64,
    pub mu: f64,
}

/// Errors that prevent a solve from starting.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error("Ipopt rejected option {name} = {value}: {message}")]
    InvalidOption {
        name: String,
        value: String,
        message: String,
    },
    #[error("{what} has length {got}, expected {expected}")]
    Dimension {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("problem too large for Ipopt's 32-bit indices ({0})")]
    TooLarge(&'static str),
    #[error("structure entry ({row}, {col}) of the {what} is out of range")]
    Structure {
        what: &'static str,
        row: usize,
        col: usize,
    },
    #[error("Ipopt could not create the problem (CreateIpoptProblem returned NULL)")]
    Create,
    #[error("option name or value contains a NUL byte: {0}")]
    Nul(String),
    #[error("linear solver {0} is not available with this Ipopt: {why}", why = hsllib::missing())]
    LinearSolverUnavailable(LinearSolver),
    /// Each option was accepted alone, but Ipopt refused to solve with them
    /// (status Invalid_Option, e.g. a linear solver it cannot load).
    #[error("Ipopt refused the options: {0}")]
    OptionsRejected(String),
}

/// The outcome of a solve that ran.
#[derive(Debug, Clone)]
pub struct Solution {
    pub status: Status,
    /// Set when the wrapper (deadline, cancel, callback, panic) stopped it.
    pub stop: Option<StopReason>,
    pub x: Vec<f64>,
    pub objective: f64,
    /// Constraint values g(x).
    pub g: Vec<f64>,
    pub multipliers: Multipliers,
    /// Iterations Ipopt reported (last `iter_count` of the iteration callback).
    pub iterations: u32,
    /// Wall time of `IpoptSolve`.
    pub solve_time: Duration,
    /// Part of `solve_time` spent in the problem's callbacks.
    pub callback_time: Duration,
}

pub(crate) type IterFn<'a> = dyn FnMut(&Iteration) -> bool + 'a;

/// Configures and runs solves. Quiet by default (`print_level 0`, `sb yes`):
/// a library must not write to stdout; set `print_level` to see Ipopt's log.
pub struct Solver<'a> {
    options: Vec<(String, OptionValue)>,
    linear_solver: LinearSolver,
    inject_panic: bool,
    on_iteration: Option<Box<IterFn<'a>>>,
    deadline: Option<Instant>,
    cancel: Option<Arc<AtomicBool>>,
}

impl Default for Solver<'_> {
    fn default() -> Self {
        Self::new()
    }
}

impl<'a> Solver<'a> {
    pub fn new() -> Self {
        Self {
            options: vec![
                ("print_level".into(), OptionValue::Int(0)),
                ("sb".into(), OptionValue::Str("yes".into())),
            ],
            linear_solver: LinearSolver::default(),
            inject_panic: false,
            on_iteration: None,
            deadline: None,
            cancel: None,
        }
    }

    /// Sets an option; later settings of the same name win.
    pub fn option(&mut self, name: &str, value: OptionValue) -> &mut Self {
        self.options.retain(|(n, _)| n != name);
        self.options.push((name.to_owned(), value));
        self
    }
    pub fn str_option(&mut self, name: &str, value: &str) -> &mut Self {
        self.option(name, OptionValue::Str(value.to_owned()))
    }
    pub fn int_option(&mut self, name: &str, value: i32) -> &mut Self {
        self.option(name, OptionValue::Int(value))
    }
    pub fn num_option(&mut self, name: &str, value: f64) -> &mut Self {
        self.option(name, OptionValue::Num(value))
    }

    /// Chooses the KKT solver (default: [`LinearSolver::default`]). An explicit
    /// `linear_solver` option overrides it.
    pub fn linear_solver(&mut self, ls: LinearSolver) -> &mut Self {
        self.linear_solver = ls;
        self
    }

    /// Test hook (feature `test-hooks`): the first factorization of our
    /// linear solver in this solve panics, as a bug in it would (the solve
    /// must end cleanly).
    #[cfg(feature = "test-hooks")]
    pub fn inject_linear_solver_panic(&mut self) -> &mut Self {
        self.inject_panic = true;
        self
    }

    /// Called once per iteration; returning `false` stops the solve
    /// (`User_Requested_Stop`, [`StopReason::Callback`]).
    pub fn on_iteration(&mut self, f: impl FnMut(&Iteration) -> bool + 'a) -> &mut Self {
        self.on_iteration = Some(Box::new(f));
        self
    }

    /// Stops the solve at the first iteration after `at`.
    pub fn deadline(&mut self, at: Instant) -> &mut Self {
        self.deadline = Some(at);
        self
    }

    /// Stops the solve at the first iteration after `flag` is set.
    pub fn cancel_flag(&mut self, flag: Arc<AtomicBool>) -> &mut Self {
        self.cancel = Some(flag);
        self
    }

    /// Solves `problem` from `start`. Waits while another thread solves.
    pub fn solve(
        &mut self,
        problem: &dyn Problem,
        start: &StartingPoint,
    ) -> Result<Solution, SolveError> {
        let (n, m) = check_start(problem, start)?;
        let jac = index_pairs(problem.jacobian_structure(), m, n, "Jacobian")?;
        let hess = index_pairs(problem.hessian_structure(), n, n, "Hessian")?;
        let options = self.c_options(start.multipliers.is_some())?;

        let mut ctx = Ctx {
            problem,
            n,
            m,
            jac,
            hess,
            iterations: 0,
            stop: None,
            on_iteration: self.on_iteration.as_deref_mut(),
            deadline: self.deadline,
            cancel: self.cancel.clone(),
            callback_time: Duration::ZERO,
        };
        let mut x = start.x.clone();
        let mut mult = start
            .multipliers
            .clone()
            .unwrap_or_else(|| Multipliers::zeros(n, m));
        let mut g = vec![0.0; m];
        let mut obj = 0.0;

        let _guard = SOLVE_LOCK.lock().unwrap_or_else(|p| p.into_inner());
        let library = begin_linear_solver(self.linear_solver, self.inject_panic, m);
        let _end = EndSolve(library);
        let log = ErrorLog::new();
        // Frees the problem on every path from here.
        let handle = create(problem, ctx.jac.len(), ctx.hess.len())?;
        let raw = handle.0;
        if let Some(path) = &log.path {
            // SAFETY: `raw` is live; `path` is NUL-terminated and outlives
            // the call (Ipopt copies it).
            unsafe { sys::OpenIpoptOutputFile(raw, path.as_ptr() as _, 1) };
        }
        if let Err((name, value)) = add_options(raw, &options) {
            drop(handle); // closes (and so flushes) Ipopt's error file
            return Err(SolveError::InvalidOption {
                name,
                value,
                message: log.read(),
            });
        }
        // SAFETY: `raw` is live; `intermediate` has the prototype Ipopt expects.
        unsafe { sys::SetIntermediateCallback(raw, Some(intermediate)) };
        let t0 = Instant::now();
        let raw_status = ipopt_solve(&handle, &mut x, &mut g, &mut obj, &mut mult, &mut ctx);
        drop(handle);
        let solve_time = t0.elapsed();
        let failure = ma27::end_solve().or_else(|| library.and_then(hsllib::Hooks::end));
        let status = Status::from_raw(raw_status);
        if status == Status::InvalidOption {
            // Ipopt's reason is in its error file (closed with the problem).
            return Err(SolveError::OptionsRejected(log.read()));
        }
        Ok(Solution {
            status,
            // Our LDLᵀ's failure, unless the solve stopped for another reason.
            stop: ctx.stop.or(failure.map(StopReason::LinearSolver)),
            x,
            objective: obj,
            g,
            multipliers: mult,
            iterations: ctx.iterations.max(0) as u32,
            solve_time,
            callback_time: ctx.callback_time,
        })
    }
}

impl Solver<'_> {
    /// The options Ipopt is given, as C strings: the linear solver's, the
    /// caller's after them (they win), and a warm start's initial point
    /// when `warm` (multipliers given) unless the caller chose.
    fn c_options(&self, warm: bool) -> Result<Vec<COption>, SolveError> {
        let mut options = self.linear_solver_options()?;
        options.extend(self.options.iter().cloned());
        if warm && !options.iter().any(|(k, _)| k == "warm_start_init_point") {
            options.push((
                "warm_start_init_point".into(),
                OptionValue::Str("yes".into()),
            ));
        }
        options
            .into_iter()
            .map(|(k, v)| {
                let key = CString::new(k.clone()).map_err(|_| SolveError::Nul(k.clone()))?;
                let sval = match &v {
                    OptionValue::Str(s) => {
                        Some(CString::new(s.clone()).map_err(|_| SolveError::Nul(s.clone()))?)
                    }
                    _ => None,
                };
                Ok((k, key, v, sval))
            })
            .collect()
    }
}

/// The Ipopt problem for `problem`, its bounds copied in and the
/// trampolines as its callbacks (`nnz_jac`, `nnz_hess`: the structures'
/// sizes).
fn create(
    problem: &dyn Problem,
    nnz_jac: usize,
    nnz_hess: usize,
) -> Result<ProblemHandle, SolveError> {
    let (n, m) = (problem.num_variables(), problem.num_constraints());
    let (mut x_l, mut x_u) = (vec![0.0; n], vec![0.0; n]);
    problem.variable_bounds(&mut x_l, &mut x_u);
    let (mut g_l, mut g_u) = (vec![0.0; m], vec![0.0; m]);
    problem.constraint_bounds(&mut g_l, &mut g_u);
    // SAFETY: the bound arrays hold n and m values; Ipopt copies them; the
    // callbacks have the C prototypes it expects.
    let raw = unsafe {
        sys::CreateIpoptProblem(
            n as sys::Index,
            x_l.as_mut_ptr(),
            x_u.as_mut_ptr(),
            m as sys::Index,
            g_l.as_mut_ptr(),
            g_u.as_mut_ptr(),
            nnz_jac as sys::Index,
            nnz_hess as sys::Index,
            0,
            Some(eval_f),
            Some(eval_g),
            Some(eval_grad_f),
            Some(eval_jac_g),
            Some(eval_h),
        )
    };
    if raw.is_null() {
        return Err(SolveError::Create);
    }
    Ok(ProblemHandle(raw))
}

/// Runs Ipopt on the live problem `handle` from `x` and `mult` (sized by
/// [`check_start`]), the callbacks reaching `ctx`; Ipopt's raw status.
fn ipopt_solve(
    handle: &ProblemHandle,
    x: &mut [f64],
    g: &mut [f64],
    obj: &mut f64,
    mult: &mut Multipliers,
    ctx: &mut Ctx,
) -> sys::ApplicationReturnStatus::Type {
    // SAFETY: the problem is live (its handle is borrowed); x and z_L, z_U
    // hold n values, g and λ m (checked against the problem); `ctx`
    // outlives the call and is reached only through the user-data pointer
    // while Ipopt runs (the trampolines' `with_ctx`).
    unsafe {
        sys::IpoptSolve(
            handle.0,
            x.as_mut_ptr(),
            g.as_mut_ptr(),
            obj,
            mult.lambda.as_mut_ptr(),
            mult.z_l.as_mut_ptr(),
            mult.z_u.as_mut_ptr(),
            (ctx as *mut Ctx).cast(),
        )
    }
}

/// Our LDLᵀ's routines registered (when chosen) and its hooks told of this
/// solve's `m` constraints; where Ipopt loads our LDLᵀ from its library
/// itself, that copy's hooks too (returned). Called under the solve lock.
fn begin_linear_solver(
    ls: LinearSolver,
    inject_panic: bool,
    m: usize,
) -> Option<&'static hsllib::Hooks> {
    if ls == LinearSolver::Ldl {
        ma27::register();
    }
    let library = ls.hsllib().and_then(|(_, h)| h);
    ma27::begin_solve(m, inject_panic);
    if let Some(h) = library {
        h.begin(m, inject_panic);
    }
    library
}

/// The problem's sizes (n, m), with the starting point's checked against them.
fn check_start(problem: &dyn Problem, start: &StartingPoint) -> Result<(usize, usize), SolveError> {
    let (n, m) = (problem.num_variables(), problem.num_constraints());
    check_len("x0", n, start.x.len())?;
    if let Some(mu) = &start.multipliers {
        check_len("z_l", n, mu.z_l.len())?;
        check_len("z_u", n, mu.z_u.len())?;
        check_len("lambda", m, mu.lambda.len())?;
    }
    Ok((n, m))
}

/// An option as Ipopt takes it: its name, the name and (for a string) the
/// value as C strings, the value.
type COption = (String, CString, OptionValue, Option<CString>);

/// Gives `raw` the options; the first Ipopt refuses is returned, its name
/// and value (its message is in Ipopt's error file, read by the caller).
fn add_options(raw: sys::IpoptProblem, options: &[COption]) -> Result<(), (String, String)> {
    for (name, key, value, sval) in options {
        // SAFETY: `raw` is live (the caller holds its handle); keys and
        // string values are NUL-terminated and outlive the call (Ipopt
        // copies them).
        let ok = unsafe {
            match (value, sval) {
                (_, Some(s)) => sys::AddIpoptStrOption(raw, key.as_ptr() as _, s.as_ptr() as _),
                (OptionValue::Int(i), None) => {
                    sys::AddIpoptIntOption(raw, key.as_ptr() as _, *i as _)
                }
                (OptionValue::Num(v), None) => sys::AddIpoptNumOption(raw, key.as_ptr() as _, *v),
                (OptionValue::Str(_), None) => sys::Bool::from_rust(false),
            }
        };
        if !ok.to_rust() {
            return Err((name.clone(), value.to_string()));
        }
    }
    Ok(())
}

impl Solver<'_> {
    /// The options that select [`Self::linear_solver`] (the caller's own
    /// options come after them and win).
    fn linear_solver_options(&self) -> Result<Vec<(String, OptionValue)>, SolveError> {
        let s = |k: &str, v: &str| (k.to_owned(), OptionValue::Str(v.to_owned()));
        Ok(match self.linear_solver {
            LinearSolver::Mumps => vec![s("linear_solver", "mumps")],
            LinearSolver::Ldl => {
                let mut o = vec![
                    s("linear_solver", "ma27"),
                    // MC19 (Ipopt's scaling for MA27) comes from HSL: not here.
                    s("linear_system_scaling", "none"),
                ];
                if !ma27::AVAILABLE {
                    // Ipopt 3.14 loads the library itself (`hsllib`).
                    let (lib, _) = LinearSolver::Ldl
                        .hsllib()
                        .ok_or(SolveError::LinearSolverUnavailable(LinearSolver::Ldl))?;
                    o.push(s("hsllib", &lib.to_string_lossy()));
                }
                o
            }
        })
    }
}

/// Frees the linear solver's factors on every path out of a solve (the
/// library's too, when Ipopt loaded ours).
struct EndSolve(Option<&'static hsllib::Hooks>);

impl Drop for EndSolve {
    fn drop(&mut self) {
        ma27::end_solve();
        if let Some(h) = self.0 {
            h.end();
        }
    }
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), SolveError> {
    if expected == got {
        Ok(())
    } else {
        Err(SolveError::Dimension {
            what,
            expected,
            got,
        })
    }
}

fn index_pairs(
    pairs: Vec<(usize, usize)>,
    rows: usize,
    cols: usize,
    what: &'static str,
) -> Result<Vec<(sys::Index, sys::Index)>, SolveError> {
    if rows > i32::MAX as usize || cols > i32::MAX as usize || pairs.len() > i32::MAX as usize {
        return Err(SolveError::TooLarge(what));
    }
    pairs
        .into_iter()
        .map(|(r, c)| {
            if r < rows && c < cols {
                Ok((r as sys::Index, c as sys::Index))
            } else {
                Err(SolveError::Structure {
                    what,
                    row: r,
                    col: c,
                })
            }
        })
        .collect()
}

struct ProblemHandle(sys::IpoptProblem);

impl Drop for ProblemHandle {
    fn drop(&mut self) {
        // SAFETY: created by CreateIpoptProblem and freed exactly once here.
        unsafe { sys::FreeIpoptProblem(self.0) }
    }
}

/// A new directory only this process can write (mode 0700, a name nobody
/// could have planted first): Ipopt opens its error file with truncation, so
/// a predictable path in /tmp would let a symlink clobber another file. Made
/// per solve and removed after it, so that no process leaves one behind (made
/// once per process, one was left in /tmp by every run). `None` when it cannot
/// be made (then no error file).
fn private_dir() -> Option<std::path::PathBuf> {
    use std::hash::{BuildHasher, Hasher};
    use std::os::unix::fs::DirBuilderExt;
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    (0..16u64).find_map(|attempt| {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u64(attempt);
        let dir = std::env::temp_dir().join(format!(
            "ipopt-ffi-{}-{n}-{:016x}",
            std::process::id(),
            h.finish()
        ));
        // `create` fails on an existing path (or symlink): try another.
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(&dir)
            .is_ok()
            .then_some(dir)
    })
}

/// A per-solve file Ipopt writes its errors to, so that a rejected option
/// can be reported with Ipopt's own words; it and its directory are removed
/// when the solve ends.
struct ErrorLog {
    path: Option<CString>,
    /// The file, alone in its [`private_dir`].
    file: Option<std::path::PathBuf>,
}

impl ErrorLog {
    fn new() -> Self {
        let file = private_dir().map(|d| d.join("ipopt.log"));
        let path = file
            .as_ref()
            .and_then(|f| CString::new(f.to_string_lossy().into_owned()).ok());
        Self { path, file }
    }

    fn read(&self) -> String {
        let text = self
            .file
            .as_ref()
            .and_then(|f| std::fs::read_to_string(f).ok())
            .unwrap_or_default();
        let text = text.trim();
        if text.is_empty() {
            "unknown option name or invalid value".into()
        } else {
            text.split_whitespace().collect::<Vec<_>>().join(" ")
        }
    }
}

impl Drop for ErrorLog {
    fn drop(&mut self) {
        if let Some(dir) = self.file.as_ref().and_then(|f| f.parent()) {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

#[cfg(test)]
mod error_log_tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn each_error_file_lives_in_its_own_private_directory_removed_with_it() {
        let (a, b) = (ErrorLog::new(), ErrorLog::new());
        let dir = |l: &ErrorLog| {
            l.file
                .as_ref()
                .and_then(|f| f.parent())
                .map(|d| d.to_owned())
        };
        let (da, db) = (dir(&a).expect("a dir"), dir(&b).expect("a dir"));
        assert_ne!(da, db);
        for d in [&da, &db] {
            let meta = std::fs::symlink_metadata(d).unwrap();
            assert!(meta.is_dir() && !meta.file_type().is_symlink());
            assert_eq!(meta.permissions().mode() & 0o777, 0o700);
        }
        // What Ipopt would write is read back, and gone with the log.
        std::fs::write(da.join("ipopt.log"), "Exception  of type:  OPTION_INVALID").unwrap();
        assert_eq!(a.read(), "Exception of type: OPTION_INVALID");
        drop((a, b));
        assert!(!da.exists() && !db.exists());
    }
}
