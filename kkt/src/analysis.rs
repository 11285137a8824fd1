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
    pub(crate) li: Vec<usize>,
    /// Row k of L: columns `rc[rp[k]..rp[k + 1]]`, ascending (an order in
    /// which each column comes after every column that updates it), and
    /// where each entry sits in `li`: `rq`. The numeric factor needs no
    /// elimination-tree walk.
    pub(crate) rp: Vec<usize>,
    pub(crate) rc: Vec<usize>,
    pub(crate) rq: Vec<usize>,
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
        let Rows { li, rq, rc } = rows_of_l(&rp, rc, &lp);
        Ok(Self {
            n,
            perm,
            ap,
            ai,
            map,
            sign,
            lp,
            li,
            rp,
            rc,
            rq,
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
        let mut e: Vec<(usize, usize, usize)> = rows
            .iter()
            .zip(cols)
            .enumerate()
            .map(|(t, (&r, &c))| {
                let (a, b) = (inv[r], inv[c]);
                (a.max(b), a.min(b), t)
            })
            .chain((0..n).map(|k| (k, k, NONE)))
            .collect();
        e.sort_unstable();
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

/// L's row indices, its rows' columns sorted, and where each sits in `li`
/// ([`Analysis`]'s `li`, `rc`, `rq`).
struct Rows {
    li: Vec<usize>,
    rc: Vec<usize>,
    rq: Vec<usize>,
}

/// The structure's rows sorted, and column c's rows placed in increasing k.
fn rows_of_l(rp: &[usize], mut rc: Vec<usize>, lp: &[usize]) -> Rows {
    let n = rp.len() - 1;
    let mut li = vec![0usize; rc.len()];
    let mut rq = Vec::with_capacity(rc.len());
    let mut next = lp[..n].to_vec();
    for k in 0..n {
        let row = &mut rc[rp[k]..rp[k + 1]];
        row.sort_unstable();
        for &c in row.iter() {
            li[next[c]] = k;
            rq.push(next[c]);
            next[c] += 1;
        }
    }
    Rows { li, rc, rq }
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
