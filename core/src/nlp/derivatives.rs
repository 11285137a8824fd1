//! Exact derivatives of one block by forward-mode dual numbers.
use super::Block;
use num_dual::{DualSVec64, HyperDualSVec64};

/// Jacobian of `block` at `z`, row-major (`outputs × NV`), in one pass.
pub fn block_jacobian<B: Block<NV>, const NV: usize>(block: &B, z: &[f64; NV], jac: &mut [f64]) {
    let zd: [DualSVec64<NV>; NV] = std::array::from_fn(|i| DualSVec64::from_re(z[i]).derivative(i));
    let nc = block.outputs();
    let mut out = vec![DualSVec64::<NV>::from_re(0.0); nc];
    block.eval(&zd, &mut out);
    for (r, o) in out.iter().enumerate() {
        let row = &mut jac[r * NV..(r + 1) * NV];
        match &o.eps.0 {
            Some(e) => (0..NV).for_each(|c| row[c] = e[c]),
            None => row.fill(0.0),
        }
    }
}

/// Hessian of `Σ_r w_r block_r` at `z`, as a dense symmetric `NV × NV`
/// matrix (row-major); only the columns with `need[j]` are computed, one
/// hyper-dual pass each.
pub fn block_hessian<B: Block<NV>, const NV: usize>(
    block: &B,
    z: &[f64; NV],
    w: &[f64],
    need: &[bool; NV],
    hess: &mut [f64],
) {
    type H<const N: usize> = HyperDualSVec64<N, 1>;
    let nc = block.outputs();
    let mut out = vec![H::<NV>::from_re(0.0); nc];
    for j in (0..NV).filter(|&j| need[j]) {
        let zd: [H<NV>; NV] = std::array::from_fn(|i| {
            let d = H::<NV>::from_re(z[i]).derivative1(i);
            if i == j {
                d.derivative2(0)
            } else {
                d
            }
        });
        block.eval(&zd, &mut out);
        let mut col = [0.0; NV];
        for (o, &wr) in out.iter().zip(w) {
            if let Some(e) = &o.eps1eps2.0 {
                (0..NV).for_each(|i| col[i] += wr * e[(i, 0)]);
            }
        }
        (0..NV).for_each(|i| hess[i * NV + j] = col[i]);
    }
}
