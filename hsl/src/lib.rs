//! tactool's KKT solver as a shared library with MA27's routines, for an
//! Ipopt that loads HSL from a library: 3.14 with
//! `hsllib /path/libtactool_hsl.so` and `linear_solver ma27`; 3.11 finds it
//! as `libhsl.so` on the library path when nothing registered routines
//! (`LSL_setMA27`) first. Both resolve the Fortran names (`ma27ad_`), some
//! loaders the plain ones (`ma27ad`): both are exported.
//!
//! Besides, two hooks that an `ipopt-ffi` solve calls through the library's
//! handle (`tactool_hsl_begin_solve_v1`, `tactool_hsl_end_solve_v1`): they
//! tell this copy the problem's constraint rows and bring its failures back
//! to the solve. The routines are `ipopt_ffi::hsl`'s; this crate only names
//! them.
#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]
use ipopt_ffi::hsl;
use std::os::raw::c_int;

macro_rules! export {
    ($($name:ident, $alias:ident => $target:ident ( $($arg:ident : $ty:ty),* );)*) => {$(
        /// # Safety
        /// Called by Ipopt with MA27's arguments (see `ipopt_ffi::hsl`).
        #[no_mangle]
        pub unsafe extern "C" fn $name($($arg: $ty),*) {
            // SAFETY: the caller's contract is the routine's.
            unsafe { hsl::$target($($arg),*) }
        }
        /// # Safety
        /// As the Fortran-named routine.
        #[no_mangle]
        pub unsafe extern "C" fn $alias($($arg: $ty),*) {
            // SAFETY: the caller's contract is the routine's.
            unsafe { hsl::$target($($arg),*) }
        }
    )*};
}

type I = *mut c_int;
type R = *mut f64;
type CI = *const c_int;

export! {
    ma27id_, ma27id => ma27id(icntl: I, cntl: R);
    ma27ad_, ma27ad => ma27ad(n: I, nz: I, irn: CI, icn: CI, iw: I, liw: I, ikeep: I, iw1: I,
        nsteps: I, iflag: I, icntl: I, cntl: R, info: I, ops: R);
    ma27bd_, ma27bd => ma27bd(n: I, nz: I, irn: CI, icn: CI, a: R, la: I, iw: I, liw: I,
        ikeep: I, nsteps: I, maxfrt: I, iw1: I, icntl: I, cntl: R, info: I);
    ma27cd_, ma27cd => ma27cd(n: I, a: R, la: I, iw: I, liw: I, w: R, maxfrt: I, rhs: R,
        iw1: I, nsteps: I, icntl: I, cntl: R);
}

/// The start of an `ipopt-ffi` solve that uses this library: the problem's
/// constraint rows, and the test hook (`ipopt_ffi::hsl`).
#[no_mangle]
pub extern "C" fn tactool_hsl_begin_solve_v1(constraints: usize, inject_panic: bool) {
    hsl::tactool_hsl_begin_solve_v1(constraints, inject_panic)
}

/// The end of that solve: its first failure, if any (`ipopt_ffi::hsl`).
///
/// # Safety
/// `buf` points to `cap` writable bytes (or `cap` is 0).
#[no_mangle]
pub unsafe extern "C" fn tactool_hsl_end_solve_v1(buf: *mut u8, cap: usize) -> usize {
    // SAFETY: the caller's contract is the routine's.
    unsafe { hsl::tactool_hsl_end_solve_v1(buf, cap) }
}
