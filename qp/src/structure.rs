//! What a QP's structure fixes: which variables are free, which rows are
//! equalities or inequalities, H's components, the KKT pattern and its
//! ordering. Built once and reused while the structure stays the same.
use crate::{Error, Qp, INFINITY};
use kkt::Analysis;
use std::sync::Arc;

/// A row or a variable's bounds: none, lower, upper, both, or fixed.
fn class(lo: f64, hi: f64) -> u8 {
    if lo == hi {
        4
    } else {
        u8::from(lo > -INFINITY) | (u8::from(hi < INFINITY) << 1)
    }
}

pub(crate) const FIXED: u8 = 4;

/// The largest component of H's free block the solver projects (dense).
pub const MAX_COMPONENT: usize = 64;

pub(crate) struct Structure {
    h_pat: Vec<(usize, usize)>,
    a_pat: Vec<(usize, usize)>,
    pub var_class: Vec<u8>,
    pub row_class: Vec<u8>,
    /// Free variables.
    pub free: Vec<usize>,
    pub fixed: Vec<usize>,
    /// Kept rows (bounded on some side), in order; `row_of[r]` likewise.
    pub rows: Vec<usize>,
    pub row_of: Vec<Option<usize>>,
    /// Components of H's free block (free indices); every free variable is
    /// in one. Component c's dense lower triangle starts at `comp_at[c]` in
    /// the KKT values, row by row.
    pub comps: Vec<Vec<usize>>,
    pub comp_at: Vec<usize>,
    /// (component, local row, local col) of each free diagonal.
    pub diag_of: Vec<(usize, usize)>,
    /// Per H triplet: where it lands (component and local row, col), or
    /// the free and fixed indices when it couples a free to a fixed one.
    pub h_place: Vec<HPlace>,
    /// KKT value index of A triplet t when its row is a kept equality and
    /// its column free.
    pub a_kkt: Vec<Option<usize>>,
    /// (kept row, free column, A triplet) of A's free block.
    pub a_free: Vec<(usize, usize, usize)>,
    /// The same block compressed by kept row (for A x) and by free column
    /// (for Aᵀw): each product sums into a register. Over the triplets,
    /// each entry's read-modify-write waited on the one before it in the
    /// same row; those two stores were the step's hottest instructions
    /// under `perf` on M2's RTI steps.
    pub by_row: Compressed,
    pub by_col: Compressed,
    /// The kept equality rows (kept-row numbers), in order: the KKT's rows
    /// after the free variables'.
    pub eq: Vec<usize>,
    /// The inequality rows condensed into the primal block: (kept row,
    /// entries p and q of `a_free`, KKT value index) of each product
    /// σ a_p a_q that lands in it (ordered pairs with column p ≥ column q,
    /// so that duplicates sum as they should).
    pub cond: Vec<(usize, usize, usize, usize)>,
    /// KKT values from here to `cross_end` are primal-block entries that only
    /// the condensation fills (pairs across H's components).
    pub cross_at: usize,
    pub cross_end: usize,
    pub analysis: Arc<Analysis>,
    pub kkt_len: usize,
}

/// A sparse matrix's entries grouped by one index (its "lines"): line i's
/// entries are `ptr[i]..ptr[i + 1]`, each with the other index `idx` and
/// its place `src` in `a_free` (where its value comes from).
pub(crate) struct Compressed {
    pub ptr: Vec<usize>,
    pub idx: Vec<usize>,
    pub src: Vec<usize>,
}

impl Compressed {
    /// Groups `entries` (line, other index) by line, keeping their order
    /// within a line.
    fn new(lines: usize, entries: impl Iterator<Item = (usize, usize)> + Clone) -> Self {
        let mut ptr = vec![0; lines + 1];
        entries.clone().for_each(|(l, _)| ptr[l + 1] += 1);
        (0..lines).for_each(|l| ptr[l + 1] += ptr[l]);
        let nnz = ptr[lines];
        let (mut idx, mut src, mut next) = (vec![0; nnz], vec![0; nnz], ptr.clone());
        for (p, (l, o)) in entries.enumerate() {
            idx[next[l]] = o;
            src[next[l]] = p;
            next[l] += 1;
        }
        Self { ptr, idx, src }
    }

    /// The values in this order, from `a_free`'s.
    pub fn values(&self, free: &[f64]) -> Vec<f64> {
        self.src.iter().map(|&p| free[p]).collect()
    }
}

#[derive(Clone, Copy)]
pub(crate) enum HPlace {
    Block { comp: usize, i: usize, j: usize },
    Fixed { free: usize, fixed: usize },
    None,
}

impl Structure {
    /// The values of A's free block, in `a_free`'s order, from `a`'s.
    pub fn free_block(&self, a: &[(usize, usize, f64)]) -> Vec<f64> {
        self.a_free.iter().map(|&(_, _, k)| a[k].2).collect()
    }

    pub fn matches(&self, qp: &Qp) -> bool {
        self.h_pat.len() == qp.h.len()
            && self.a_pat.len() == qp.a.len()
            && self.h_pat.iter().zip(&qp.h).all(|(p, t)| *p == (t.0, t.1))
            && self.a_pat.iter().zip(&qp.a).all(|(p, t)| *p == (t.0, t.1))
            && self
                .var_class
                .iter()
                .zip(qp.x_lo.iter().zip(&qp.x_hi))
                .all(|(c, (l, h))| *c == class(*l, *h))
            && self
                .row_class
                .iter()
                .zip(qp.a_lo.iter().zip(&qp.a_hi))
                .all(|(c, (l, h))| *c == class(*l, *h))
    }

    pub fn new(qp: &Qp) -> Result<Self, Error> {
        let (n, m) = (qp.n, qp.rows());
        let var_class: Vec<u8> = (0..n).map(|j| class(qp.x_lo[j], qp.x_hi[j])).collect();
        let row_class: Vec<u8> = (0..m).map(|r| class(qp.a_lo[r], qp.a_hi[r])).collect();
        let mut free_of = vec![None; n];
        let (mut free, mut fixed) = (Vec::new(), Vec::new());
        for j in 0..n {
            if var_class[j] == FIXED {
                fixed.push(j);
            } else {
                free_of[j] = Some(free.len());
                free.push(j);
            }
        }
        let mut row_of = vec![None; m];
        let mut rows = Vec::new();
        for r in 0..m {
            if row_class[r] != 0 {
                row_of[r] = Some(rows.len());
                rows.push(r);
            }
        }
        let nf = free.len();
        // Components of H's free block by union-find.
        let mut parent: Vec<usize> = (0..nf).collect();
        fn root(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        for &(r, c, _) in &qp.h {
            if let (Some(a), Some(b)) = (free_of[r], free_of[c]) {
                let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
        let mut comp_id = vec![usize::MAX; nf];
        let mut comps: Vec<Vec<usize>> = Vec::new();
        let mut diag_of = vec![(0, 0); nf];
        for i in 0..nf {
            let r = root(&mut parent, i);
            if comp_id[r] == usize::MAX {
                comp_id[r] = comps.len();
                comps.push(Vec::new());
            }
            let c = comp_id[r];
            diag_of[i] = (c, comps[c].len());
            comps[c].push(i);
        }
        if let Some(c) = comps.iter().find(|c| c.len() > MAX_COMPONENT) {
            return Err(Error::Component(c.len()));
        }
        let (mut kr, mut kc) = (Vec::new(), Vec::new());
        let mut comp_at = Vec::with_capacity(comps.len());
        for comp in &comps {
            comp_at.push(kr.len());
            for (li, &i) in comp.iter().enumerate() {
                for &j in &comp[..=li] {
                    kr.push(i);
                    kc.push(j);
                }
            }
        }
        let h_place =
            qp.h.iter()
                .map(|&(r, c, _)| match (free_of[r], free_of[c]) {
                    (Some(a), Some(b)) => {
                        let ((ca, ia), (_, ib)) = (diag_of[a], diag_of[b]);
                        HPlace::Block {
                            comp: ca,
                            i: ia.max(ib),
                            j: ia.min(ib),
                        }
                    }
                    (Some(free), None) => HPlace::Fixed { free, fixed: c },
                    (None, Some(free)) => HPlace::Fixed { free, fixed: r },
                    (None, None) => HPlace::None,
                })
                .collect();
        let a_free: Vec<(usize, usize, usize)> =
            qp.a.iter()
                .enumerate()
                .filter_map(|(k, &(r, c, _))| Some((row_of[r]?, free_of[c]?, k)))
                .collect();
        // The inequality rows' products σ a_p a_q: inside a component they
        // land on its block, across two they get an entry of their own.
        let is_eq = |t: usize| row_class[rows[t]] == FIXED;
        let mut of_row: Vec<Vec<usize>> = vec![Vec::new(); rows.len()];
        for (p, &(t, _, _)) in a_free.iter().enumerate() {
            if !is_eq(t) {
                of_row[t].push(p);
            }
        }
        let cross_at = kr.len();
        let mut cross = std::collections::HashMap::new();
        let mut cond = Vec::new();
        for (t, entries) in of_row.iter().enumerate() {
            for &p in entries {
                for &q in entries {
                    let (fp, fq) = (a_free[p].1, a_free[q].1);
                    if fp < fq {
                        continue;
                    }
                    let ((cp, ip), (cq, iq)) = (diag_of[fp], diag_of[fq]);
                    let at = if cp == cq {
                        let (i, j) = (ip.max(iq), ip.min(iq));
                        comp_at[cp] + i * (i + 1) / 2 + j
                    } else {
                        *cross.entry((fp, fq)).or_insert_with(|| {
                            kr.push(fp);
                            kc.push(fq);
                            kr.len() - 1
                        })
                    };
                    cond.push((t, p, q, at));
                }
            }
        }
        let cross_end = kr.len();
        let eq: Vec<usize> = (0..rows.len()).filter(|&t| is_eq(t)).collect();
        let mut eq_of = vec![None; rows.len()];
        eq.iter().enumerate().for_each(|(e, &t)| eq_of[t] = Some(e));
        let a_kkt =
            qp.a.iter()
                .map(
                    |&(r, c, _)| match (row_of[r].and_then(|t| eq_of[t]), free_of[c]) {
                        (Some(e), Some(f)) => {
                            kr.push(nf + e);
                            kc.push(f);
                            Some(kr.len() - 1)
                        }
                        _ => None,
                    },
                )
                .collect();
        // The equality rows' diagonals (0, regularised in the factor).
        for e in 0..eq.len() {
            kr.push(nf + e);
            kc.push(nf + e);
        }
        let mut signs = vec![1i8; nf];
        signs.resize(nf + eq.len(), -1);
        let analysis = Arc::new(Analysis::new(nf + eq.len(), &kr, &kc, &signs)?);
        let by_row = Compressed::new(rows.len(), a_free.iter().map(|&(t, f, _)| (t, f)));
        let by_col = Compressed::new(nf, a_free.iter().map(|&(t, f, _)| (f, t)));
        Ok(Self {
            h_pat: qp.h.iter().map(|t| (t.0, t.1)).collect(),
            a_pat: qp.a.iter().map(|t| (t.0, t.1)).collect(),
            var_class,
            row_class,
            free,
            fixed,
            rows,
            row_of,
            comps,
            comp_at,
            diag_of,
            h_place,
            a_kkt,
            a_free,
            by_row,
            by_col,
            eq,
            cond,
            cross_at,
            cross_end,
            analysis,
            kkt_len: kr.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::Compressed;

    /// Entries (row, col) of [[1, 0, 2], [0, 3, 0], [4, 0, 5]] in an order
    /// that is neither row- nor column-major: each line lists its entries
    /// in their order, each with its other index and its place.
    #[test]
    fn entries_grouped_by_line_keep_their_order() {
        let entries = [(2, 2), (0, 0), (1, 1), (2, 0), (0, 2)];
        let rows = Compressed::new(3, entries.iter().copied());
        assert_eq!(rows.ptr, [0, 2, 3, 5]);
        assert_eq!(rows.idx, [0, 2, 1, 2, 0]);
        assert_eq!(rows.src, [1, 4, 2, 0, 3]);
        let cols = Compressed::new(3, entries.iter().map(|&(r, c)| (c, r)));
        assert_eq!(cols.ptr, [0, 2, 3, 5]);
        assert_eq!(cols.idx, [0, 2, 1, 2, 0]);
        assert_eq!(cols.src, [1, 3, 2, 0, 4]);
        let vals = [5.0, 1.0, 3.0, 4.0, 2.0];
        assert_eq!(rows.values(&vals), [1.0, 2.0, 3.0, 5.0, 4.0]);
    }
}
