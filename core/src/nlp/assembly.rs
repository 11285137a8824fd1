//! Assembles blocks into one sparse NLP that Ipopt can solve.
use super::derivatives::{block_hessian, block_jacobian};
use super::Block;
use ipopt_ffi::Problem;
use std::sync::Arc;

/// One placed block: which global variables it reads.
struct Item<B, const NV: usize> {
    block: B,
    vars: [usize; NV],
    /// Structural non-zeros of the local Jacobian `(output, local var)`
    /// (shared by the items of one structure: an MPC step builds its NLP
    /// anew, and copying them was a third of that).
    jac_nz: Arc<[(usize, usize)]>,
    /// Structural non-zeros `(i, j)`, `i >= j`, of the local Hessian.
    hess_nz: Arc<[(usize, usize)]>,
    /// Hessian columns that have a non-zero (the ones the passes compute).
    hess_cols: [bool; NV],
}

/// A homogeneous set of placed blocks: the constraints rows `row0..` (or, for
/// a cost, terms summed into the objective).
struct Group<B, const NV: usize> {
    items: Vec<Item<B, NV>>,
    nc: usize,
    row0: usize,
    cost: bool,
}

/// What [`Nlp`] needs of a group, independent of its block type.
trait AnyGroup {
    fn values(&self, x: &[f64], out: &mut [f64]);
    fn jac_pattern(&self, out: &mut Vec<(usize, usize)>);
    fn jac_values(&self, x: &[f64], vals: &mut [f64]);
    fn hess_pattern(&self, out: &mut Vec<(usize, usize)>);
    /// `weights`: all of λ for constraints, `[obj_factor]` for a cost.
    fn hess_values(&self, x: &[f64], weights: &[f64], vals: &mut [f64]);
}

fn gather<const NV: usize>(x: &[f64], vars: &[usize; NV]) -> [f64; NV] {
    std::array::from_fn(|i| x[vars[i]])
}

/// A small deterministic generator for structure probing.
fn probe_point<const NV: usize>(seed: &mut u64) -> [f64; NV] {
    std::array::from_fn(|_| {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        0.3 + ((*seed >> 11) as f64 / (1u64 << 53) as f64)
    })
}

/// Places blocks, probing a block's structure only when it differs from the
/// one before (a knot's statics have one structure at every knot).
fn place<B: Block<NV>, const NV: usize>(
    blocks: impl IntoIterator<Item = (B, [usize; NV])>,
) -> Vec<Item<B, NV>> {
    let mut items: Vec<Item<B, NV>> = Vec::new();
    for (block, vars) in blocks {
        let item = match items.last() {
            Some(prev) if prev.block.same_structure(&block) => Item {
                block,
                vars,
                jac_nz: Arc::clone(&prev.jac_nz),
                hess_nz: Arc::clone(&prev.hess_nz),
                hess_cols: prev.hess_cols,
            },
            _ => Item::probe(block, vars),
        };
        items.push(item);
    }
    items
}

impl<B: Block<NV>, const NV: usize> Item<B, NV> {
    /// Finds the structure by evaluating exact derivatives at random points:
    /// a structural non-zero that vanishes at all of them has probability 0.
    fn probe(block: B, vars: [usize; NV]) -> Self {
        let nc = block.outputs();
        let (mut jac, mut hess) = (vec![0.0; nc * NV], vec![0.0; NV * NV]);
        let (mut jmask, mut hmask) = (vec![false; nc * NV], vec![false; NV * NV]);
        let mut seed = 0x9e37_79b9_7f4a_7c15;
        for _ in 0..3 {
            let z = probe_point::<NV>(&mut seed);
            let w: Vec<f64> = (0..nc).map(|r| 1.0 + r as f64 * 0.37).collect();
            block_jacobian(&block, &z, &mut jac);
            block_hessian(&block, &z, &w, &[true; NV], &mut hess);
            jmask
                .iter_mut()
                .zip(&jac)
                .for_each(|(m, v)| *m |= *v != 0.0);
            hmask
                .iter_mut()
                .zip(&hess)
                .for_each(|(m, v)| *m |= *v != 0.0);
        }
        let jac_nz = (0..nc)
            .flat_map(|r| (0..NV).map(move |c| (r, c)))
            .filter(|&(r, c)| jmask[r * NV + c])
            .collect();
        let hess_nz: Vec<_> = (0..NV)
            .flat_map(|i| (0..=i).map(move |j| (i, j)))
            .filter(|&(i, j)| hmask[i * NV + j] || hmask[j * NV + i])
            .collect();
        let mut hess_cols = [false; NV];
        hess_nz.iter().for_each(|&(_, j)| hess_cols[j] = true);
        Self {
            block,
            vars,
            jac_nz,
            hess_nz: hess_nz.into(),
            hess_cols,
        }
    }
}

impl<B: Block<NV>, const NV: usize> AnyGroup for Group<B, NV> {
    fn values(&self, x: &[f64], out: &mut [f64]) {
        let mut buf = vec![0.0; self.nc];
        for (k, it) in self.items.iter().enumerate() {
            it.block.eval(&gather(x, &it.vars), &mut buf);
            if self.cost {
                out[0] += buf[0];
            } else {
                out[self.row0 + k * self.nc..][..self.nc].copy_from_slice(&buf);
            }
        }
    }

    fn jac_pattern(&self, out: &mut Vec<(usize, usize)>) {
        for (k, it) in self.items.iter().enumerate() {
            let row = if self.cost {
                0
            } else {
                self.row0 + k * self.nc
            };
            out.extend(it.jac_nz.iter().map(|&(r, c)| (row + r, it.vars[c])));
        }
    }

    fn jac_values(&self, x: &[f64], vals: &mut [f64]) {
        let mut jac = vec![0.0; self.nc * NV];
        let mut at = 0;
        for it in &self.items {
            block_jacobian(&it.block, &gather(x, &it.vars), &mut jac);
            for &(r, c) in it.jac_nz.iter() {
                vals[at] = jac[r * NV + c];
                at += 1;
            }
        }
    }

    fn hess_pattern(&self, out: &mut Vec<(usize, usize)>) {
        for it in &self.items {
            out.extend(it.hess_nz.iter().map(|&(i, j)| {
                let (a, b) = (it.vars[i], it.vars[j]);
                (a.max(b), a.min(b))
            }));
        }
    }

    fn hess_values(&self, x: &[f64], weights: &[f64], vals: &mut [f64]) {
        let mut hess = vec![0.0; NV * NV];
        let mut at = 0;
        for (k, it) in self.items.iter().enumerate() {
            if it.hess_nz.is_empty() {
                continue;
            }
            let w = if self.cost {
                weights
            } else {
                &weights[self.row0 + k * self.nc..][..self.nc]
            };
            block_hessian(&it.block, &gather(x, &it.vars), w, &it.hess_cols, &mut hess);
            for &(i, j) in it.hess_nz.iter() {
                vals[at] = hess[i * NV + j];
                at += 1;
            }
        }
    }
}

/// Collects variables, constraint groups and cost groups into an [`Nlp`].
pub struct NlpBuilder {
    x_lo: Vec<f64>,
    x_hi: Vec<f64>,
    g_lo: Vec<f64>,
    g_hi: Vec<f64>,
    constraints: Vec<Box<dyn AnyGroup>>,
    costs: Vec<Box<dyn AnyGroup>>,
}

impl NlpBuilder {
    /// Starts an NLP over variables with these bounds.
    pub fn new(x_lo: Vec<f64>, x_hi: Vec<f64>) -> Self {
        Self {
            x_lo,
            x_hi,
            g_lo: Vec::new(),
            g_hi: Vec::new(),
            constraints: Vec::new(),
            costs: Vec::new(),
        }
    }

    /// Adds one constraint row per output of every block; each block's
    /// outputs are bounded by `lo ..= hi` (one entry per output).
    /// Returns the first row.
    pub fn constraints<B: Block<NV> + 'static, const NV: usize>(
        &mut self,
        blocks: impl IntoIterator<Item = (B, [usize; NV])>,
        lo: &[f64],
        hi: &[f64],
    ) -> usize {
        let row0 = self.g_lo.len();
        let items = place(blocks);
        let nc = lo.len();
        debug_assert!(items.iter().all(|it| it.block.outputs() == nc) && hi.len() == nc);
        for _ in &items {
            self.g_lo.extend_from_slice(lo);
            self.g_hi.extend_from_slice(hi);
        }
        self.constraints.push(Box::new(Group {
            items,
            nc,
            row0,
            cost: false,
        }));
        row0
    }

    /// Adds cost terms (blocks with one output each) to the objective.
    pub fn cost<B: Block<NV> + 'static, const NV: usize>(
        &mut self,
        blocks: impl IntoIterator<Item = (B, [usize; NV])>,
    ) {
        let items = place(blocks);
        self.costs.push(Box::new(Group {
            items,
            nc: 1,
            row0: 0,
            cost: true,
        }));
    }

    /// Fixes the sparsity (once) and returns the NLP.
    pub fn build(self) -> Nlp {
        let (jac, jac_len) = patterns(&self.constraints);
        let (grad, grad_len) = patterns(&self.costs);
        let grad_cols = grad.into_iter().map(|(_, c)| c).collect();
        let mut hess = Vec::new();
        let mut hess_len = Vec::new();
        for g in self.costs.iter().chain(&self.constraints) {
            let before = hess.len();
            g.hess_pattern(&mut hess);
            hess_len.push(hess.len() - before);
        }
        Nlp {
            b: self,
            jac,
            jac_len,
            hess,
            hess_len,
            grad_cols,
            grad_len,
        }
    }
}

/// A sparse NLP built from blocks; implements [`ipopt_ffi::Problem`].
pub struct Nlp {
    b: NlpBuilder,
    jac: Vec<(usize, usize)>,
    jac_len: Vec<usize>,
    hess: Vec<(usize, usize)>,
    /// Entries per group, costs first, then constraints.
    hess_len: Vec<usize>,
    grad_cols: Vec<usize>,
    grad_len: Vec<usize>,
}

impl Nlp {
    pub fn num_variables(&self) -> usize {
        self.b.x_lo.len()
    }
    pub fn num_constraints(&self) -> usize {
        self.b.g_lo.len()
    }
    /// Objective value (the sum of all cost terms).
    pub fn objective_value(&self, x: &[f64]) -> f64 {
        let mut f = [0.0];
        self.b.costs.iter().for_each(|g| g.values(x, &mut f));
        f[0]
    }
    /// Constraint values g(x).
    pub fn constraint_values(&self, x: &[f64]) -> Vec<f64> {
        let mut g = vec![0.0; self.num_constraints()];
        self.b.constraints.iter().for_each(|c| c.values(x, &mut g));
        g
    }
    /// Constraint bounds `(g_L, g_U)`.
    pub fn constraint_range(&self) -> (&[f64], &[f64]) {
        (&self.b.g_lo, &self.b.g_hi)
    }
    /// Variable bounds `(x_L, x_U)`.
    pub fn variable_range(&self) -> (&[f64], &[f64]) {
        (&self.b.x_lo, &self.b.x_hi)
    }
}

/// The groups' Jacobian patterns, concatenated, and each group's length.
fn patterns(groups: &[Box<dyn AnyGroup>]) -> (Vec<(usize, usize)>, Vec<usize>) {
    let (mut all, mut lens) = (Vec::new(), Vec::new());
    for g in groups {
        let before = all.len();
        g.jac_pattern(&mut all);
        lens.push(all.len() - before);
    }
    (all, lens)
}

fn split_apply<'v>(
    lens: &[usize],
    mut vals: &'v mut [f64],
    groups: impl Iterator<Item = &'v dyn AnyGroup>,
    mut f: impl FnMut(&dyn AnyGroup, &mut [f64]),
) {
    for (g, &len) in groups.zip(lens) {
        let (head, tail) = std::mem::take(&mut vals).split_at_mut(len);
        f(g, head);
        vals = tail;
    }
}

impl Problem for Nlp {
    fn num_variables(&self) -> usize {
        Nlp::num_variables(self)
    }
    fn num_constraints(&self) -> usize {
        Nlp::num_constraints(self)
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.b.x_lo);
        upper.copy_from_slice(&self.b.x_hi);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.b.g_lo);
        upper.copy_from_slice(&self.b.g_hi);
    }
    fn jacobian_structure(&self) -> Vec<(usize, usize)> {
        self.jac.clone()
    }
    fn hessian_structure(&self) -> Vec<(usize, usize)> {
        self.hess.clone()
    }
    // Every callback reports a NaN or an infinity as an evaluation failure
    // (Ipopt then backtracks or stops), so that none reaches the KKT solver.
    fn objective(&self, x: &[f64]) -> Option<f64> {
        Some(self.objective_value(x)).filter(|v| v.is_finite())
    }
    fn gradient(&self, x: &[f64], grad: &mut [f64]) -> bool {
        grad.fill(0.0);
        let mut vals = vec![0.0; self.grad_cols.len()];
        split_apply(
            &self.grad_len,
            &mut vals,
            self.b.costs.iter().map(|g| g.as_ref()),
            |g, v| g.jac_values(x, v),
        );
        self.grad_cols
            .iter()
            .zip(&vals)
            .for_each(|(&c, v)| grad[c] += v);
        all_finite(grad)
    }
    fn constraints(&self, x: &[f64], g: &mut [f64]) -> bool {
        self.b.constraints.iter().for_each(|c| c.values(x, g));
        all_finite(g)
    }
    fn jacobian_values(&self, x: &[f64], values: &mut [f64]) -> bool {
        let groups = self.b.constraints.iter().map(|g| g.as_ref());
        split_apply(&self.jac_len, values, groups, |g, v| g.jac_values(x, v));
        all_finite(values)
    }
    fn hessian_values(
        &self,
        x: &[f64],
        obj_factor: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> bool {
        let nc = self.b.costs.len();
        let groups = self
            .b
            .costs
            .iter()
            .chain(&self.b.constraints)
            .map(|g| g.as_ref());
        let mut k = 0;
        split_apply(&self.hess_len, values, groups, |g, v| {
            if k < nc {
                g.hess_values(x, &[obj_factor], v)
            } else {
                g.hess_values(x, lambda, v)
            }
            k += 1;
        });
        all_finite(values)
    }
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}
