//! The symbolic phase: ordering, elimination tree, factor structure.
use crate::Error;

/// "No parent" in the elimination tree.
pub(crate) const NONE: usize = usize::MAX;

/// Which symmetric ordering the analysis chose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ordering {
    Natural,
    Amd,
}

/// The structure of one KKT pattern, shared by every factorization of it.
///
/// Columns are in the permuted order: column `k` is original row `perm[k]`.
/// The permuted matrix is held as its upper triangle in CSC with every
/// diagonal present (last in its column).
#[derive(Debug, Clone)]
pub struct Analysis {
    pub(crate) n: usize,
    pub(crate) perm: Vec<usize>,
    pub(crate) ap: Vec<usize>,
    pub(crate) ai: Vec<usize>,
    /// Triplet t adds into entry `map[t]`.
    pub(crate) map: Vec<usize>,
    /// σ_k ∈ {−1, 0, +1} of permuted column k.
    pub(crate) sign: Vec<f64>,
    /// Column pointers of L (strictly lower part) and each column's rows,
    /// ascending.
    pub(crate) lp: Vec<usize>,
    /// 32 bits: the factor's and the solves' inner loops read one index
    /// per entry of L.
    pub(crate) li: Vec<u32>,
    /// The column of each entry of L (the solves run over L's entries in
    /// one flat loop: its columns hold 2 to 3 entries on our KKT systems,
    /// and a loop per column cost more than the arithmetic).
    pub(crate) lcol: Vec<u32>,
    /// The numeric factor works in one array `w` of n + nnz(L) values: D's
    /// pivots, then L's entries before their scaling. Triplet t adds into
    /// `w[wmap[t]]`.
    pub(crate) wmap: Vec<u32>,
    /// Column j's Schur-complement updates `updates[up[j]..up[j + 1]]`:
    /// `[target, p, q]` is `w[target] −= L_p · w[n + q]`, for each pair of
    /// the column's entries p ≥ q (the target is the pivot of q's row when
    /// p = q, else L's entry (row p, row q)): the factor's loops are flat,
    /// with no tree walk and no search.
    pub(crate) up: Vec<usize>,
    pub(crate) updates: Vec<[u32; 3]>,
    pub(crate) ordering: Ordering,
}

impl Analysis {
    /// Analyses the `n`×`n` symmetric pattern given by 0-based triplets
    /// `(rows[t], cols[t])` (any triangle; duplicates are summed). `signs[i]`
    /// is +1 for a primal row, −1 for a constraint row, 0 for no
    /// regularisation (length n).
    pub fn new(n: usize, rows: &[usize], cols: &[usize], signs: &[i8]) -> Result<Self, Error> {
        if cols.len() != rows.len() {
            return Err(Error::Dimension {
                what: "cols",
                expected: rows.len(),
                got: cols.len(),
            });
        }
        if signs.len() != n {
            return Err(Error::Dimension {
                what: "signs",
                expected: n,
                got: signs.len(),
            });
        }
        for (t, (&r, &c)) in rows.iter().zip(cols).enumerate() {
            if r >= n || c >= n {
                return Err(Error::IndexOutOfRange {
                    entry: t,
                    row: r,
                    col: c,
                    n,
                });
            }
        }
        let identity: Vec<usize> = (0..n).collect();
        let natural = Structure::new(n, rows, cols, &identity);
        let natural_fill = natural.fill();
        let amd_perm = amd_order(n, &natural)?;
        let amd = Structure::new(n, rows, cols, &amd_perm);
        let (s, perm, ordering) = if amd.fill() < natural_fill {
            (amd, amd_perm, Ordering::Amd)
        } else {
            (natural, identity, Ordering::Natural)
        };
        // Only the chosen ordering's rows (the other's fill may be large).
        let mut pattern = RowPattern {
            rp: vec![0],
            rc: Vec::new(),
        };
        elimination_tree(n, &s.ap, &s.ai, Some(&mut pattern));
        let Structure { ap, ai, map, lnz } = s;
        let RowPattern { rp, rc } = pattern;
        let mut lp = Vec::with_capacity(n + 1);
        lp.push(0usize);
        for &c in &lnz {
            let next = lp[lp.len() - 1] + c;
            lp.push(next);
        }
        let sign = perm.iter().map(|&i| f64::from(signs[i].signum())).collect();
        // The work array's n + nnz(L) entries are indexed in 32 bits.
        if u32::try_from(n + lp[n]).is_err() {
            return Err(Error::TooLarge(lp[n]));
        }
        let li = rows_of_l(&rp, rc, &lp);
        let lcol = (0..n)
            .flat_map(|j| std::iter::repeat_n(j as u32, lp[j + 1] - lp[j]))
            .collect();
        let find = |r: usize, s: usize| -> Result<u32, Error> {
            let col = &li[lp[s]..lp[s + 1]];
            col.binary_search(&(r as u32))
                .map(|k| (n + lp[s] + k) as u32)
                .map_err(|_| Error::Symbolic(format!("L has no entry ({r}, {s})")))
        };
        // The upper CSC's entries in the work array: a diagonal at its
        // column, (i, c) with i < c at L's entry (c, i).
        let mut at_csc = vec![0u32; ai.len()];
        for c in 0..n {
            for q in ap[c]..ap[c + 1] {
                at_csc[q] = if ai[q] == c {
                    c as u32
                } else {
                    find(c, ai[q])?
                };
            }
        }
        let wmap = map.iter().map(|&q| at_csc[q]).collect();
        let (mut up, mut updates) = (Vec::with_capacity(n + 1), Vec::new());
        up.push(0);
        for j in 0..n {
            let col = lp[j]..lp[j + 1];
            for q in col.clone() {
                for p in q..col.end {
                    let (r, s) = (li[p] as usize, li[q] as usize);
                    let target = if p == q { s as u32 } else { find(r, s)? };
                    updates.push([target, p as u32, q as u32]);
                }
            }
            up.push(updates.len());
        }
        Ok(Self {
            n,
            perm,
            ap,
            ai,
            map,
            sign,
            lp,
            li,
            lcol,
            wmap,
            up,
            updates,
            ordering,
        })
    }

    pub fn dim(&self) -> usize {
        self.n
    }
    /// Number of triplets the values must come in.
    pub fn entries(&self) -> usize {
        self.map.len()
    }
    /// Non-zeros of the strictly lower factor L.
    pub fn factor_nonzeros(&self) -> usize {
        self.lp[self.n]
    }
    pub fn ordering(&self) -> Ordering {
        self.ordering
    }
}

/// The permuted upper CSC of the pattern and its elimination tree.
struct Structure {
    ap: Vec<usize>,
    ai: Vec<usize>,
    map: Vec<usize>,
    lnz: Vec<usize>,
}

impl Structure {
    /// `perm[k]` is the original index of new index k.
    fn new(n: usize, rows: &[usize], cols: &[usize], perm: &[usize]) -> Self {
        let mut inv = vec![0usize; n];
        for (k, &i) in perm.iter().enumerate() {
            inv[i] = k;
        }
        // (column, row, triplet) in the permuted upper triangle, plus every
        // diagonal (triplet index NONE), sorted so that each column's rows
        // ascend and its diagonal comes last.
        let e: Vec<(usize, usize, usize)> = rows
            .iter()
            .zip(cols)
            .enumerate()
            .map(|(t, (&r, &c))| {
                let (a, b) = (inv[r], inv[c]);
                (a.max(b), a.min(b), t)
            })
            .chain((0..n).map(|k| (k, k, NONE)))
            .collect();
        let e = by_key(&by_key(&e, n, |x| x.1), n, |x| x.0);
        let mut ap = vec![0usize; n + 1];
        let mut ai = Vec::with_capacity(e.len());
        let mut map = vec![0usize; rows.len()];
        let mut last: Option<(usize, usize)> = None;
        for &(c, r, t) in &e {
            if last != Some((c, r)) {
                ai.push(r);
                ap[c + 1] = ai.len();
                last = Some((c, r));
            }
            let pos = ai.len() - 1;
            if t != NONE {
                map[t] = pos;
            }
        }
        for c in 0..n {
            ap[c + 1] = ap[c + 1].max(ap[c]);
        }
        let lnz = elimination_tree(n, &ap, &ai, None);
        Self { ap, ai, map, lnz }
    }

    fn fill(&self) -> usize {
        self.lnz.iter().sum()
    }
}

/// `e` stably sorted by `key` (< n): one counting pass, linear in `e`. By
/// row, then by column: (column, row) order with equal entries as they came
/// (the triplets in order, then the diagonal), as a sort of the tuples
/// gives, without its n log n comparisons (half of the analysis' time on R1).
fn by_key<T: Copy>(e: &[T], n: usize, key: impl Fn(&T) -> usize) -> Vec<T> {
    let mut at = vec![0usize; n + 1];
    for x in e {
        at[key(x) + 1] += 1;
    }
    for k in 0..n {
        at[k + 1] += at[k];
    }
    let mut out = e.to_vec();
    for x in e {
        let k = key(x);
        out[at[k]] = *x;
        at[k] += 1;
    }
    out
}

/// Row j of L: columns `rc[rp[j]..rp[j + 1]]`, unordered.
struct RowPattern {
    rp: Vec<usize>,
    rc: Vec<usize>,
}

/// The column counts of L of an upper CSC matrix, and, given `rows`, its
/// rows' columns (Liu's algorithm, as in QDLDL: row j's columns are the
/// elimination tree's reach from column j's entries).
fn elimination_tree(
    n: usize,
    ap: &[usize],
    ai: &[usize],
    mut rows: Option<&mut RowPattern>,
) -> Vec<usize> {
    let mut etree = vec![NONE; n];
    let mut lnz = vec![0usize; n];
    let mut mark = vec![NONE; n];
    for j in 0..n {
        mark[j] = j;
        for &r in &ai[ap[j]..ap[j + 1]] {
            let mut i = r;
            while mark[i] != j {
                if etree[i] == NONE {
                    etree[i] = j;
                }
                lnz[i] += 1;
                if let Some(rows) = rows.as_deref_mut() {
                    rows.rc.push(i);
                }
                mark[i] = j;
                i = etree[i];
            }
        }
        if let Some(rows) = rows.as_deref_mut() {
            rows.rp.push(rows.rc.len());
        }
    }
    lnz
}

/// L's row indices, each column's ascending: row k's columns (the
/// elimination tree's reach) put k into each of them in increasing k.
fn rows_of_l(rp: &[usize], rc: Vec<usize>, lp: &[usize]) -> Vec<u32> {
    let n = rp.len() - 1;
    let mut li = vec![0u32; rc.len()];
    let mut next = lp[..n].to_vec();
    for k in 0..n {
        for &c in &rc[rp[k]..rp[k + 1]] {
            li[next[c]] = k as u32;
            next[c] += 1;
        }
    }
    li
}

/// AMD on the pattern (the natural structure's upper CSC is a valid input:
/// AMD orders A + Aᵀ and ignores the diagonal).
fn amd_order(n: usize, natural: &Structure) -> Result<Vec<usize>, Error> {
    if n == 0 {
        return Ok(Vec::new());
    }
    let (p, _, _) = amd::order::<usize>(n, &natural.ap, &natural.ai, &amd::Control::default())
        .map_err(|s| Error::Ordering(format!("{s:?}")))?;
    if p.len() != n {
        return Err(Error::Ordering(format!(
            "permutation of length {}",
            p.len()
        )));
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::{by_key, NONE};

    /// The two counting passes order entries as a sort of the tuples does
    /// (column, then row, then triplet index with NONE last), duplicates
    /// and all.
    #[test]
    fn counting_passes_order_entries_as_sorting_the_tuples() {
        let n = 37;
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = |m: usize| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % m as u64) as usize
        };
        let mut e: Vec<(usize, usize, usize)> = (0..500)
            .map(|t| {
                let (a, b) = (next(n), next(n));
                (a.max(b), a.min(b), t)
            })
            .collect();
        // Repeated positions, and the diagonals after the triplets.
        let again: Vec<_> = e[..100].iter().map(|&(c, r, t)| (c, r, 500 + t)).collect();
        e.extend(again);
        e.extend((0..n).map(|k| (k, k, NONE)));
        let mut want = e.clone();
        want.sort_unstable();
        assert_eq!(by_key(&by_key(&e, n, |x| x.1), n, |x| x.0), want);
    }
}
