//! Our KKT solver (crate `kkt`) behind MA27's Fortran interface, handed to
//! Ipopt 3.11 with `LSL_setMA27`; `linear_solver ma27` then calls it.
//!
//! How Ipopt's MA27 interface (`IpMa27TSolverInterface.cpp`) uses the
//! routines, and what we answer:
//! - `ma27ad` (once per structure): 1-based triplets `IRN`, `ICN`. We
//!   analyse and keep the result in our registry; `IKEEP` (3N integers,
//!   kept by Ipopt until the next analysis) carries its handle. We ask for
//!   the least workspace (`INFO(5)` = NZ reals, `INFO(6)` = 3 integers):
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
//! problem's constraints, in the restoration phase too). [`begin_solve`]
//! passes m; a pattern whose last m rows are coupled among themselves is not
//! that system and gets no regularisation.
use crate::sys;
use kkt::{Analysis, Factor, Settings};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex, Once};

/// Marks a handle we wrote into Ipopt's integer arrays.
const MAGIC: i32 = 0x7AC7_0027;
/// Analyses kept across solves (MPC steps repeat one pattern).
const CACHE: usize = 4;

struct Slot {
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

#[derive(Default)]
struct Registry {
    /// Bumped by every solve, so a stale handle is never followed.
    generation: i32,
    constraints: usize,
    slots: Vec<Slot>,
    cache: Vec<Cached>,
    error: Option<String>,
    /// Test hook: the next factorization panics ([`crate::Solver::inject_linear_solver_panic`]).
    inject_panic: bool,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry {
    generation: 0,
    constraints: 0,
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
        unsafe { sys::LSL_setMA27(Some(ma27ad), Some(ma27bd), Some(ma27cd), Some(ma27id)) }
    });
    #[cfg(not(ipopt_lsl))]
    ONCE.call_once(|| {});
}

/// Starts a solve of a problem with `constraints` rows (called under the
/// solve lock).
pub(crate) fn begin_solve(constraints: usize, inject_panic: bool) {
    let mut r = registry();
    r.inject_panic = inject_panic;
    r.generation = r.generation.wrapping_add(1) & 0x3fff_ffff;
    r.constraints = constraints;
    r.slots.clear();
    r.error = None;
}

/// Ends a solve: frees its factors, returns the first error the routines met.
pub(crate) fn end_solve() -> Option<String> {
    let mut r = registry();
    r.slots.clear();
    r.error.take()
}

fn fail(msg: String) {
    let mut r = registry();
    if r.error.is_none() {
        r.error = Some(msg);
    }
}

fn handle(arr: &[sys::ipfint], generation: i32, slots: usize) -> Option<usize> {
    match arr {
        [MAGIC, idx, gen, ..] if *gen == generation && (*idx as usize) < slots && *idx >= 0 => {
            Some(*idx as usize)
        }
        _ => None,
    }
}

fn signs(n: usize, m: usize, rows: &[usize], cols: &[usize]) -> Vec<i8> {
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

/// The analysis of ma27ad; returns the slot index.
fn analyse(n: usize, irn: &[sys::ipfint], icn: &[sys::ipfint]) -> Result<usize, String> {
    let to0 = |v: sys::ipfint, what: &str, t: usize| -> Result<usize, String> {
        if v >= 1 && (v as usize) <= n {
            Ok(v as usize - 1)
        } else {
            Err(format!("{what}[{t}] = {v}: outside 1..={n}"))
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
        .position(|c| c.n == n && c.m == m && c.rows == rows && c.cols == cols);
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
                m,
                rows,
                cols,
                analysis: Arc::clone(&a),
            });
            a
        }
    };
    r.slots.push(Slot {
        analysis,
        factor: None,
    });
    Ok(r.slots.len() - 1)
}

/// What ma27bd reports.
enum Factored {
    Ok { negative: usize },
    Singular { rank: usize, negative: usize },
}

fn factor(ikeep: &[sys::ipfint], values: &[f64]) -> Result<(usize, Factored), String> {
    let mut guard = registry();
    let r = &mut *guard;
    if std::mem::take(&mut r.inject_panic) {
        drop(guard);
        panic!("injected fault");
    }
    let idx = handle(ikeep, r.generation, r.slots.len())
        .ok_or("ma27bd: IKEEP does not hold an analysis of this solve")?;
    let slot = &mut r.slots[idx];
    if slot.factor.is_none() {
        slot.factor = Some(
            Factor::new(Arc::clone(&slot.analysis), Settings::default())
                .map_err(|e| e.to_string())?,
        );
    }
    let f = slot.factor.as_mut().ok_or("ma27bd: no factor")?;
    let inertia = f
        .factor(values)
        .map_err(|e| format!("factorization: {e}"))?;
    let n = slot.analysis.dim();
    Ok((
        idx,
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

fn solve(iw: &[sys::ipfint], rhs: &mut [f64]) -> Result<(), String> {
    let mut guard = registry();
    let r = &mut *guard;
    let idx = handle(iw, r.generation, r.slots.len())
        .ok_or("ma27cd: IW does not hold a factorization of this solve")?;
    let f = r.slots[idx]
        .factor
        .as_mut()
        .ok_or("ma27cd: the matrix was not factored")?;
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
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "panic".into());
            fail(format!("linear solver panicked in {what}: {msg}"));
            None
        }
    }
}

/// # Safety
/// `p` points to `len` readable values when `len > 0`.
unsafe fn ints<'a>(p: *const sys::ipfint, len: usize) -> &'a [sys::ipfint] {
    if p.is_null() || len == 0 {
        &[]
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts(p, len) }
    }
}

/// # Safety
/// `p` points to `len` writable values when `len > 0`.
unsafe fn ints_mut<'a>(p: *mut sys::ipfint, len: usize) -> &'a mut [sys::ipfint] {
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
unsafe fn len(p: *const sys::ipfint) -> usize {
    if p.is_null() {
        0
    } else {
        // SAFETY: guaranteed by the caller.
        usize::try_from(unsafe { *p }).unwrap_or(0)
    }
}

/// MA27ID: default controls. Ours has none; the arrays are left as they are.
unsafe extern "C" fn ma27id(_icntl: *mut sys::ipfint, _cntl: *mut f64) {}

/// MA27AD: analysis (see the module doc).
#[allow(clippy::too_many_arguments)]
unsafe extern "C" fn ma27ad(
    n: *mut sys::ipfint,
    nz: *mut sys::ipfint,
    irn: *const sys::ipfint,
    icn: *const sys::ipfint,
    _iw: *mut sys::ipfint,
    _liw: *mut sys::ipfint,
    ikeep: *mut sys::ipfint,
    _iw1: *mut sys::ipfint,
    nsteps: *mut sys::ipfint,
    _iflag: *mut sys::ipfint,
    _icntl: *mut sys::ipfint,
    _cntl: *mut f64,
    info: *mut sys::ipfint,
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
            if dim == 0 || ikeep.len() < 3 || info.len() < 20 {
                return Err(format!("ma27ad: N = {dim}: nothing to analyse"));
            }
            analyse(dim, irn, icn)
        });
        let Some(idx) = got else {
            if let Some(f) = info.first_mut() {
                *f = -1;
            }
            return;
        };
        let generation = registry().generation;
        ikeep[..3].copy_from_slice(&[MAGIC, idx as sys::ipfint, generation]);
        info[4] = nnz.max(1) as sys::ipfint; // reals Ipopt allocates: A's values
        info[5] = 3; // integers: our handle
        if !nsteps.is_null() {
            *nsteps = 1;
        }
        if !ops.is_null() {
            *ops = 0.0;
        }
    }
}

/// MA27BD: numeric factorization (see the module doc).
#[allow(clippy::too_many_arguments)]
unsafe extern "C" fn ma27bd(
    n: *mut sys::ipfint,
    nz: *mut sys::ipfint,
    _irn: *const sys::ipfint,
    _icn: *const sys::ipfint,
    a: *mut f64,
    la: *mut sys::ipfint,
    iw: *mut sys::ipfint,
    liw: *mut sys::ipfint,
    ikeep: *mut sys::ipfint,
    _nsteps: *mut sys::ipfint,
    maxfrt: *mut sys::ipfint,
    _iw1: *mut sys::ipfint,
    _icntl: *mut sys::ipfint,
    _cntl: *mut f64,
    info: *mut sys::ipfint,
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
            if iw.len() < 3 {
                return Err(format!("ma27bd: LIW = {} < 3", iw.len()));
            }
            factor(ikeep, values)
        });
        let Some((idx, result)) = got else {
            info[0] = -1;
            return;
        };
        let generation = registry().generation;
        iw[..3].copy_from_slice(&[MAGIC, idx as sys::ipfint, generation]);
        if !maxfrt.is_null() {
            *maxfrt = 1;
        }
        match result {
            Factored::Ok { negative } => info[14] = negative as sys::ipfint,
            Factored::Singular { rank, negative } => {
                info[0] = 3;
                info[1] = rank as sys::ipfint;
                info[14] = negative as sys::ipfint;
            }
        }
    }
}

/// MA27CD: one solve in place (see the module doc).
#[allow(clippy::too_many_arguments)]
unsafe extern "C" fn ma27cd(
    n: *mut sys::ipfint,
    _a: *mut f64,
    _la: *mut sys::ipfint,
    iw: *mut sys::ipfint,
    liw: *mut sys::ipfint,
    _w: *mut f64,
    _maxfrt: *mut sys::ipfint,
    rhs: *mut f64,
    _iw1: *mut sys::ipfint,
    _nsteps: *mut sys::ipfint,
    _icntl: *mut sys::ipfint,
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
