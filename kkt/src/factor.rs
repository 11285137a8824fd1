//! The numeric phase: LDLᵀ of the regularised matrix, inertia, solves with
//! iterative refinement against the unregularised matrix.
use crate::analysis::Analysis;
use crate::{Error, Settings};
use std::sync::Arc;

/// Signs of the eigenvalues, read off D.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Inertia {
    pub positive: usize,
    pub negative: usize,
    /// Pivots at or below the tolerance (the matrix is taken as singular).
    pub zero: usize,
}

/// How a solve's refinement went.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Refinement {
    pub steps: usize,
    /// ‖b − Ax‖∞ / (‖A‖∞‖x‖∞ + ‖b‖∞) of the returned x (NaN without
    /// [`Settings::check_residual`](crate::Settings::check_residual)).
    pub residual: f64,
}

/// A factorization of one matrix of an [`Analysis`]'s pattern, with its own
/// storage (reused across refactorizations).
#[derive(Debug, Clone)]
pub struct Factor {
    a: Arc<Analysis>,
    settings: Settings,
    /// Permuted upper values of A (unregularised).
    ax: Vec<f64>,
    lx: Vec<f64>,
    dinv: Vec<f64>,
    /// The numeric phase's values: pivots, then L's entries unscaled
    /// ([`Analysis`]'s `wmap`).
    w: Vec<f64>,
    inertia: Option<Inertia>,
    norm_inf: f64,
    // Workspaces.
    x: Vec<f64>,
    r: Vec<f64>,
    dx: Vec<f64>,
}

impl Factor {
    pub fn new(analysis: Arc<Analysis>, settings: Settings) -> Result<Self, Error> {
        settings.validate()?;
        let n = analysis.n;
        let nl = analysis.factor_nonzeros();
        Ok(Self {
            ax: vec![0.0; analysis.ai.len()],
            lx: vec![0.0; nl],
            dinv: vec![0.0; n],
            w: vec![0.0; n + nl],
            inertia: None,
            norm_inf: 0.0,
            x: vec![0.0; n],
            r: vec![0.0; n],
            dx: vec![0.0; n],
            a: analysis,
            settings,
        })
    }

    pub fn analysis(&self) -> &Arc<Analysis> {
        &self.a
    }

    /// Sums the triplet `values` (checked by [`Self::factor`]) into the
    /// permuted upper triangle, duplicates adding up: the matrix the
    /// refinement's residuals are taken against.
    fn load(&mut self, values: &[f64]) {
        self.ax.iter_mut().for_each(|v| *v = 0.0);
        for (&v, &pos) in values.iter().zip(&self.a.map) {
            self.ax[pos] += v;
        }
    }

    /// Factors the matrix whose triplet values (in the analysis' order) are
    /// `values`, and returns its inertia.
    pub fn factor(&mut self, values: &[f64]) -> Result<Inertia, Error> {
        self.inertia = None;
        let a = Arc::clone(&self.a);
        if values.len() != a.wmap.len() {
            return Err(Error::Dimension {
                what: "values",
                expected: a.wmap.len(),
                got: values.len(),
            });
        }
        let n = a.n;
        self.w.fill(0.0);
        for (t, (&v, &at)) in values.iter().zip(&a.wmap).enumerate() {
            if !v.is_finite() {
                return Err(Error::NotFinite { entry: t, value: v });
            }
            self.w[at as usize] += v;
        }
        if self.settings.check_residual {
            self.load(values);
            self.norm_inf = self.row_norm_inf();
        }
        let w = &mut self.w;
        let tiny = self.settings.pivot_tol;
        let eps = self.settings.static_reg;
        let mut inertia = Inertia::default();
        // Right-looking, column by column: the pivot, the column scaled by
        // it, then its updates of the columns to its right.
        for j in 0..n {
            let mut d = w[j] + a.sign[j] * eps;
            if !d.is_finite() {
                return Err(Error::NotFinite {
                    entry: usize::MAX,
                    value: d,
                });
            }
            if d.abs() <= tiny {
                inertia.zero += 1;
                // Go on with a pivot of the expected sign so that the
                // factor stays usable (the caller learns it is singular).
                let s = if a.sign[j] < 0.0 { -1.0 } else { 1.0 };
                d = s * tiny.max(eps).max(f64::MIN_POSITIVE);
            } else if d > 0.0 {
                inertia.positive += 1;
            } else {
                inertia.negative += 1;
            }
            let dinv = 1.0 / d;
            self.dinv[j] = dinv;
            let col = a.lp[j]..a.lp[j + 1];
            for (l, &v) in self.lx[col.clone()]
                .iter_mut()
                .zip(&w[n + col.start..n + col.end])
            {
                *l = v * dinv;
            }
            for &[t, p, q] in &a.updates[a.up[j]..a.up[j + 1]] {
                w[t as usize] -= self.lx[p as usize] * w[n + q as usize];
            }
        }
        self.inertia = Some(inertia);
        Ok(inertia)
    }

    /// The last factorization's inertia.
    pub fn inertia(&self) -> Option<Inertia> {
        self.inertia
    }

    /// Solves A x = b in place (`rhs` holds b, then x), refining against A.
    pub fn solve(&mut self, rhs: &mut [f64]) -> Result<Refinement, Error> {
        let n = self.a.n;
        if self.inertia.is_none() {
            return Err(Error::NotFactored);
        }
        if rhs.len() != n {
            return Err(Error::Dimension {
                what: "rhs",
                expected: n,
                got: rhs.len(),
            });
        }
        if let Some(i) = rhs.iter().position(|v| !v.is_finite()) {
            return Err(Error::RhsNotFinite(i));
        }
        let a = Arc::clone(&self.a);
        let b_norm = rhs.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        // x = P b, then the triangular solves, all in the permuted order.
        let mut x = std::mem::take(&mut self.x);
        let mut r = std::mem::take(&mut self.r);
        let mut dx = std::mem::take(&mut self.dx);
        for (k, &i) in a.perm.iter().enumerate() {
            x[k] = rhs[i];
        }
        self.ldl_solve(&mut x);
        let mut out = Refinement {
            steps: 0,
            residual: f64::NAN,
        };
        let mut best = f64::INFINITY;
        let checks = if self.settings.check_residual {
            self.settings.max_refine + 1
        } else {
            0
        };
        for step in 0..checks {
            // r = P b − (P A Pᵀ) x
            for (k, &i) in a.perm.iter().enumerate() {
                r[k] = rhs[i];
            }
            self.sub_mul(&x, &mut r);
            let x_norm = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let denom = self.norm_inf * x_norm + b_norm;
            let res = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let rel = if denom > 0.0 { res / denom } else { res };
            if !rel.is_finite() || rel >= best {
                // No longer improving: keep the previous iterate.
                if step > 0 {
                    for k in 0..n {
                        x[k] -= dx[k];
                    }
                }
                break;
            }
            best = rel;
            out = Refinement {
                steps: step,
                residual: rel,
            };
            if rel <= self.settings.refine_tol || step + 1 == checks {
                break;
            }
            dx.copy_from_slice(&r);
            self.ldl_solve(&mut dx);
            for k in 0..n {
                x[k] += dx[k];
            }
        }
        for (k, &i) in a.perm.iter().enumerate() {
            rhs[i] = x[k];
        }
        self.x = x;
        self.r = r;
        self.dx = dx;
        Ok(out)
    }

    /// x ← L⁻ᵀ D⁻¹ L⁻¹ x (permuted order), each triangle in one pass over
    /// L's entries: forwards, x_c is final when its column's entries come
    /// (every entry of row c lies in an earlier column); backwards, likewise
    /// x_r.
    fn ldl_solve(&self, x: &mut [f64]) {
        let a = &self.a;
        let entries = || a.li.iter().zip(&a.lcol).zip(&self.lx);
        for ((&r, &c), &l) in entries() {
            x[r as usize] -= l * x[c as usize];
        }
        for (xi, d) in x.iter_mut().zip(&self.dinv) {
            *xi *= d;
        }
        for ((&r, &c), &l) in entries().rev() {
            x[c as usize] -= l * x[r as usize];
        }
    }

    /// r ← r − A x with A the symmetric matrix of the upper values.
    fn sub_mul(&self, x: &[f64], r: &mut [f64]) {
        let a = &self.a;
        for j in 0..a.n {
            for p in a.ap[j]..a.ap[j + 1] {
                let i = a.ai[p];
                let v = self.ax[p];
                r[i] -= v * x[j];
                if i != j {
                    r[j] -= v * x[i];
                }
            }
        }
    }

    /// ‖A‖∞ (the refinement's scale), summed in the `r` workspace.
    fn row_norm_inf(&mut self) -> f64 {
        let a = &self.a;
        let rows = &mut self.r;
        rows.fill(0.0);
        for j in 0..a.n {
            for p in a.ap[j]..a.ap[j + 1] {
                let i = a.ai[p];
                let v = self.ax[p].abs();
                rows[i] += v;
                if i != j {
                    rows[j] += v;
                }
            }
        }
        rows.iter().fold(0.0, |m, &v| m.max(v))
    }
}
