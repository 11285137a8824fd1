//! Mehrotra's predictor-corrector on the reduced, quasi-definite KKT system
//!
//! ```text
//! [ H + Σ_B + A_Iᵀ Σ_I A_I   Aᵀ_E ] [  Δx   ]
//! [ A_E                      0    ] [ −Δy_E ]  =  rhs
//! ```
//!
//! where Σ = z_lo/s_lo + z_hi/s_hi of each inequality (a bounded free
//! variable: B; a bounded row: I), the slacks s and multipliers z of every
//! bound being eliminated, and the inequality rows condensed into the
//! primal block (−Δz_I = Σ_I A_I Δx − g afterwards). An inequality row of
//! an MPC's QP touches a few variables (2.4 on M2), so A_Iᵀ Σ_I A_I adds
//! few entries, and the system has a row per free variable and per
//! equality: 2412 on M2, against 4180 with the inequality rows kept.
use crate::project::{project, Scratch};
use crate::structure::{Compressed, HPlace, Structure, FIXED};
use crate::{Error, Qp, Settings, Solution, INFINITY, MAX_COMPONENT};
use kkt::Factor;

/// The inequalities' bounds, slacks and multipliers (a side without a bound
/// has s = z = 0 and takes no part). The bounded free variables come first
/// (`nv` of them), then the bounded rows: the loops over each kind need no
/// branch on it.
#[derive(Clone, Default)]
pub(crate) struct Items {
    /// Item k's free variable (k < nv) or kept row (k ≥ nv).
    pub at: Vec<usize>,
    pub nv: usize,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    s_l: Vec<f64>,
    z_l: Vec<f64>,
    s_u: Vec<f64>,
    z_u: Vec<f64>,
    /// 1/s of each side at the iterate (0 without a bound): the Newton
    /// steps and Σ multiply by these instead of dividing, one division a
    /// side per iteration instead of seven.
    inv_l: Vec<f64>,
    inv_u: Vec<f64>,
}

/// Whether a lower bound `lo` is one (−INFINITY: none).
fn is_lo(lo: f64) -> bool {
    lo > -INFINITY
}

/// Whether an upper bound `hi` is one (INFINITY: none).
fn is_hi(hi: f64) -> bool {
    hi < INFINITY
}

impl Items {
    pub fn has_lo(&self, k: usize) -> bool {
        is_lo(self.lo[k])
    }
    pub fn has_hi(&self, k: usize) -> bool {
        is_hi(self.hi[k])
    }
    fn sigma(&self, k: usize) -> f64 {
        self.z_l[k] * self.inv_l[k] + self.z_u[k] * self.inv_u[k]
    }
    /// The inverse slacks at the iterate.
    fn invert(&mut self) {
        let k = self.at.len();
        self.inv_l.resize(k, 0.0);
        self.inv_u.resize(k, 0.0);
        for i in 0..k {
            self.inv_l[i] = if self.has_lo(i) {
                1.0 / self.s_l[i]
            } else {
                0.0
            };
            self.inv_u[i] = if self.has_hi(i) {
                1.0 / self.s_u[i]
            } else {
                0.0
            };
        }
    }
}

/// What every method needs of a QP: H's free block projected, the fixed
/// variables' values and couplings, the rows' constants, the inequalities.
pub(crate) struct Prep {
    /// The projected H blocks (the KKT's first entries).
    pub hblk: Vec<f64>,
    pub projected: usize,
    /// Values of the fixed variables, in `Structure::fixed` order.
    pub p: Vec<f64>,
    /// q of the free variables with the fixed ones' couplings.
    pub q_eff: Vec<f64>,
    /// The kept rows' constant part (fixed columns).
    pub a_off: Vec<f64>,
    /// Equality rows' values.
    pub b: Vec<f64>,
    /// Bounded free variables, then bounded inequality rows (no s, z yet).
    pub items: Items,
    pub q_norm: f64,
    pub p_norm: f64,
}

impl Prep {
    fn new(st: &Structure, qp: &Qp, min_curvature: f64) -> Self {
        let nr = st.rows.len();
        let hlen = st.comp_at.last().map_or(0, |&at| {
            let k = st.comps.last().map_or(0, Vec::len);
            at + k * (k + 1) / 2
        });
        let mut hblk = vec![0.0; hlen];
        for (t, &(_, _, v)) in qp.h.iter().enumerate() {
            if let HPlace::Block { comp, i, j } = st.h_place[t] {
                hblk[st.comp_at[comp] + i * (i + 1) / 2 + j] += v;
            }
        }
        let mut projected = 0;
        let (mut dense, mut scratch) = (Vec::new(), Scratch::default());
        for (c, comp) in st.comps.iter().enumerate() {
            let k = comp.len();
            let at = st.comp_at[c];
            dense.clear();
            dense.resize(k * k, 0.0);
            for i in 0..k {
                for j in 0..=i {
                    let v = hblk[at + i * (i + 1) / 2 + j];
                    dense[i * k + j] = v;
                    dense[j * k + i] = v;
                }
            }
            if project(&mut dense, k, min_curvature, &mut scratch) {
                projected += 1;
                for i in 0..k {
                    for j in 0..=i {
                        hblk[at + i * (i + 1) / 2 + j] = dense[i * k + j];
                    }
                }
            }
        }
        let p: Vec<f64> = st.fixed.iter().map(|&j| qp.x_lo[j]).collect();
        let mut fixed_at = vec![usize::MAX; qp.n];
        st.fixed
            .iter()
            .enumerate()
            .for_each(|(k, &j)| fixed_at[j] = k);
        let mut q_eff: Vec<f64> = st.free.iter().map(|&j| qp.q[j]).collect();
        for (t, &(_, _, v)) in qp.h.iter().enumerate() {
            if let HPlace::Fixed { free, fixed } = st.h_place[t] {
                q_eff[free] += v * p[fixed_at[fixed]];
            }
        }
        let mut a_off = vec![0.0; nr];
        for &(r, c, v) in &qp.a {
            if let (Some(t), true) = (st.row_of[r], st.var_class[c] == FIXED) {
                a_off[t] += v * p[fixed_at[c]];
            }
        }
        let mut items = Items::default();
        for (fi, &j) in st.free.iter().enumerate() {
            if st.var_class[j] != 0 {
                items.at.push(fi);
                items.lo.push(qp.x_lo[j]);
                items.hi.push(qp.x_hi[j]);
            }
        }
        items.nv = items.at.len();
        let mut b = vec![0.0; nr];
        for (t, &r) in st.rows.iter().enumerate() {
            if st.row_class[r] == FIXED {
                b[t] = qp.a_lo[r];
            } else {
                items.at.push(t);
                items.lo.push(qp.a_lo[r]);
                items.hi.push(qp.a_hi[r]);
            }
        }
        let q_norm = 1.0 + q_eff.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let p_norm = 1.0
            + b.iter()
                .chain(
                    items
                        .lo
                        .iter()
                        .chain(&items.hi)
                        .filter(|v| v.abs() < INFINITY),
                )
                .fold(0.0f64, |m, v| m.max(v.abs()).min(1e6));
        Self {
            hblk,
            projected,
            p,
            q_eff,
            a_off,
            b,
            items,
            q_norm,
            p_norm,
        }
    }
}

/// A step of the iterate.
struct Step {
    x: Vec<f64>,
    y: Vec<f64>,
    s_l: Vec<f64>,
    z_l: Vec<f64>,
    s_u: Vec<f64>,
    z_u: Vec<f64>,
}

impl Step {
    fn new(nf: usize, nr: usize, ni: usize) -> Self {
        Self {
            x: vec![0.0; nf],
            y: vec![0.0; nr],
            s_l: vec![0.0; ni],
            z_l: vec![0.0; ni],
            s_u: vec![0.0; ni],
            z_u: vec![0.0; ni],
        }
    }
}

/// A Newton step's scratch vectors.
struct Work {
    /// Σ of each kept row (0 on an equality).
    sig: Vec<f64>,
    g: Vec<f64>,
    neg_g: Vec<f64>,
    rhs: Vec<f64>,
    adx: Vec<f64>,
    dv: Vec<f64>,
}

impl Work {
    fn new(nf: usize, nr: usize, ni: usize) -> Self {
        Self {
            sig: vec![0.0; nr],
            g: vec![0.0; ni],
            neg_g: vec![0.0; nr],
            rhs: Vec::with_capacity(nf + nr),
            adx: vec![0.0; nr],
            dv: vec![0.0; ni],
        }
    }
}

/// The iterate's residuals: dual, equality rows, both sides' slacks.
struct Residuals<'a> {
    r_d: &'a [f64],
    r_e: &'a [f64],
    r_l: &'a [f64],
    r_u: &'a [f64],
}

/// What a Newton step reads of the iterate.
struct System<'a> {
    st: &'a Structure,
    ops: &'a Ops<'a>,
    items: &'a Items,
}

impl System<'_> {
    /// The Newton step to complementarity targets `rc` (s z + Δ(s z) = −rc
    /// rearranged), with the factor at the iterate.
    fn newton(
        &self,
        factor: &mut Factor,
        r: &Residuals,
        (rc_l, rc_u): (&[f64], &[f64]),
        work: &mut Work,
        s: &mut Step,
    ) -> Result<(), Error> {
        let (st, items) = (self.st, self.items);
        let (nf, ni) = (st.free.len(), items.at.len());
        // A side without a bound has rc = r = z = 1/s = 0: no branches.
        let (z_l, z_u, inv_l, inv_u) = (
            &items.z_l[..ni],
            &items.z_u[..ni],
            &items.inv_l[..ni],
            &items.inv_u[..ni],
        );
        let (rc_l, rc_u, r_l, r_u) = (&rc_l[..ni], &rc_u[..ni], &r.r_l[..ni], &r.r_u[..ni]);
        for (k, g) in work.g[..ni].iter_mut().enumerate() {
            *g = (rc_l[k] - z_l[k] * r_l[k]) * inv_l[k] - (rc_u[k] - z_u[k] * r_u[k]) * inv_u[k];
        }
        let nv = items.nv;
        let (g_var, g_row) = work.g[..ni].split_at(nv);
        let (var_at, row_at) = items.at.split_at(nv);
        let rhs = &mut work.rhs;
        rhs.clear();
        rhs.extend(r.r_d[..nf].iter().map(|v| -v));
        for (&fi, &g) in var_at.iter().zip(g_var) {
            rhs[fi] += g;
        }
        // A_Iᵀ g: the condensed rows' part of the right side (an equality
        // row's entry stays 0).
        for (&t, &g) in row_at.iter().zip(g_row) {
            work.neg_g[t] = -g;
        }
        self.ops.sub_atw(&work.neg_g, &mut rhs[..nf]);
        rhs.extend(st.eq.iter().map(|&t| -r.r_e[t]));
        factor.solve(rhs)?;
        s.x.copy_from_slice(&rhs[..nf]);
        self.ops.ax_lin_into(&s.x, &mut work.adx);
        // −Δz_I = Σ A_I Δx − g of a condensed row.
        for (&t, &g) in row_at.iter().zip(g_row) {
            s.y[t] = g - work.sig[t] * work.adx[t];
        }
        for (e, &t) in st.eq.iter().enumerate() {
            s.y[t] = -rhs[nf + e];
        }
        Ops::values_into(items, &s.x, &work.adx, &mut work.dv);
        let dv = &work.dv[..ni];
        let (lo, hi) = (&items.lo[..ni], &items.hi[..ni]);
        let (ds_l, ds_u) = (&mut s.s_l[..ni], &mut s.s_u[..ni]);
        let (dz_l, dz_u) = (&mut s.z_l[..ni], &mut s.z_u[..ni]);
        for k in 0..ni {
            // r = 0 on a side without a bound, and so Δs = Δz = 0 there.
            ds_l[k] = if is_lo(lo[k]) { dv[k] + r_l[k] } else { 0.0 };
            ds_u[k] = if is_hi(hi[k]) { r_u[k] - dv[k] } else { 0.0 };
            dz_l[k] = (rc_l[k] - z_l[k] * ds_l[k]) * inv_l[k];
            dz_u[k] = (rc_u[k] - z_u[k] * ds_u[k]) * inv_u[k];
        }
        // A row's Δz_lo − Δz_hi is Σ A Δx − g (−Δz_I): from Δs it would
        // carry the solve's error times Σ once more. The side with the
        // larger Σ takes the difference.
        for k in items.nv..ni {
            let dz = s.y[items.at[k]];
            let (l, h) = (is_lo(lo[k]), is_hi(hi[k]));
            if l && (!h || z_l[k] * inv_l[k] >= z_u[k] * inv_u[k]) {
                dz_l[k] = dz + dz_u[k];
            } else {
                dz_u[k] = dz_l[k] - dz;
            }
        }
        Ok(())
    }
}

/// The last solve's final iterate, with the factor taken there.
struct Last {
    /// The projected H blocks (the KKT's first entries).
    hblk: Vec<f64>,
    h: Vec<(usize, usize, f64)>,
    a: Vec<(usize, usize, f64)>,
    /// A's free block's values (the tangent's A is `a`: checked).
    a_free: FreeA,
    q: Vec<f64>,
    /// Values of the fixed variables, in `Structure::fixed` order.
    p: Vec<f64>,
    x: Vec<f64>,
    y: Vec<f64>,
    items: Items,
    solution: Solution,
}

/// A QP's primal-dual solution moved along its tangent ([`Solver::tangent`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Tangent {
    pub solution: Solution,
    /// The largest bound the moved x violates (0 when none): the active
    /// set changed and the tangent is not the new QP's solution.
    pub primal_violation: f64,
    /// The most negative bound multiplier, as a positive number (0 when none).
    pub dual_violation: f64,
}

/// Solves QPs; keeps the structure (and its ordering) of the last one, and
/// its final iterate for [`Solver::tangent`].
pub struct Solver {
    settings: Settings,
    structure: Option<Structure>,
    factor: Option<Factor>,
    last: Option<Last>,
}

/// The start's least slack.
const S_MIN: f64 = 3e-3;

/// The start's complementarity products μ_0 from its primal infeasibility e
/// (the largest violation of a row or bound at the linearisation point):
/// 5e², within [1e-4, 1e-2]. A QP whose x̂ moved far from the prediction
/// (after a slip) needs a central start, one near its solution a small μ.
/// On 661 QPs of closed-loop RTI runs at 20 and 50 Hz and of `bench
/// solver`'s M2 (bench/RESULTS.md): 9.2 iterations mean and 17 at most,
/// against 21.6 and 44 with S_MIN = 1e-2 and μ_0 = 1e-4 fixed.
fn start_mu(e: f64) -> f64 {
    (5.0 * e * e).clamp(1e-4, 1e-2)
}

/// Σ of a bounded row, kept off 0 and ∞ (a slack or multiplier at 0).
fn row_sigma(s: f64) -> f64 {
    s.clamp(1e-30, 1e30)
}

impl Solver {
    pub fn new(settings: Settings) -> Result<Self, Error> {
        settings.validate()?;
        Ok(Self {
            settings,
            structure: None,
            factor: None,
            last: None,
        })
    }

    /// Solves `qp` (checked first), reusing the analysis when its structure
    /// is the last one's.
    pub fn solve(&mut self, qp: &Qp) -> Result<Solution, Error> {
        qp.validate()?;
        self.last = None;
        if !self.structure.as_ref().is_some_and(|s| s.matches(qp)) {
            let s = Structure::new(qp)?;
            self.factor = Some(Factor::new(
                s.analysis.clone(),
                // One back-solve leaves 1e-14..1e-17 (relative) on M2's
                // QPs: a refinement towards 1e-14 took a second one in half
                // the solves and changed no iteration count. Each iteration
                // computes its residuals anew, so the solve's own check
                // (one product with the KKT matrix, as dear as the solve)
                // is left out too.
                kkt::Settings {
                    check_residual: false,
                    ..kkt::Settings::default()
                },
            )?);
            self.structure = Some(s);
        }
        let (Some(st), Some(factor)) = (&self.structure, &mut self.factor) else {
            return Err(Error::Internal("the structure was not kept"));
        };
        let set = self.settings;
        let prep = Prep::new(st, qp, set.min_curvature);
        let nf = st.free.len();
        let nr = st.rows.len();
        let Prep {
            hblk,
            projected,
            p,
            q_eff,
            a_off,
            b,
            mut items,
            q_norm,
            p_norm,
        } = prep;
        let ni = items.at.len();
        let a_free = FreeA::new(st, &qp.a);
        let ops = Ops {
            st,
            a_free: &a_free,
            hblk: &hblk,
            a_off: &a_off,
        };
        let mut x = vec![0.0; nf];
        let mut y = vec![0.0; nr];
        // Start at the linearisation point, slacks at least S_MIN from their
        // bounds, every complementarity product μ_0 (see `start_mu`).
        let ax0 = ops.ax(&x);
        let mut v0 = vec![0.0; ni];
        Ops::values_into(&items, &x, &ax0, &mut v0);
        let mu_0 = {
            let e = st
                .eq
                .iter()
                .map(|&t| (ax0[t] - b[t]).abs())
                .fold(0.0f64, f64::max);
            let e = (0..ni).fold(e, |e, k| {
                e.max(items.lo[k] - v0[k]).max(v0[k] - items.hi[k])
            });
            start_mu(e)
        };
        for k in 0..ni {
            let (lo, hi) = (items.lo[k], items.hi[k]);
            let sl = if is_lo(lo) {
                (v0[k] - lo).max(S_MIN)
            } else {
                0.0
            };
            let su = if is_hi(hi) {
                (hi - v0[k]).max(S_MIN)
            } else {
                0.0
            };
            items.s_l.push(sl);
            items.s_u.push(su);
            items.z_l.push(if sl > 0.0 { mu_0 / sl } else { 0.0 });
            items.z_u.push(if su > 0.0 { mu_0 / su } else { 0.0 });
        }
        let n_comp = (0..ni)
            .map(|k| usize::from(items.has_lo(k)) + usize::from(items.has_hi(k)))
            .sum::<usize>();
        // A_E's entries (and the equality rows' zero diagonals) stay; the
        // primal block is assembled at each iterate from H, Σ and the
        // condensed rows' products a_p a_q.
        let mut vals = vec![0.0; st.kkt_len];
        for (t, &(_, _, av)) in qp.a.iter().enumerate() {
            if let Some(at) = st.a_kkt[t] {
                vals[at] = av;
            }
        }
        let cond: Vec<f64> = st
            .cond
            .iter()
            .map(|&(_, p, q, _)| a_free.vals[p] * a_free.vals[q])
            .collect();
        // Every iteration's vectors, allocated once.
        let (mut ax, mut w, mut r_e) = (vec![0.0; nr], vec![0.0; nr], vec![0.0; nr]);
        let (mut v, mut r_l, mut r_u) = (vec![0.0; ni], vec![0.0; ni], vec![0.0; ni]);
        let (mut rc_l, mut rc_u) = (vec![0.0; ni], vec![0.0; ni]);
        let mut r_d = vec![0.0; nf];
        let mut work = Work::new(nf, nr, ni);
        let (mut aff, mut step) = (Step::new(nf, nr, ni), Step::new(nf, nr, ni));
        let mut iterations = 0;
        loop {
            // Residuals at the iterate.
            ops.ax_into(&x, &mut ax);
            Ops::values_into(&items, &x, &ax, &mut v);
            let nv = items.nv;
            let (var_at, row_at) = items.at.split_at(nv);
            let dz = |k: usize| items.z_l[k] - items.z_u[k];
            w.copy_from_slice(&y);
            for (i, &t) in row_at.iter().enumerate() {
                w[t] = dz(nv + i);
            }
            ops.hx_into(&x, &mut r_d);
            r_d.iter_mut().zip(&q_eff).for_each(|(r, q)| *r += q);
            ops.sub_atw(&w, &mut r_d);
            for (k, &fi) in var_at.iter().enumerate() {
                r_d[fi] -= dz(k);
            }
            {
                let (lo, hi, v) = (&items.lo[..ni], &items.hi[..ni], &v[..ni]);
                let (s_l, s_u) = (&items.s_l[..ni], &items.s_u[..ni]);
                let (r_l, r_u) = (&mut r_l[..ni], &mut r_u[..ni]);
                for k in 0..ni {
                    r_l[k] = if is_lo(lo[k]) {
                        v[k] - lo[k] - s_l[k]
                    } else {
                        0.0
                    };
                    r_u[k] = if is_hi(hi[k]) {
                        hi[k] - v[k] - s_u[k]
                    } else {
                        0.0
                    };
                }
            }
            let mu = mean_complementarity(&items, None, n_comp);
            let inf = |r: &[f64]| r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            // Only the equality rows' entries are set (the others stay 0).
            for &t in &st.eq {
                r_e[t] = ax[t] - b[t];
            }
            let res_p = inf(&r_e).max(inf(&r_l)).max(inf(&r_u)) / p_norm;
            let converged = inf(&r_d) / q_norm <= set.tol && res_p <= set.tol && mu <= set.tol;
            // The KKT matrix at the iterate (also the tangent's, at the end).
            items.invert();
            for (i, &t) in items.at[nv..].iter().enumerate() {
                work.sig[t] = row_sigma(items.sigma(nv + i));
            }
            assemble_kkt(st, &hblk, &cond, &work.sig, &mut vals);
            for (k, &fi) in items.at[..nv].iter().enumerate() {
                let (c, i) = st.diag_of[fi];
                vals[st.comp_at[c] + i * (i + 1) / 2 + i] += items.sigma(k);
            }
            factor.factor(&vals)?;
            if converged {
                break;
            }
            if iterations == set.max_iter {
                return Err(Error::MaxIterations(iterations));
            }
            iterations += 1;
            let residuals = Residuals {
                r_d: &r_d,
                r_e: &r_e,
                r_l: &r_l,
                r_u: &r_u,
            };
            let sys = System {
                st,
                ops: &ops,
                items: &items,
            };
            // Predictor (σ = 0), then the corrector with its second-order term.
            let products = |s: &[f64], z: &[f64], rc: &mut [f64]| {
                rc.iter_mut()
                    .zip(s)
                    .zip(z)
                    .for_each(|((r, s), z)| *r = -s * z);
            };
            products(&items.s_l[..ni], &items.z_l[..ni], &mut rc_l[..ni]);
            products(&items.s_u[..ni], &items.z_u[..ni], &mut rc_u[..ni]);
            sys.newton(factor, &residuals, (&rc_l, &rc_u), &mut work, &mut aff)?;
            let a_aff = max_step(&items, &aff, 1.0);
            let mu_aff = mean_complementarity(&items, Some((&aff, a_aff)), n_comp);
            let sigma = if mu > 0.0 {
                (mu_aff / mu).clamp(0.0, 1.0).powi(3)
            } else {
                0.0
            };
            {
                let (lo, hi) = (&items.lo[..ni], &items.hi[..ni]);
                let (s_l, z_l, s_u, z_u) = (
                    &items.s_l[..ni],
                    &items.z_l[..ni],
                    &items.s_u[..ni],
                    &items.z_u[..ni],
                );
                let (a_sl, a_zl, a_su, a_zu) = (
                    &aff.s_l[..ni],
                    &aff.z_l[..ni],
                    &aff.s_u[..ni],
                    &aff.z_u[..ni],
                );
                let (rc_l, rc_u) = (&mut rc_l[..ni], &mut rc_u[..ni]);
                let target = sigma * mu;
                for k in 0..ni {
                    rc_l[k] = if is_lo(lo[k]) {
                        target - s_l[k] * z_l[k] - a_sl[k] * a_zl[k]
                    } else {
                        0.0
                    };
                    rc_u[k] = if is_hi(hi[k]) {
                        target - s_u[k] * z_u[k] - a_su[k] * a_zu[k]
                    } else {
                        0.0
                    };
                }
            }
            sys.newton(factor, &residuals, (&rc_l, &rc_u), &mut work, &mut step)?;
            let alpha = max_step(&items, &step, set.to_boundary);
            if alpha.is_nan() || alpha <= 1e-12 {
                return Err(Error::Stalled(iterations));
            }
            x.iter_mut().zip(&step.x).for_each(|(a, d)| *a += alpha * d);
            y.iter_mut().zip(&step.y).for_each(|(a, d)| *a += alpha * d);
            for (v, d) in [
                (&mut items.s_l, &step.s_l),
                (&mut items.z_l, &step.z_l),
                (&mut items.s_u, &step.s_u),
                (&mut items.z_u, &step.z_u),
            ] {
                v.iter_mut().zip(d).for_each(|(a, d)| *a += alpha * d);
            }
        }
        let solution = ops.solution(qp, &x, &y, &items, &p, iterations, projected);
        self.last = Some(Last {
            hblk,
            h: qp.h.clone(),
            a: qp.a.clone(),
            a_free,
            q: qp.q.clone(),
            p,
            x,
            y,
            items,
            solution: solution.clone(),
        });
        Ok(solution)
    }

    /// The last solved QP's solution moved to `qp`, which may differ from
    /// it only in q and in the fixed variables' values, along the tangent
    /// of the solution at the final barrier parameter: one solve with the
    /// factor at the final iterate. Exact while the active set holds (see
    /// [`Tangent`]'s violations).
    pub fn tangent(&mut self, qp: &Qp) -> Result<Tangent, Error> {
        qp.validate()?;
        let (Some(st), Some(factor), Some(last)) = (&self.structure, &mut self.factor, &self.last)
        else {
            return Err(Error::Tangent("no solved QP to move"));
        };
        if !st.matches(qp) || qp.h != last.h || qp.a != last.a {
            return Err(Error::Tangent(
                "H, A or the bounds' pattern differ from the solved QP's",
            ));
        }
        let (nf, nr) = (st.free.len(), st.rows.len());
        let mut dp = vec![0.0; qp.n];
        for (k, &j) in st.fixed.iter().enumerate() {
            dp[j] = qp.x_lo[j] - last.p[k];
        }
        let ne = st.eq.len();
        let mut rhs = vec![0.0; nf + ne];
        for (fi, &j) in st.free.iter().enumerate() {
            rhs[fi] = -(qp.q[j] - last.q[j]);
        }
        for (t, &place) in st.h_place.iter().enumerate() {
            if let HPlace::Fixed { free, fixed } = place {
                rhs[free] -= qp.h[t].2 * dp[fixed];
            }
        }
        let mut a_dp = vec![0.0; nr];
        for &(r, c, v) in &qp.a {
            if let (Some(t), true) = (st.row_of[r], st.var_class[c] == FIXED) {
                a_dp[t] += v * dp[c];
            }
        }
        let ops = Ops {
            st,
            a_free: &last.a_free,
            hblk: &last.hblk,
            a_off: &a_dp,
        };
        // A condensed row's right side −A_f Δp enters as −A_Iᵀ Σ A_f Δp.
        let mut w = vec![0.0; nr];
        let nv = last.items.nv;
        for (i, &t) in last.items.at[nv..].iter().enumerate() {
            w[t] = row_sigma(last.items.sigma(nv + i)) * a_dp[t];
        }
        ops.sub_atw(&w, &mut rhs[..nf]);
        for (e, &t) in st.eq.iter().enumerate() {
            rhs[nf + e] = -a_dp[t];
        }
        factor.solve(&mut rhs)?;
        let dx = rhs[..nf].to_vec();
        let x: Vec<f64> = last.x.iter().zip(&dx).map(|(a, d)| a + d).collect();
        // Only the equality rows' y is the solution's (an inequality row's
        // multiplier is its z_lo − z_hi, moved below).
        let mut y = last.y.clone();
        for (e, &t) in st.eq.iter().enumerate() {
            y[t] -= rhs[nf + e];
        }
        // Δv includes the fixed columns' move (a_off = A_f Δp).
        let dv = ops.values(&last.items, &dx);
        let mut items = last.items.clone();
        let (mut primal, mut dual) = (0.0f64, 0.0f64);
        for k in 0..items.at.len() {
            if items.has_lo(k) {
                let ds = dv[k];
                items.z_l[k] -= items.z_l[k] * ds / items.s_l[k];
                items.s_l[k] += ds;
                primal = primal.max(-items.s_l[k]);
                dual = dual.max(-items.z_l[k]);
            }
            if items.has_hi(k) {
                let ds = -dv[k];
                items.z_u[k] -= items.z_u[k] * ds / items.s_u[k];
                items.s_u[k] += ds;
                primal = primal.max(-items.s_u[k]);
                dual = dual.max(-items.z_u[k]);
            }
        }
        let p: Vec<f64> = st.fixed.iter().map(|&j| qp.x_lo[j]).collect();
        let solution = ops.solution(
            qp,
            &x,
            &y,
            &items,
            &p,
            last.solution.iterations,
            last.solution.projected,
        );
        Ok(Tangent {
            solution,
            primal_violation: primal,
            dual_violation: dual,
        })
    }
}

/// The KKT's primal block at Σ of the kept rows `sig` (0 on equalities),
/// but for the bounded variables' Σ: H's blocks plus the condensed rows'
/// A_Iᵀ Σ A_I (`cond`: each of `Structure::cond`'s products a_p a_q).
fn assemble_kkt(st: &Structure, hblk: &[f64], cond: &[f64], sig: &[f64], vals: &mut [f64]) {
    vals[..hblk.len()].copy_from_slice(hblk);
    vals[st.cross_at..st.cross_end].fill(0.0);
    for (&(t, _, _, at), &aa) in st.cond.iter().zip(cond) {
        vals[at] += sig[t] * aa;
    }
}

/// μ: the mean of s z over the `n` bounded sides, at the iterate moved by
/// α along a step if one is given (absent sides have s = z = 0).
fn mean_complementarity(it: &Items, step: Option<(&Step, f64)>, n: usize) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let k = it.at.len();
    let (s_l, z_l, s_u, z_u) = (&it.s_l[..k], &it.z_l[..k], &it.s_u[..k], &it.z_u[..k]);
    let sum = match step {
        None => (0..k)
            .map(|i| s_l[i] * z_l[i] + s_u[i] * z_u[i])
            .sum::<f64>(),
        Some((d, a)) => {
            let (ds_l, dz_l, ds_u, dz_u) = (&d.s_l[..k], &d.z_l[..k], &d.s_u[..k], &d.z_u[..k]);
            (0..k)
                .map(|i| {
                    (s_l[i] + a * ds_l[i]) * (z_l[i] + a * dz_l[i])
                        + (s_u[i] + a * ds_u[i]) * (z_u[i] + a * dz_u[i])
                })
                .sum::<f64>()
        }
    };
    sum / n as f64
}

/// The largest α ≤ 1 with s + αΔs ≥ (1 − τ)s and likewise z, times τ's
/// fraction (τ = 1: to the boundary).
fn max_step(it: &Items, d: &Step, tau: f64) -> f64 {
    let mut a = 1.0f64;
    // α dv < −τ v (dv < 0, v ≥ 0) is −τ v / dv < α: the division only
    // where the bound cuts α.
    let mut limit = |v: f64, dv: f64| {
        if a * dv < -tau * v {
            a = -tau * v / dv;
        }
    };
    // Every slice cut to the items' count: no bounds check in the loop. A
    // side without a bound has v = Δv = 0, which never limits α.
    let k = it.at.len();
    let (s_l, z_l, s_u, z_u) = (&it.s_l[..k], &it.z_l[..k], &it.s_u[..k], &it.z_u[..k]);
    let (ds_l, dz_l, ds_u, dz_u) = (&d.s_l[..k], &d.z_l[..k], &d.s_u[..k], &d.z_u[..k]);
    for i in 0..k {
        limit(s_l[i], ds_l[i]);
        limit(z_l[i], dz_l[i]);
        limit(s_u[i], ds_u[i]);
        limit(z_u[i], dz_u[i]);
    }
    a
}

/// A's free block's values, in each of the structure's orders.
pub(crate) struct FreeA {
    /// In `Structure::a_free`'s order.
    pub vals: Vec<f64>,
    by_row: Vec<f64>,
    by_col: Vec<f64>,
}

impl FreeA {
    fn new(st: &Structure, a: &[(usize, usize, f64)]) -> Self {
        let vals = st.free_block(a);
        Self {
            by_row: st.by_row.values(&vals),
            by_col: st.by_col.values(&vals),
            vals,
        }
    }
}

/// Σ of `vals[i] · x[idx[i]]` over one line of a [`Compressed`].
fn line_dot(c: &Compressed, vals: &[f64], line: usize, x: &[f64]) -> f64 {
    let r = c.ptr[line]..c.ptr[line + 1];
    c.idx[r.clone()]
        .iter()
        .zip(&vals[r])
        .fold(0.0, |s, (&j, &v)| s + v * x[j])
}

/// Products with the QP's free block.
pub(crate) struct Ops<'a> {
    pub st: &'a Structure,
    pub a_free: &'a FreeA,
    pub hblk: &'a [f64],
    /// The kept rows' constant part.
    pub a_off: &'a [f64],
}

impl Ops<'_> {
    /// out = H x (H's projected free block).
    fn hx_into(&self, x: &[f64], out: &mut [f64]) {
        // Every free variable is in one component: each block's product is
        // summed on the stack and written once (MAX_COMPONENT bounds it).
        let (mut xs, mut ys) = ([0.0; MAX_COMPONENT], [0.0; MAX_COMPONENT]);
        for (c, comp) in self.st.comps.iter().enumerate() {
            let k = comp.len();
            let (xs, ys) = (&mut xs[..k], &mut ys[..k]);
            comp.iter().zip(xs.iter_mut()).for_each(|(&i, v)| *v = x[i]);
            ys.fill(0.0);
            let mut h = self.hblk[self.st.comp_at[c]..].iter();
            for li in 0..k {
                let mut acc = 0.0;
                for (lj, &hv) in (0..li).zip(h.by_ref()) {
                    acc += hv * xs[lj];
                    ys[lj] += hv * xs[li];
                }
                if let Some(&d) = h.next() {
                    ys[li] += acc + d * xs[li];
                }
            }
            comp.iter().zip(ys.iter()).for_each(|(&i, v)| out[i] = *v);
        }
    }
    /// out = A x over the kept rows, free columns only.
    fn ax_lin_into(&self, x: &[f64], out: &mut [f64]) {
        let (c, v) = (&self.st.by_row, &self.a_free.by_row);
        for (t, o) in out.iter_mut().enumerate() {
            *o = line_dot(c, v, t, x);
        }
    }
    /// out = A x with the fixed columns' part.
    fn ax_into(&self, x: &[f64], out: &mut [f64]) {
        self.ax_lin_into(x, out);
        out.iter_mut().zip(self.a_off).for_each(|(o, c)| *o += c);
    }
    fn ax(&self, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.st.rows.len()];
        self.ax_into(x, &mut out);
        out
    }
    /// out −= Aᵀ w (kept rows, free columns).
    fn sub_atw(&self, w: &[f64], out: &mut [f64]) {
        let (c, v) = (&self.st.by_col, &self.a_free.by_col);
        for (f, o) in out.iter_mut().enumerate() {
            *o -= line_dot(c, v, f, w);
        }
    }
    /// Each inequality's value, from x and A x.
    fn values_into(it: &Items, x: &[f64], ax: &[f64], out: &mut [f64]) {
        let (vars, rows) = out.split_at_mut(it.nv);
        let (v_at, r_at) = it.at.split_at(it.nv);
        vars.iter_mut().zip(v_at).for_each(|(o, &fi)| *o = x[fi]);
        rows.iter_mut().zip(r_at).for_each(|(o, &t)| *o = ax[t]);
    }
    fn values(&self, it: &Items, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; it.at.len()];
        Self::values_into(it, x, &self.ax(x), &mut out);
        out
    }

    /// The interior point's iterate as the QP's solution.
    #[allow(clippy::too_many_arguments)]
    fn solution(
        &self,
        qp: &Qp,
        x: &[f64],
        y: &[f64],
        it: &Items,
        p: &[f64],
        iterations: usize,
        projected: usize,
    ) -> Solution {
        let st = self.st;
        // An equality row's λ is −y, an inequality row's z_hi − z_lo.
        let mut lam: Vec<f64> = y.iter().map(|v| -v).collect();
        for (i, &t) in it.at[it.nv..].iter().enumerate() {
            lam[t] = it.z_u[it.nv + i] - it.z_l[it.nv + i];
        }
        let (mut z_lo, mut z_hi) = (vec![0.0; st.free.len()], vec![0.0; st.free.len()]);
        for (k, &fi) in it.at[..it.nv].iter().enumerate() {
            z_lo[fi] = it.z_l[k];
            z_hi[fi] = it.z_u[k];
        }
        let mut s = assemble(st, qp, x, p, &lam, (&z_lo, &z_hi));
        s.iterations = iterations;
        s.projected = projected;
        s
    }
}

/// The solution in the QP's own variables from the free ones', the kept
/// rows' λ and the free variables' bound multipliers (Ipopt's signs); a
/// fixed variable's multiplier is its reduced gradient (H x + q + Aᵀλ)_j,
/// split by sign.
fn assemble(
    st: &Structure,
    qp: &Qp,
    x: &[f64],
    p: &[f64],
    lam: &[f64],
    (zl, zu): (&[f64], &[f64]),
) -> Solution {
    let mut full = vec![0.0; qp.n];
    st.free.iter().zip(x).for_each(|(&j, v)| full[j] = *v);
    st.fixed.iter().zip(p).for_each(|(&j, v)| full[j] = *v);
    let mut yr = vec![0.0; qp.rows()];
    st.rows.iter().zip(lam).for_each(|(&r, l)| yr[r] = *l);
    let (mut z_lo, mut z_hi) = (vec![0.0; qp.n], vec![0.0; qp.n]);
    for (fi, &j) in st.free.iter().enumerate() {
        z_lo[j] = zl[fi];
        z_hi[j] = zu[fi];
    }
    if !st.fixed.is_empty() {
        let mut g = qp.q.clone();
        for &(r, c, v) in &qp.h {
            g[r] += v * full[c];
            if r != c {
                g[c] += v * full[r];
            }
        }
        for &(r, c, v) in &qp.a {
            g[c] += v * yr[r];
        }
        for &j in &st.fixed {
            z_lo[j] = g[j].max(0.0);
            z_hi[j] = (-g[j]).max(0.0);
        }
    }
    Solution {
        x: full,
        y: yr,
        z_lo,
        z_hi,
        iterations: 0,
        projected: 0,
    }
}
