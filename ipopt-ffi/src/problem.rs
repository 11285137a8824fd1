//! The problem a caller hands to the solver.

/// A non-linear program `min f(x) s.t. g_L <= g(x) <= g_U, x_L <= x <= x_U`.
///
/// Callbacks return `false` (or `None`) when they cannot evaluate at `x`;
/// Ipopt then backtracks. Sparsity is asked for once per solve.
pub trait Problem {
    fn num_variables(&self) -> usize;
    fn num_constraints(&self) -> usize;
    /// Fill `x_L`, `x_U` (length n). Use ±1e19 or beyond for "no bound".
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]);
    /// Fill `g_L`, `g_U` (length m).
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]);
    /// `(row, col)` of every structural non-zero of the constraint Jacobian.
    fn jacobian_structure(&self) -> Vec<(usize, usize)>;
    /// `(row, col)`, `row >= col`, of every structural non-zero of the lower
    /// triangle of the Hessian of the Lagrangian. Duplicates are summed.
    fn hessian_structure(&self) -> Vec<(usize, usize)>;
    fn objective(&self, x: &[f64]) -> Option<f64>;
    fn gradient(&self, x: &[f64], grad: &mut [f64]) -> bool;
    fn constraints(&self, x: &[f64], g: &mut [f64]) -> bool;
    /// Values in the order of [`Problem::jacobian_structure`].
    fn jacobian_values(&self, x: &[f64], values: &mut [f64]) -> bool;
    /// `obj_factor ∇²f + Σ λ_i ∇²g_i`, in the order of [`Problem::hessian_structure`].
    fn hessian_values(
        &self,
        x: &[f64],
        obj_factor: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> bool;
}

/// Bound multipliers and constraint multipliers, as Ipopt returns them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Multipliers {
    /// Multipliers of the lower variable bounds (length n).
    pub z_l: Vec<f64>,
    /// Multipliers of the upper variable bounds (length n).
    pub z_u: Vec<f64>,
    /// Constraint multipliers λ (length m).
    pub lambda: Vec<f64>,
}

impl Multipliers {
    /// All zero, for n variables and m constraints.
    pub fn zeros(n: usize, m: usize) -> Self {
        Self {
            z_l: vec![0.0; n],
            z_u: vec![0.0; n],
            lambda: vec![0.0; m],
        }
    }
}

/// Where a solve starts. With multipliers, the solver warm-starts
/// (`warm_start_init_point yes`, unless the caller set that option).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StartingPoint {
    pub x: Vec<f64>,
    pub multipliers: Option<Multipliers>,
}

impl StartingPoint {
    pub fn primal(x: Vec<f64>) -> Self {
        Self {
            x,
            multipliers: None,
        }
    }
}
