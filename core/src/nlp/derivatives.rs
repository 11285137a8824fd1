//! Exact derivatives of one block by forward-mode dual numbers.
use super::Block;
use num_dual::{DualSVec64, HyperDualSVec64};

/// Jacobian of `block` at `z`, row-major (`outputs × NV`), in one pass.
pub fn block_jacobian<B: Block<NV>, const NV: usize>(block: &B, z: &[f64; NV], jac: &mut [f64]) {
    let zd: [DualSVec64<NV>; NV] = std::array::from_fn(|i| DualSVec64::from_re(z[i]).derivative(i));
    with_outputs(block.outputs(), DualSVec64::<NV>::from_re(0.0), |out| {
        block.eval(&zd, out);
        for (r, o) in out.iter().enumerate() {
            let row = &mut jac[r * NV..(r + 1) * NV];
            match &o.eps.0 {
                Some(e) => (0..NV).for_each(|c| row[c] = e[c]),
                None => row.fill(0.0),
            }
        }
    });
}

/// Blocks with at most this many outputs are derived in a buffer on the
/// stack (a knot's statics have 14): each block's derivatives otherwise
/// cost an allocation, a thousand for each of an MPC step's linearisations.
const STACK_OUTPUTS: usize = 16;

/// `f` of `n` outputs initialised to `zero`.
fn with_outputs<D: Copy>(n: usize, zero: D, f: impl FnOnce(&mut [D])) {
    if n <= STACK_OUTPUTS {
        f(&mut [zero; STACK_OUTPUTS][..n]);
    } else {
        f(&mut vec![zero; n]);
    }
}

/// Hessian of `Σ_r w_r block_r` at `z`, as a dense symmetric `NV × NV`
/// matrix (row-major); only the columns with `need[j]` are computed, up to
/// four in one hyper-dual pass (`HyperDualSVec64<NV, N>`: the value and
/// the gradient, which a pass per column repeats, once for all of them).
/// A knot's statics need three columns, the angles': one pass instead of
/// three, 0.91× the Hessian's instructions on R1 (callgrind).
pub fn block_hessian<B: Block<NV>, const NV: usize>(
    block: &B,
    z: &[f64; NV],
    w: &[f64],
    need: &[bool; NV],
    hess: &mut [f64],
) {
    let mut cols = [0; NV];
    let mut n = 0;
    for j in (0..NV).filter(|&j| need[j]) {
        cols[n] = j;
        n += 1;
    }
    for chunk in cols[..n].chunks(4) {
        match chunk.len() {
            1 => columns::<B, NV, 1>(block, z, w, chunk, hess),
            2 => columns::<B, NV, 2>(block, z, w, chunk, hess),
            3 => columns::<B, NV, 3>(block, z, w, chunk, hess),
            _ => columns::<B, NV, 4>(block, z, w, chunk, hess),
        }
    }
}

/// The Hessian's columns `cols` (N of them) in one pass: the first
/// direction runs over every variable, the second over these columns.
fn columns<B: Block<NV>, const NV: usize, const N: usize>(
    block: &B,
    z: &[f64; NV],
    w: &[f64],
    cols: &[usize],
    hess: &mut [f64],
) {
    type H<const NV: usize, const N: usize> = HyperDualSVec64<NV, N>;
    let zd: [H<NV, N>; NV] = std::array::from_fn(|i| {
        let d = H::<NV, N>::from_re(z[i]).derivative1(i);
        match cols.iter().position(|&j| j == i) {
            Some(m) => d.derivative2(m),
            None => d,
        }
    });
    let mut acc = [[0.0; NV]; N];
    with_outputs(block.outputs(), H::<NV, N>::from_re(0.0), |out| {
        block.eval(&zd, out);
        for (o, &wr) in out.iter().zip(w) {
            if let Some(e) = &o.eps1eps2.0 {
                for (m, col) in acc.iter_mut().enumerate() {
                    (0..NV).for_each(|i| col[i] += wr * e[(i, m)]);
                }
            }
        }
    });
    for (col, &j) in acc.iter().zip(cols) {
        (0..NV).for_each(|i| hess[i * NV + j] = col[i]);
    }
}
