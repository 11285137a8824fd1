//! HS071, shared by the FFI tests and `hsl/tests/loader.rs`.
use ipopt_ffi::{Problem, Solution, StartingPoint, Status};
use std::time::Duration;

/// HS071, Ipopt's own example: min x1 x4 (x1+x2+x3) + x3,
/// s.t. x1 x2 x3 x4 >= 25, Σ x_i² = 40, 1 <= x <= 5.
/// Known optimum (Hock & Schittkowski): f* = 17.0140173, x* ≈ (1, 4.743, 3.8211, 1.3794).
#[derive(Default)]
pub struct Hs071 {
    /// Panic in the objective from this evaluation on (test of panic safety).
    pub panic_after: Option<usize>,
    pub evals: std::cell::Cell<usize>,
    /// Sleep per objective evaluation (test of deadlines).
    pub slow: Option<Duration>,
    /// A NaN in every Hessian (reaches the linear solver).
    pub nan_hessian: bool,
}

impl Problem for Hs071 {
    fn num_variables(&self) -> usize {
        4
    }
    fn num_constraints(&self) -> usize {
        2
    }
    fn variable_bounds(&self, lo: &mut [f64], hi: &mut [f64]) {
        lo.fill(1.0);
        hi.fill(5.0);
    }
    fn constraint_bounds(&self, lo: &mut [f64], hi: &mut [f64]) {
        lo.copy_from_slice(&[25.0, 40.0]);
        hi.copy_from_slice(&[2e19, 40.0]);
    }
    fn jacobian_structure(&self) -> Vec<(usize, usize)> {
        (0..2).flat_map(|r| (0..4).map(move |c| (r, c))).collect()
    }
    fn hessian_structure(&self) -> Vec<(usize, usize)> {
        (0..4).flat_map(|r| (0..=r).map(move |c| (r, c))).collect()
    }
    fn objective(&self, x: &[f64]) -> Option<f64> {
        let k = self.evals.get() + 1;
        self.evals.set(k);
        if self.panic_after.is_some_and(|p| k > p) {
            panic!("objective exploded at evaluation {k}");
        }
        if let Some(d) = self.slow {
            std::thread::sleep(d);
        }
        Some(x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) -> bool {
        g[0] = x[0] * x[3] + x[3] * (x[0] + x[1] + x[2]);
        g[1] = x[0] * x[3];
        g[2] = x[0] * x[3] + 1.0;
        g[3] = x[0] * (x[0] + x[1] + x[2]);
        true
    }
    fn constraints(&self, x: &[f64], g: &mut [f64]) -> bool {
        g[0] = x[0] * x[1] * x[2] * x[3];
        g[1] = x.iter().map(|v| v * v).sum();
        true
    }
    fn jacobian_values(&self, x: &[f64], v: &mut [f64]) -> bool {
        v.copy_from_slice(&[
            x[1] * x[2] * x[3],
            x[0] * x[2] * x[3],
            x[0] * x[1] * x[3],
            x[0] * x[1] * x[2],
            2.0 * x[0],
            2.0 * x[1],
            2.0 * x[2],
            2.0 * x[3],
        ]);
        true
    }
    fn hessian_values(&self, x: &[f64], s: f64, l: &[f64], v: &mut [f64]) -> bool {
        // lower triangle, row-major: (0,0) (1,0) (1,1) (2,0) (2,1) (2,2) (3,0) ...
        v[0] = s * 2.0 * x[3] + l[1] * 2.0;
        v[1] = s * x[3] + l[0] * x[2] * x[3];
        v[2] = l[1] * 2.0;
        v[3] = s * x[3] + l[0] * x[1] * x[3];
        v[4] = l[0] * x[0] * x[3];
        v[5] = l[1] * 2.0;
        v[6] = s * (2.0 * x[0] + x[1] + x[2]) + l[0] * x[1] * x[2];
        v[7] = s * x[0] + l[0] * x[0] * x[2];
        v[8] = s * x[0] + l[0] * x[0] * x[1];
        v[9] = l[1] * 2.0;
        if self.nan_hessian {
            v[4] = f64::NAN;
        }
        true
    }
}

pub fn start() -> StartingPoint {
    StartingPoint::primal(vec![1.0, 5.0, 5.0, 1.0])
}

/// The known optimum, its active constraint and a positive iteration count.
pub fn assert_hs071_optimum(sol: &Solution) {
    assert_eq!(sol.status, Status::SolveSucceeded);
    assert!(
        (sol.objective - 17.014_017_3).abs() < 1e-6,
        "f = {}",
        sol.objective
    );
    let want = [1.0, 4.742_999_6, 3.821_149_9, 1.379_408_3];
    for (a, b) in sol.x.iter().zip(want) {
        assert!((a - b).abs() < 1e-5, "x = {:?}", sol.x);
    }
    // The product constraint is active and the sphere constraint holds.
    assert!((sol.g[0] - 25.0).abs() < 1e-6 && (sol.g[1] - 40.0).abs() < 1e-6);
    assert!(sol.iterations > 0);
}
