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
    inertia: Option<Inertia>,
    norm_inf: f64,
    // Workspaces.
    y: Vec<f64>,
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
            inertia: None,
            norm_inf: 0.0,
            y: vec![0.0; n],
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

    /// Sums the triplet `values` into the permuted upper triangle (duplicates
    /// add up), refusing a wrong count or a value that is not finite.
    fn load(&mut self, values: &[f64]) -> Result<(), Error> {
        let map = &self.a.map;
        if values.len() != map.len() {
            return Err(Error::Dimension {
                what: "values",
                expected: map.len(),
                got: values.len(),
            });
        }
        self.ax.iter_mut().for_each(|v| *v = 0.0);
        for (t, (&v, &pos)) in values.iter().zip(map).enumerate() {
            if !v.is_finite() {
                return Err(Error::NotFinite { entry: t, value: v });
            }
            self.ax[pos] += v;
        }
        Ok(())
    }

    /// Factors the matrix whose triplet values (in the analysis' order) are
    /// `values`, and returns its inertia.
    pub fn factor(&mut self, values: &[f64]) -> Result<Inertia, Error> {
        self.inertia = None;
        let a = Arc::clone(&self.a);
        self.load(values)?;
        if self.settings.check_residual {
            self.norm_inf = self.row_norm_inf();
        }
        let tiny = self.settings.pivot_tol;
        let eps = self.settings.static_reg;
        let mut inertia = Inertia::default();
        let Self {
            ax, lx, dinv, y, ..
        } = self;
        // Up-looking: row k of L by a sparse triangular solve with column k
        // of the upper triangle (its diagonal last), in the order of row k's
        // pattern, then the pivot d_k.
        for k in 0..a.n {
            let diag = a.ap[k + 1] - 1;
            // Zipped slices, not indices: no bounds check on li, lx and ai
            // in the loops that are the factor's time (6 % fewer
            // instructions here, 15 % in the solves; callgrind on M2's RTI).
            for (&i, &v) in a.ai[a.ap[k]..diag].iter().zip(&ax[a.ap[k]..diag]) {
                y[i] = v;
            }
            let mut d = ax[diag] + a.sign[k] * eps;
            let row = a.rp[k]..a.rp[k + 1];
            for (&c, &at) in a.rc[row.clone()].iter().zip(&a.rq[row]) {
                let yc = std::mem::take(&mut y[c]);
                let col = a.lp[c]..at;
                for (&i, &l) in a.li[col.clone()].iter().zip(&lx[col]) {
                    y[i] -= l * yc;
                }
                let l = yc * dinv[c];
                lx[at] = l;
                d -= yc * l;
            }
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
                let s = if a.sign[k] < 0.0 { -1.0 } else { 1.0 };
                d = s * tiny.max(eps).max(f64::MIN_POSITIVE);
            } else if d > 0.0 {
                inertia.positive += 1;
            } else {
                inertia.negative += 1;
            }
            dinv[k] = 1.0 / d;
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

    /// x ← L⁻ᵀ D⁻¹ L⁻¹ x (permuted order).
    fn ldl_solve(&self, x: &mut [f64]) {
        let a = &self.a;
        for i in 0..a.n {
            let xi = x[i];
            let col = a.lp[i]..a.lp[i + 1];
            for (&r, &l) in a.li[col.clone()].iter().zip(&self.lx[col]) {
                x[r] -= l * xi;
            }
        }
        for (xi, d) in x.iter_mut().zip(&self.dinv) {
            *xi *= d;
        }
        for i in (0..a.n).rev() {
            let col = a.lp[i]..a.lp[i + 1];
            let s = a.li[col.clone()]
                .iter()
                .zip(&self.lx[col])
                .fold(x[i], |s, (&r, &l)| s - l * x[r]);
            x[i] = s;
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
