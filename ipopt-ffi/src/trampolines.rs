//! The trampolines Ipopt calls: each reaches the [`Problem`] through the
//! solve's [`Ctx`], with a panic caught before it could unwind into C.
use crate::problem::Problem;
use crate::solver::{IterFn, Iteration, StopReason};
use crate::sys::{self, IpBool};
use std::any::Any;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// State the trampolines reach through Ipopt's `user_data` pointer.
pub(crate) struct Ctx<'p, 'f, 'a> {
    pub(crate) problem: &'p dyn Problem,
    pub(crate) n: usize,
    pub(crate) m: usize,
    pub(crate) jac: Vec<(sys::Index, sys::Index)>,
    pub(crate) hess: Vec<(sys::Index, sys::Index)>,
    pub(crate) iterations: i32,
    pub(crate) stop: Option<StopReason>,
    pub(crate) on_iteration: Option<&'f mut IterFn<'a>>,
    pub(crate) deadline: Option<Instant>,
    pub(crate) cancel: Option<Arc<AtomicBool>>,
    pub(crate) callback_time: Duration,
}

/// A caught panic's message, when it carried one (`panic!` with a string).
pub(crate) fn panic_message(p: &(dyn Any + Send)) -> Option<String> {
    p.downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| p.downcast_ref::<String>().cloned())
}

/// Runs `f` on the context unless an earlier callback panicked; a panic is
/// caught here and recorded, so it never unwinds into Ipopt.
///
/// # Safety
/// `ud` must be the `Ctx` pointer passed to `IpoptSolve`.
unsafe fn with_ctx(ud: sys::UserDataPtr, f: impl FnOnce(&mut Ctx) -> bool) -> sys::Bool {
    // SAFETY: the caller passes the `Ctx` that `solve` handed to IpoptSolve,
    // alive and not otherwise borrowed while Ipopt runs its callbacks.
    let ctx = unsafe { &mut *(ud as *mut Ctx) };
    if matches!(ctx.stop, Some(StopReason::Panic(_))) {
        return sys::Bool::from_rust(false);
    }
    let t0 = Instant::now();
    let r = catch_unwind(AssertUnwindSafe(|| f(&mut *ctx)));
    ctx.callback_time += t0.elapsed();
    sys::Bool::from_rust(match r {
        Ok(ok) => ok,
        Err(p) => {
            ctx.stop = Some(StopReason::Panic(
                panic_message(p.as_ref()).unwrap_or_else(|| "callback panicked".to_owned()),
            ));
            false
        }
    })
}

/// # Safety
/// Ipopt guarantees `p` points to `len` values (or is null when `len == 0`).
unsafe fn slice<'s>(p: *const sys::Number, len: usize) -> &'s [f64] {
    if len == 0 || p.is_null() {
        &[]
    } else {
        // SAFETY: non-null, `len` values (the caller's guarantee).
        unsafe { std::slice::from_raw_parts(p, len) }
    }
}

/// # Safety
/// As [`slice()`], for writing.
unsafe fn slice_mut<'s>(p: *mut sys::Number, len: usize) -> &'s mut [f64] {
    if len == 0 || p.is_null() {
        &mut []
    } else {
        // SAFETY: non-null, `len` values Ipopt lets us write (the caller's
        // guarantee), not aliased by any other slice of this callback.
        unsafe { std::slice::from_raw_parts_mut(p, len) }
    }
}

pub(crate) unsafe extern "C" fn eval_f(
    _n: sys::Index,
    x: *mut sys::Number,
    _new_x: sys::Bool,
    obj: *mut sys::Number,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    // SAFETY: Ipopt calls every trampoline with its own arrays of the sizes
    // the problem declared (x of n, g and λ of m, the Jacobian's and
    // Hessian's values of their non-zeros) and with the user data `solve`
    // passed.
    unsafe {
        with_ctx(ud, |c| match c.problem.objective(slice(x, c.n)) {
            Some(v) => {
                *obj = v;
                true
            }
            None => false,
        })
    }
}

pub(crate) unsafe extern "C" fn eval_grad_f(
    _n: sys::Index,
    x: *mut sys::Number,
    _new_x: sys::Bool,
    grad: *mut sys::Number,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    // SAFETY: see `eval_f`.
    unsafe {
        with_ctx(ud, |c| {
            c.problem.gradient(slice(x, c.n), slice_mut(grad, c.n))
        })
    }
}

pub(crate) unsafe extern "C" fn eval_g(
    _n: sys::Index,
    x: *mut sys::Number,
    _new_x: sys::Bool,
    _m: sys::Index,
    g: *mut sys::Number,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    // SAFETY: see `eval_f`.
    unsafe {
        with_ctx(ud, |c| {
            c.problem.constraints(slice(x, c.n), slice_mut(g, c.m))
        })
    }
}

/// A sparse matrix's callback: its structure written into Ipopt's index
/// arrays when `values` is null (the first call), its values by `fill`
/// otherwise.
///
/// # Safety
/// `rows`, `cols` (structure) or `values` point to `pairs.len()` entries.
unsafe fn structure_or_values(
    pairs: &[(sys::Index, sys::Index)],
    rows: *mut sys::Index,
    cols: *mut sys::Index,
    values: *mut sys::Number,
    fill: impl FnOnce(&mut [f64]) -> bool,
) -> bool {
    if !values.is_null() {
        // SAFETY: `pairs.len()` values (the caller's guarantee).
        return fill(unsafe { slice_mut(values, pairs.len()) });
    }
    if rows.is_null() || cols.is_null() {
        return true;
    }
    // SAFETY: non-null, `pairs.len()` indices each (the caller's guarantee),
    // two distinct arrays.
    let (rows, cols) = unsafe {
        (
            std::slice::from_raw_parts_mut(rows, pairs.len()),
            std::slice::from_raw_parts_mut(cols, pairs.len()),
        )
    };
    for (k, &(r, c)) in pairs.iter().enumerate() {
        rows[k] = r;
        cols[k] = c;
    }
    true
}

pub(crate) unsafe extern "C" fn eval_jac_g(
    _n: sys::Index,
    x: *mut sys::Number,
    _new_x: sys::Bool,
    _m: sys::Index,
    _nele: sys::Index,
    i_row: *mut sys::Index,
    j_col: *mut sys::Index,
    values: *mut sys::Number,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    // SAFETY: see `eval_f`; the index arrays hold the Jacobian's non-zeros.
    unsafe {
        with_ctx(ud, |c| {
            structure_or_values(&c.jac, i_row, j_col, values, |v| {
                c.problem.jacobian_values(slice(x, c.n), v)
            })
        })
    }
}

pub(crate) unsafe extern "C" fn eval_h(
    _n: sys::Index,
    x: *mut sys::Number,
    _new_x: sys::Bool,
    obj_factor: sys::Number,
    _m: sys::Index,
    lambda: *mut sys::Number,
    _new_lambda: sys::Bool,
    _nele: sys::Index,
    i_row: *mut sys::Index,
    j_col: *mut sys::Index,
    values: *mut sys::Number,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    // SAFETY: see `eval_f`; the index arrays hold the Hessian's non-zeros.
    unsafe {
        with_ctx(ud, |c| {
            structure_or_values(&c.hess, i_row, j_col, values, |v| {
                c.problem
                    .hessian_values(slice(x, c.n), obj_factor, slice(lambda, c.m), v)
            })
        })
    }
}

pub(crate) unsafe extern "C" fn intermediate(
    alg_mod: sys::Index,
    iter_count: sys::Index,
    obj_value: sys::Number,
    inf_pr: sys::Number,
    inf_du: sys::Number,
    mu: sys::Number,
    _d_norm: sys::Number,
    _regularization_size: sys::Number,
    _alpha_du: sys::Number,
    _alpha_pr: sys::Number,
    _ls_trials: sys::Index,
    ud: sys::UserDataPtr,
) -> sys::Bool {
    // SAFETY: `ud` is the user data `solve` passed.
    unsafe {
        with_ctx(ud, |c| {
            c.iterations = iter_count;
            if c.deadline.is_some_and(|d| Instant::now() >= d) {
                c.stop = Some(StopReason::Deadline);
                return false;
            }
            if c.cancel.as_ref().is_some_and(|f| f.load(Ordering::Relaxed)) {
                c.stop = Some(StopReason::Cancelled);
                return false;
            }
            if let Some(f) = c.on_iteration.as_mut() {
                let it = Iteration {
                    alg_mod,
                    iter: iter_count,
                    objective: obj_value,
                    inf_pr,
                    inf_du,
                    mu,
                };
                if !f(&it) {
                    c.stop = Some(StopReason::Callback);
                    return false;
                }
            }
            true
        })
    }
}
