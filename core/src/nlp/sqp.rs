//! The QP of one SQP iteration: the NLP linearised at a primal-dual point,
//! in the step d = x − x̄.
use super::Nlp;
use ipopt_ffi::Problem;

/// min ½dᵀ∇²L(x̄, λ̄)d + ∇f(x̄)ᵀd s.t. g_L ≤ g(x̄) + J(x̄)d ≤ g_U,
/// x_L ≤ x̄ + d ≤ x_U, with λ̄ in Ipopt's signs (L = f + λᵀg) — so that the
/// QP's row multipliers are the next λ. `None` when the NLP cannot be
/// evaluated at x̄ (a value that is not finite). Fixed variables stay fixed:
/// they are the QP's parameters (an MPC step's x̂).
pub fn linearize(nlp: &Nlp, x: &[f64], lambda: &[f64]) -> Option<qp::Qp> {
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    if x.len() != n || lambda.len() != m {
        return None;
    }
    let mut q = vec![0.0; n];
    let mut g = vec![0.0; m];
    let jac = nlp.jacobian_structure();
    let hes = nlp.hessian_structure();
    let mut jv = vec![0.0; jac.len()];
    let mut hv = vec![0.0; hes.len()];
    let ok = nlp.gradient(x, &mut q)
        && nlp.constraints(x, &mut g)
        && nlp.jacobian_values(x, &mut jv)
        && nlp.hessian_values(x, 1.0, lambda, &mut hv);
    if !ok {
        return None;
    }
    let (g_lo, g_hi) = nlp.constraint_range();
    let (x_lo, x_hi) = nlp.variable_range();
    Some(qp::Qp {
        n,
        h: hes.iter().zip(&hv).map(|(&(r, c), &v)| (r, c, v)).collect(),
        q,
        a: jac.iter().zip(&jv).map(|(&(r, c), &v)| (r, c, v)).collect(),
        a_lo: g_lo.iter().zip(&g).map(|(b, v)| b - v).collect(),
        a_hi: g_hi.iter().zip(&g).map(|(b, v)| b - v).collect(),
        x_lo: x_lo.iter().zip(x).map(|(b, v)| b - v).collect(),
        x_hi: x_hi.iter().zip(x).map(|(b, v)| b - v).collect(),
    })
}

/// The largest violation of g's bounds at `x` (0 when feasible; a value
/// that is not finite counts as infinite).
pub fn constraint_violation(nlp: &Nlp, x: &[f64]) -> f64 {
    let g = nlp.constraint_values(x);
    let (lo, hi) = nlp.constraint_range();
    g.iter()
        .zip(lo.iter().zip(hi))
        .fold(0.0f64, |m, (v, (l, h))| {
            if v.is_finite() {
                m.max(l - v).max(v - h)
            } else {
                f64::INFINITY
            }
        })
}

/// One SQP iteration's result: the next primal-dual point.
pub struct Iterate {
    pub x: Vec<f64>,
    pub multipliers: ipopt_ffi::Multipliers,
    pub qp_iterations: usize,
}

impl Iterate {
    /// x̄ + d with the QP's multipliers as the next ones (a full step).
    pub fn from_qp(x_bar: &[f64], s: qp::Solution) -> Self {
        Self {
            x: x_bar.iter().zip(&s.x).map(|(a, d)| a + d).collect(),
            multipliers: ipopt_ffi::Multipliers {
                z_l: s.z_lo,
                z_u: s.z_hi,
                lambda: s.y,
            },
            qp_iterations: s.iterations,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::solve::{solve, SolveOptions};
    use crate::nlp::{Block, NlpBuilder, Scalar};
    use ipopt_ffi::StartingPoint;

    /// (z0 − 1)² + 2(z1 + 2)² + z0 z1: convex (Hessian [[2, 1], [1, 4]]).
    struct Bowl;
    impl Block<2> for Bowl {
        fn outputs(&self) -> usize {
            1
        }
        fn eval<D: Scalar>(&self, z: &[D; 2], out: &mut [D]) {
            let (a, b) = (z[0] - 1.0, z[1] + 2.0);
            out[0] = a * a + b * b * 2.0 + z[0] * z[1];
        }
    }

    /// A linear row a·z.
    struct Row([f64; 2]);
    impl Block<2> for Row {
        fn outputs(&self) -> usize {
            1
        }
        fn eval<D: Scalar>(&self, z: &[D; 2], out: &mut [D]) {
            out[0] = z[0] * self.0[0] + z[1] * self.0[1];
        }
    }

    /// Four variables (two bowls), a row that binds (x0 + x1 ≥ 1), one that
    /// does not, an equality and a bound that binds: a QP, so one SQP
    /// iteration from anywhere lands on Ipopt's converged solution.
    #[test]
    fn one_iteration_on_a_qp_shaped_nlp_is_the_converged_solution() {
        let mut b = NlpBuilder::new(vec![-10.0, -10.0, -10.0, -0.5], vec![10.0; 4]);
        b.constraints(
            [(Row([1.0, 1.0]), [0, 1]), (Row([1.0, -1.0]), [2, 3])],
            &[1.0],
            &[f64::INFINITY],
        );
        b.constraints([(Row([1.0, 2.0]), [0, 2])], &[0.5], &[0.5]);
        b.cost([(Bowl, [0, 1]), (Bowl, [2, 3])]);
        let nlp = b.build();
        let start = vec![3.0, -1.0, 2.0, 4.0];
        let conv = solve(
            std::time::Instant::now(),
            &nlp,
            &StartingPoint::primal(start.clone()),
            &SolveOptions::default(),
            false,
        )
        .unwrap();
        let qp = linearize(&nlp, &start, &[0.3, -2.0, 1.0]).unwrap();
        let mut s = qp::Solver::new(qp::Settings::default()).unwrap();
        let next = Iterate::from_qp(&start, s.solve(&qp).unwrap());
        for (a, b) in next.x.iter().zip(&conv.x) {
            assert!((a - b).abs() < 1e-6, "{:?} vs {:?}", next.x, conv.x);
        }
        for (a, b) in next.multipliers.lambda.iter().zip(&conv.multipliers.lambda) {
            assert!(
                (a - b).abs() < 1e-5,
                "{:?} vs {:?}",
                next.multipliers,
                conv.multipliers
            );
        }
        // The bound x3 ≥ −0.5 and the first row bind (else this case
        // would not test the inequalities).
        assert!((conv.x[3] + 0.5).abs() < 1e-6 && conv.multipliers.z_l[3] > 1e-3);
        assert!((conv.x[0] + conv.x[1] - 1.0).abs() < 1e-6);
        assert!((next.multipliers.z_l[3] - conv.multipliers.z_l[3]).abs() < 1e-5);
    }
}
