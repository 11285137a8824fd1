//! Projection of a small symmetric block onto eigenvalues ≥ δ.

/// Replaces the dense symmetric `k × k` matrix `a` (row-major) by
/// V max(Λ, δ) Vᵀ. Returns whether an eigenvalue was raised. A Cholesky
/// that keeps every pivot ≥ δ proves there is nothing to do (the usual case
/// for a convex block), before the cyclic Jacobi sweeps.
pub(crate) fn project(a: &mut [f64], k: usize, delta: f64, scratch: &mut Scratch) -> bool {
    if cholesky_holds(a, k, delta, &mut scratch.l) {
        return false;
    }
    let Scratch { m, v, lambda, .. } = scratch;
    m.clear();
    m.extend_from_slice(a);
    zeroed(v, k * k);
    (0..k).for_each(|i| v[i * k + i] = 1.0);
    let scale = m
        .iter()
        .fold(0.0f64, |s, x| s.max(x.abs()))
        .max(f64::MIN_POSITIVE);
    for _sweep in 0..60 {
        let off: f64 = (0..k)
            .flat_map(|i| (0..i).map(move |j| (i, j)))
            .map(|(i, j)| m[i * k + j] * m[i * k + j])
            .sum();
        if off.sqrt() <= 1e-15 * scale {
            break;
        }
        for p in 0..k {
            for q in p + 1..k {
                let apq = m[p * k + q];
                if apq.abs() <= 1e-300 {
                    continue;
                }
                let theta = (m[q * k + q] - m[p * k + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for r in 0..k {
                    let (mrp, mrq) = (m[r * k + p], m[r * k + q]);
                    m[r * k + p] = c * mrp - s * mrq;
                    m[r * k + q] = s * mrp + c * mrq;
                }
                for r in 0..k {
                    let (mpr, mqr) = (m[p * k + r], m[q * k + r]);
                    m[p * k + r] = c * mpr - s * mqr;
                    m[q * k + r] = s * mpr + c * mqr;
                }
                for r in 0..k {
                    let (vrp, vrq) = (v[r * k + p], v[r * k + q]);
                    v[r * k + p] = c * vrp - s * vrq;
                    v[r * k + q] = s * vrp + c * vrq;
                }
            }
        }
    }
    lambda.clear();
    lambda.extend((0..k).map(|i| m[i * k + i].max(delta)));
    for i in 0..k {
        for j in 0..k {
            a[i * k + j] = (0..k)
                .map(|e| v[i * k + e] * lambda[e] * v[j * k + e])
                .sum();
        }
    }
    true
}

/// Work space that one QP's projections share (a block's allocations were
/// a thousand a solve).
#[derive(Default)]
pub(crate) struct Scratch {
    l: Vec<f64>,
    m: Vec<f64>,
    v: Vec<f64>,
    lambda: Vec<f64>,
}

fn zeroed(v: &mut Vec<f64>, n: usize) {
    v.clear();
    v.resize(n, 0.0);
}

/// Whether `a` = LLᵀ with every pivot at least δ.
fn cholesky_holds(a: &[f64], k: usize, delta: f64, l: &mut Vec<f64>) -> bool {
    zeroed(l, k * k);
    for j in 0..k {
        let d = a[j * k + j] - (0..j).map(|e| l[j * k + e] * l[j * k + e]).sum::<f64>();
        if d.is_nan() || d < delta {
            return false;
        }
        let d = d.sqrt();
        l[j * k + j] = d;
        for i in j + 1..k {
            let s = a[i * k + j] - (0..j).map(|e| l[i * k + e] * l[j * k + e]).sum::<f64>();
            l[i * k + j] = s / d;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_convex_block_is_left_alone() {
        let mut a = vec![2.0, 1.0, 1.0, 2.0];
        assert!(!project(&mut a, 2, 1e-8, &mut Scratch::default()));
        assert_eq!(a, vec![2.0, 1.0, 1.0, 2.0]);
    }

    #[test]
    fn an_indefinite_block_keeps_its_eigenvectors_and_loses_its_negative_eigenvalue() {
        // [[0, 1], [1, 0]]: eigenvalues ±1 with vectors (1, ±1)/√2. Clipping
        // −1 to δ gives ((1 + δ)/2) [[1, 1], [1, 1]] + δ/2 [[1, −1], [−1, 1]]
        // worked by hand: diagonal (1 + δ)/2, off-diagonal (1 − δ)/2.
        let d = 1e-3;
        let mut a = vec![0.0, 1.0, 1.0, 0.0];
        assert!(project(&mut a, 2, d, &mut Scratch::default()));
        let want = [
            (1.0 + d) / 2.0,
            (1.0 - d) / 2.0,
            (1.0 - d) / 2.0,
            (1.0 + d) / 2.0,
        ];
        for (x, w) in a.iter().zip(want) {
            assert!((x - w).abs() < 1e-12, "{a:?}");
        }
    }
}
