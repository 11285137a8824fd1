//! Our KKT solver (crate `kkt`) behind MA27's Fortran interface, handed to
//! Ipopt 3.11 with `LSL_setMA27` (`linear_solver ma27` then calls it), and
//! exported by the cdylib `tactool-hsl` for an Ipopt that loads HSL
//! routines from a library (3.14's `hsllib`, 3.11's `libhsl.so`).
//!
//! How Ipopt's MA27 interface (`IpMa27TSolverInterface.cpp`) uses the
//! routines, and what we answer:
//! - `ma27ad` (once per structure): 1-based triplets `IRN`, `ICN`. We
//!   analyse and keep the result in our registry; `IKEEP` (3N integers,
//!   kept by Ipopt until the next analysis) carries its handle. We ask for
//!   the least workspace (`INFO(5)` = NZ reals, `INFO(6)` = 2 integers):
//!   the factor lives on our side.
//! - `ma27bd` (per matrix): the values are `A(1..NZ)`; `IW` (reallocated by
//!   Ipopt after `ma27ad`) gets the handle, `INFO(15)` the number of
//!   negative eigenvalues, `INFO(1)` = 3 with `INFO(2)` = rank when
//!   singular (Ipopt then perturbs the matrix), −1 on any other failure.
//! - `ma27cd` (per right-hand side): solves in place; on failure the
//!   solution is NaN, which Ipopt rejects, and the reason is kept for
//!   [`crate::Solution`].
//!
//! Signs for the quasi-definite regularisation: Ipopt orders its augmented
//! system (x, s, c, d), so the last m rows are the constraint rows (m = the
//! problem's constraints, in the restoration phase too). Inside an
//! `ipopt-ffi` solve [`begin_solve`] passes m (to the library's copy too,
//! through `tactool_hsl_begin_solve_v1`); loaded by a program that does not
//! (3.11's `libhsl.so` loader under another program) m is read off the
//! pattern: the longest run of trailing rows with no entries among
//! themselves (c and d rows couple only to x and s rows). A pattern whose
//! last m rows are coupled gets no regularisation.
//!
//! Handles are ids, not indices: Ipopt frees its arrays without telling us,
//! so the registry keeps the newest few factorizations and a stale id finds
//! nothing (an error, never another matrix's factor).
#![cfg_attr(not(ipopt_lsl), allow(dead_code))]
use kkt::{Analysis, Factor, Settings};
use std::os::raw::c_int;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex, Once};

/// MA27's Fortran INTEGER (`ipfint`, a C int in Debian's builds).
type Fint = c_int;

/// Marks a handle we wrote into Ipopt's integer arrays.
const MAGIC: Fint = 0x7AC7_0027;
/// Analyses kept across solves (MPC steps repeat one pattern).
const CACHE: usize = 4;
/// Live factorizations kept (Ipopt has two at once: the problem and its
/// restoration phase).
const SLOTS: usize = 8;

struct Slot {
    id: Fint,
    analysis: Arc<Analysis>,
    factor: Option<Factor>,
}

struct Cached {
    n: usize,
    m: usize,
    rows: Vec<usize>,
    cols: Vec<usize>,
    analysis: Arc<Analysis>,
}

struct Registry {
    next_id: Fint,
    /// m of the running `ipopt-ffi` solve; `None` outside one.
    constraints: Option<usize>,
    slots: Vec<Slot>,
    cache: Vec<Cached>,
    error: Option<String>,
    /// Test hook: the next factorization panics ([`crate::Solver::inject_linear_solver_panic`]).
    inject_panic: bool,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry {
    next_id: 1,
    constraints: None,
    slots: Vec::new(),
    cache: Vec::new(),
    error: None,
    inject_panic: false,
});

fn registry() -> std::sync::MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(|p| p.into_inner())
}

/// Whether this Ipopt build lets us plug in the routines.
pub(crate) const AVAILABLE: bool = cfg!(ipopt_lsl);

/// Registers the routines with Ipopt (once per process).
pub(crate) fn register() {
    static ONCE: Once = Once::new();
    #[cfg(ipopt_lsl)]
    ONCE.call_once(|| {
        // SAFETY: the four functions match the C prototypes of HSLLoader.h
        // (ma27ad_t, ma27bd_t, ma27cd_t, ma27id_t) and live for the program.
        unsafe { crate::sys::LSL_setMA27(Some(ma27ad), Some(ma27bd), Some(ma27cd), Some(ma27id)) }
    });
    #[cfg(not(ipopt_lsl))]
    ONCE.call_once(|| {});
}

/// Starts a solve of a problem with `constraints` rows (called under the
/// solve lock).
pub(crate) fn begin_solve(constraints: usize, inject_panic: bool) {
    let mut r = registry();
    r.inject_panic = inject_panic;
    r.constraints = Some(constraints);
    r.slots.clear();
    r.error = None;
}

/// Ends a solve: frees its factors, returns the first error the routines met.
pub(crate) fn end_solve() -> Option<String> {
    let mut r = registry();
    r.slots.clear();
    r.constraints = None;
    r.inject_panic = false;
    r.error.take()
}

/// `begin_solve` for the copy of these routines that Ipopt loads itself
/// (`hsllib`, crate `tactool-hsl`): an `ipopt-ffi` solve calls it through
/// the library's handle (`hsllib::Hooks`), so that the copy knows m and
/// keeps its failures for the solve, as through `LSL_setMA27`.
pub extern "C" fn tactool_hsl_begin_solve_v1(constraints: usize, inject_panic: bool) {
    // Nothing in it panics; caught anyway: no unwinding through C.
    let _ = catch_unwind(|| begin_solve(constraints, inject_panic));
}

/// `end_solve` for that copy: writes the first failure's UTF-8 bytes (at
/// most `cap`) to `buf` and returns the failure's full length (0: none).
///
/// # Safety
/// `buf` points to `cap` writable bytes (or `cap` is 0).
pub unsafe extern "C" fn tactool_hsl_end_solve_v1(buf: *mut u8, cap: usize) -> usize {
    let Ok(Some(msg)) = catch_unwind(end_solve) else {
        return 0;
    };
    let n = msg.len().min(cap);
    if n > 0 && !buf.is_null() {
        // SAFETY: `buf` holds `cap` ≥ n bytes (the caller's contract); the
        // message is ours, so the two do not overlap.
        unsafe { std::ptr::copy_nonoverlapping(msg.as_ptr(), buf, n) };
    }
    msg.len()
}

fn fail(msg: String) {
    let mut r = registry();
    if r.constraints.is_none() {
        // Loaded by Ipopt on its own: nobody else will read it.
        eprintln!("tactool-hsl: {msg}");
    }
    if r.error.is_none() {
        r.error = Some(msg);
    }
}

fn handle(arr: &[Fint]) -> Option<Fint> {
    match arr {
        [MAGIC, id, ..] => Some(*id),
        _ => None,
    }
}

/// Constraint rows read off the pattern: the longest run of trailing rows
/// with no off-diagonal entry among themselves.
fn trailing_constraints(n: usize, rows: &[usize], cols: &[usize]) -> usize {
    // The largest neighbour index of each row (none: the row itself).
    let mut far = (0..n).collect::<Vec<_>>();
    for (&r, &c) in rows.iter().zip(cols) {
        far[r] = far[r].max(c);
        far[c] = far[c].max(r);
    }
    // Row i joins the run of rows i+1.. when none of them is its neighbour.
    let mut first = n;
    while first > 0 && far[first - 1] < first {
        first -= 1;
    }
    n - first
}

fn signs(n: usize, m: Option<usize>, rows: &[usize], cols: &[usize]) -> Vec<i8> {
    let m = m.unwrap_or_else(|| trailing_constraints(n, rows, cols));
    let first = n.saturating_sub(m);
    let coupled = rows
        .iter()
        .zip(cols)
        .any(|(&r, &c)| r != c && r >= first && c >= first);
    if m == 0 || m >= n || coupled {
        vec![0; n]
    } else {
        (0..n).map(|i| if i < first { 1 } else { -1 }).collect()
    }
}

/// The analysis of ma27ad; returns the new slot's id.
fn analyse(n: usize, irn: &[Fint], icn: &[Fint]) -> Result<Fint, String> {
    let to0 = |v: Fint, what: &str, t: usize| -> Result<usize, String> {
        match usize::try_from(v) {
            Ok(u) if (1..=n).contains(&u) => Ok(u - 1),
            _ => Err(format!("{what}[{t}] = {v}: outside 1..={n}")),
        }
    };
    let rows = irn
        .iter()
        .enumerate()
        .map(|(t, &v)| to0(v, "IRN", t))
        .collect::<Result<Vec<_>, _>>()?;
    let cols = icn
        .iter()
        .enumerate()
        .map(|(t, &v)| to0(v, "ICN", t))
        .collect::<Result<Vec<_>, _>>()?;
    let mut r = registry();
    let m = r.constraints;
    let hit = r
        .cache
        .iter()
        .position(|c| c.n == n && m.is_none_or(|m| c.m == m) && c.rows == rows && c.cols == cols);
    let analysis = match hit {
        Some(i) => {
            let c = r.cache.remove(i);
            let a = Arc::clone(&c.analysis);
            r.cache.push(c);
            a
        }
        None => {
            let s = signs(n, m, &rows, &cols);
            let a = Arc::new(Analysis::new(n, &rows, &cols, &s).map_err(|e| e.to_string())?);
            if r.cache.len() >= CACHE {
                r.cache.remove(0);
            }
            r.cache.push(Cached {
                n,
                m: s.iter().filter(|&&v| v < 0).count(),
                rows,
                cols,
                analysis: Arc::clone(&a),
            });
            a
        }
    };
    let id = r.next_id;
    r.next_id = if id == Fint::MAX { 1 } else { id + 1 };
    if r.slots.len() >= SLOTS {
        r.slots.remove(0);
    }
    r.slots.push(Slot {
        id,
        analysis,
        factor: None,
    });
    Ok(id)
}

/// What ma27bd reports.
enum Factored {
    Ok { negative: usize },
    Singular { rank: usize, negative: usize },
}

fn factor(ikeep: &[Fint], values: &[f64]) -> Result<(Fint, Factored), String> {
    let mut guard = registry();
    let r = &mut *guard;
    if std::mem::take(&mut r.inject_panic) {
        drop(guard);
        panic!("injected fault");
    }
    let id = handle(ikeep).ok_or("ma27bd: IKEEP does not hold one of our analyses")?;
    let slot = r
        .slots
        .iter_mut()
        .find(|s| s.id == id)
        .ok_or("ma27bd: the analysis is gone (stale IKEEP)")?;
    if slot.factor.is_none() {
        slot.factor = Some(
            // Ipopt refines each solve against the whole primal-dual
            // system itself (at least one step, PDFullSpaceSolver): the
            // factor's own residual check and refinement on top cost a
            // back-solve and a product each and changed no iterate that
            // matters (R1: the same 32 iterations and objective, 0.85× the
            // instructions; `bench library`: the same 170 plans).
            Factor::new(
                Arc::clone(&slot.analysis),
                Settings {
                    check_residual: false,
                    ..Settings::default()
                },
            )
            .map_err(|e| e.to_string())?,
        );
    }
    let f = slot.factor.as_mut().ok_or("ma27bd: no factor")?;
    let inertia = f
        .factor(values)
        .map_err(|e| format!("factorization: {e}"))?;
    let n = slot.analysis.dim();
    Ok((
        id,
        if inertia.zero > 0 {
            Factored::Singular {
                rank: n - inertia.zero,
                negative: inertia.negative,
            }
        } else {
            Factored::Ok {
                negative: inertia.negative,
            }
        },
    ))
}

fn solve(iw: &[Fint], rhs: &mut [f64]) -> Result<(), String> {
    let mut r = registry();
    let id = handle(iw).ok_or("ma27cd: IW does not hold one of our factorizations")?;
    let f = r
        .slots
        .iter_mut()
        .find(|s| s.id == id)
        .and_then(|s| s.factor.as_mut())
        .ok_or("ma27cd: the factorization is gone or was never made")?;
    f.solve(rhs).map(|_| ()).map_err(|e| format!("solve: {e}"))
}

fn caught<T>(what: &str, f: impl FnOnce() -> Result<T, String>) -> Option<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Some(v),
        Ok(Err(msg)) => {
            fail(format!("linear solver: {msg}"));
            None
        }
        Err(p) => {
            let msg =
                crate::trampolines::panic_message(p.as_ref()).unwrap_or_else(|| "panic".into());
            fail(format!("linear solver panicked in {what}: {msg}"));
            None
        }
    }
}

fn to_fint(v: usize) -> Fint {
    Fint::try_from(v).unwrap_or(Fint::MAX)
}

/// # Safety
/// `p` points to `len` readable values when `len > 0`.
unsafe fn ints<'a>(p: *const Fint, len: usize) -> &'a [Fint] {
    if p.is_null() || len == 0 {
        &[]
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts(p, len) }
    }
}

/// # Safety
/// `p` points to `len` writable values when `len > 0`.
unsafe fn ints_mut<'a>(p: *mut Fint, len: usize) -> &'a mut [Fint] {
    if p.is_null() || len == 0 {
        &mut []
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts_mut(p, len) }
    }
}

/// Reads a Fortran integer argument as a length (negative: 0).
///
/// # Safety
/// `p` is null or points to a readable integer.
unsafe fn len(p: *const Fint) -> usize {
    if p.is_null() {
        0
    } else {
        // SAFETY: guaranteed by the caller.
        usize::try_from(unsafe { *p }).unwrap_or(0)
    }
}

/// MA27ID: default controls. Ours has none; the arrays are left as they are.
///
/// # Safety
/// Ignores its arguments; any pointers do.
pub unsafe extern "C" fn ma27id(_icntl: *mut Fint, _cntl: *mut f64) {}

/// MA27AD: analysis (see the module doc).
///
/// # Safety
/// Ipopt's MA27 contract: N, NZ point to the sizes, IRN/ICN to NZ indices,
/// IKEEP to 3N integers, INFO to 20; NSTEPS and OPS are writable (or null).
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn ma27ad(
    n: *mut Fint,
    nz: *mut Fint,
    irn: *const Fint,
    icn: *const Fint,
    _iw: *mut Fint,
    _liw: *mut Fint,
    ikeep: *mut Fint,
    _iw1: *mut Fint,
    nsteps: *mut Fint,
    _iflag: *mut Fint,
    _icntl: *mut Fint,
    _cntl: *mut f64,
    info: *mut Fint,
    ops: *mut f64,
) {
    // SAFETY: Ipopt passes N, NZ by reference, IRN/ICN of NZ entries, IKEEP
    // of 3N, INFO of 20 integers, NSTEPS and OPS by reference.
    unsafe {
        let (dim, nnz) = (len(n), len(nz));
        let info = ints_mut(info, 20);
        info.iter_mut().for_each(|v| *v = 0);
        let ikeep = ints_mut(ikeep, 3 * dim);
        let (irn, icn) = (ints(irn, nnz), ints(icn, nnz));
        let got = caught("ma27ad", || {
            if dim == 0 || ikeep.len() < 2 || info.len() < 20 {
                return Err(format!("ma27ad: N = {dim}: nothing to analyse"));
            }
            analyse(dim, irn, icn)
        });
        let Some(id) = got else {
            if let Some(f) = info.first_mut() {
                *f = -1;
            }
            return;
        };
        ikeep[..2].copy_from_slice(&[MAGIC, id]);
        info[4] = Fint::try_from(nnz.max(1)).unwrap_or(Fint::MAX); // reals: A's values
        info[5] = 2; // integers: our handle
        if !nsteps.is_null() {
            *nsteps = 1;
        }
        if !ops.is_null() {
            *ops = 0.0;
        }
    }
}

/// MA27BD: numeric factorization (see the module doc).
///
/// # Safety
/// As [`ma27ad`], with A holding LA ≥ NZ values and IW LIW integers.
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn ma27bd(
    n: *mut Fint,
    nz: *mut Fint,
    _irn: *const Fint,
    _icn: *const Fint,
    a: *mut f64,
    la: *mut Fint,
    iw: *mut Fint,
    liw: *mut Fint,
    ikeep: *mut Fint,
    _nsteps: *mut Fint,
    maxfrt: *mut Fint,
    _iw1: *mut Fint,
    _icntl: *mut Fint,
    _cntl: *mut f64,
    info: *mut Fint,
) {
    // SAFETY: as in ma27ad; A has LA ≥ NZ reals, IW has LIW integers.
    unsafe {
        let (dim, nnz) = (len(n), len(nz));
        let info = ints_mut(info, 20);
        info.iter_mut().for_each(|v| *v = 0);
        if info.len() < 20 {
            return;
        }
        let values: &[f64] = if a.is_null() || len(la) < nnz {
            &[]
        } else {
            std::slice::from_raw_parts(a, nnz)
        };
        let ikeep = ints(ikeep, 3 * dim);
        let iw = ints_mut(iw, len(liw));
        let got = caught("ma27bd", || {
            if iw.len() < 2 {
                return Err(format!("ma27bd: LIW = {} < 2", iw.len()));
            }
            factor(ikeep, values)
        });
        let Some((id, result)) = got else {
            info[0] = -1;
            return;
        };
        iw[..2].copy_from_slice(&[MAGIC, id]);
        if !maxfrt.is_null() {
            *maxfrt = 1;
        }
        match result {
            Factored::Ok { negative } => info[14] = to_fint(negative),
            Factored::Singular { rank, negative } => {
                info[0] = 3;
                info[1] = to_fint(rank);
                info[14] = to_fint(negative);
            }
        }
    }
}

/// MA27CD: one solve in place (see the module doc).
///
/// # Safety
/// RHS holds N values; IW is the array [`ma27bd`] filled.
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn ma27cd(
    n: *mut Fint,
    _a: *mut f64,
    _la: *mut Fint,
    iw: *mut Fint,
    liw: *mut Fint,
    _w: *mut f64,
    _maxfrt: *mut Fint,
    rhs: *mut f64,
    _iw1: *mut Fint,
    _nsteps: *mut Fint,
    _icntl: *mut Fint,
    _cntl: *mut f64,
) {
    // SAFETY: RHS holds N reals, IW the LIW integers ma27bd filled.
    unsafe {
        let dim = len(n);
        if rhs.is_null() || dim == 0 {
            return;
        }
        let rhs = std::slice::from_raw_parts_mut(rhs, dim);
        let iw = ints(iw, len(liw));
        if caught("ma27cd", || solve(iw, rhs)).is_none() {
            rhs.iter_mut().for_each(|v| *v = f64::NAN);
        }
    }
}
