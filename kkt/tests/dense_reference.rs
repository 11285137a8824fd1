//! The sparse LDLᵀ against dense references: solutions against Gaussian
//! elimination with partial pivoting, inertia against the eigenvalues of a
//! cyclic Jacobi method (two independent formulations).
#![allow(clippy::needless_range_loop)] // dense index arithmetic reads best as loops
use kkt::{Analysis, Factor, Inertia, Settings};
use std::sync::Arc;

/// A small deterministic generator.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn below(&mut self, n: usize) -> usize {
        ((self.next() * n as f64) as usize).min(n - 1)
    }
}

/// A KKT-shaped matrix [H Jᵀ; J −δI] as triplets (some duplicated, some in
/// the upper and some in the lower triangle) and as a dense matrix.
struct Kkt {
    n: usize,
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    signs: Vec<i8>,
    dense: Vec<Vec<f64>>,
}

fn kkt(rng: &mut Rng, nx: usize, m: usize, h_shift: f64, delta: f64) -> Kkt {
    let n = nx + m;
    let mut k = Kkt {
        n,
        rows: vec![],
        cols: vec![],
        vals: vec![],
        signs: (0..n).map(|i| if i < nx { 1 } else { -1 }).collect(),
        dense: vec![vec![0.0; n]; n],
    };
    let add = |k: &mut Kkt, r: usize, c: usize, v: f64, rng: &mut Rng| {
        // Either triangle; split some entries into two duplicates.
        let (r2, c2) = if rng.next() < 0.5 { (r, c) } else { (c, r) };
        if rng.next() < 0.2 {
            k.rows.extend([r2, r2]);
            k.cols.extend([c2, c2]);
            k.vals.extend([0.25 * v, 0.75 * v]);
        } else {
            k.rows.push(r2);
            k.cols.push(c2);
            k.vals.push(v);
        }
        k.dense[r][c] += v;
        if r != c {
            k.dense[c][r] += v;
        }
    };
    for i in 0..nx {
        let d = rng.uniform(0.5, 3.0) + h_shift;
        add(&mut k, i, i, d, rng);
        for _ in 0..2 {
            let j = rng.below(nx);
            if j != i {
                add(&mut k, i, j, rng.uniform(-1.0, 1.0), rng);
            }
        }
    }
    for c in 0..m {
        // Each constraint row touches its own variable, so J has full rank.
        add(&mut k, nx + c, c % nx, rng.uniform(1.0, 2.0), rng);
        for _ in 0..3 {
            add(&mut k, nx + c, rng.below(nx), rng.uniform(-1.0, 1.0), rng);
        }
        if delta != 0.0 {
            add(&mut k, nx + c, nx + c, -delta, rng);
        }
    }
    k
}

/// Appends a copy of the first constraint row (row `nx`, its J part) as a
/// new last row with −`delta` on its diagonal: J loses rank.
fn copy_first_constraint(k: &mut Kkt, nx: usize, delta: f64) {
    let n = k.n + 1;
    let copy: Vec<(usize, usize, f64)> = k
        .rows
        .iter()
        .zip(&k.cols)
        .zip(&k.vals)
        .filter_map(|((&r, &c), &v)| {
            let (r, c) = (r.max(c), r.min(c));
            (r == nx && c < nx).then_some((n - 1, c, v))
        })
        .collect();
    for row in k.dense.iter_mut() {
        row.resize(n, 0.0);
    }
    k.dense.resize(n, vec![0.0; n]);
    for (r, c, v) in copy {
        k.rows.push(r);
        k.cols.push(c);
        k.vals.push(v);
        k.dense[r][c] += v;
        k.dense[c][r] += v;
    }
    if delta != 0.0 {
        k.rows.push(n - 1);
        k.cols.push(n - 1);
        k.vals.push(-delta);
        k.dense[n - 1][n - 1] = -delta;
    }
    k.signs.push(-1);
    k.n = n;
}

fn dense_solve(a: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let n = b.len();
    let mut m: Vec<Vec<f64>> = a
        .iter()
        .zip(b)
        .map(|(r, &bi)| {
            let mut r = r.clone();
            r.push(bi);
            r
        })
        .collect();
    for c in 0..n {
        let p = (c..n)
            .max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))
            .unwrap_or(c);
        m.swap(c, p);
        for r in c + 1..n {
            let f = m[r][c] / m[c][c];
            for j in c..=n {
                m[r][j] -= f * m[c][j];
            }
        }
    }
    let mut x = vec![0.0; n];
    for c in (0..n).rev() {
        let s: f64 = (c + 1..n).map(|j| m[c][j] * x[j]).sum();
        x[c] = (m[c][n] - s) / m[c][c];
    }
    x
}

/// Eigenvalues of a symmetric matrix by cyclic Jacobi rotations.
fn eigenvalues(a: &[Vec<f64>]) -> Vec<f64> {
    let n = a.len();
    let mut m = a.to_vec();
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| m[i][j] * m[i][j])
            .sum();
        if off < 1e-26 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                if m[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (mkp, mkq) = (m[k][p], m[k][q]);
                    m[k][p] = c * mkp - s * mkq;
                    m[k][q] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let (mpk, mqk) = (m[p][k], m[q][k]);
                    m[p][k] = c * mpk - s * mqk;
                    m[q][k] = s * mpk + c * mqk;
                }
            }
        }
    }
    (0..n).map(|i| m[i][i]).collect()
}

fn factor(k: &Kkt) -> Factor {
    let an = Analysis::new(k.n, &k.rows, &k.cols, &k.signs).expect("analysis");
    let mut f = Factor::new(Arc::new(an), Settings::default()).expect("factor");
    f.factor(&k.vals).expect("numeric");
    f
}

/// Solves a random right-hand side both ways: (max error / max |x|, refinement).
fn solve_both(k: &Kkt, rng: &mut Rng) -> (f64, kkt::Refinement) {
    let mut f = factor(k);
    let b: Vec<f64> = (0..k.n).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let want = dense_solve(&k.dense, &b);
    let mut got = b.clone();
    let info = f.solve(&mut got).expect("solve");
    let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    let err = got
        .iter()
        .zip(&want)
        .fold(0.0f64, |m, (g, w)| m.max((g - w).abs()));
    (err / scale, info)
}

#[test]
fn solutions_match_dense_elimination() {
    let mut rng = Rng(7);
    for case in 0..40 {
        let (nx, m) = (5 + rng.below(40), 1 + rng.below(20));
        let m = m.min(nx);
        let delta = if case % 2 == 0 { 0.0 } else { 1e-6 };
        let k = kkt(&mut rng, nx, m, 2.0, delta);
        let (err, info) = solve_both(&k, &mut rng);
        assert!(err <= 1e-9, "case {case}: relative error {err} ({info:?})");
        assert!(info.residual < 1e-13, "case {case}: {info:?}");
    }
}

/// Without the residual check a solve is the factor's own back-solve: the
/// x a checked solve allowed no refinement step returns, bit for bit, and
/// no residual (NaN); still near dense elimination's.
#[test]
fn without_the_residual_check_a_solve_is_one_back_solve() {
    let mut rng = Rng(23);
    let with = |check_residual: bool| Settings {
        check_residual,
        max_refine: 0,
        ..Settings::default()
    };
    for case in 0..20 {
        let (nx, m) = (5 + rng.below(30), 1 + rng.below(15));
        let k = kkt(&mut rng, nx, m.min(nx), 2.0, 1e-6);
        let b: Vec<f64> = (0..k.n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let solve = |check: bool| {
            let an = Analysis::new(k.n, &k.rows, &k.cols, &k.signs).expect("analysis");
            let mut f = Factor::new(Arc::new(an), with(check)).expect("factor");
            f.factor(&k.vals).expect("numeric");
            let mut x = b.clone();
            let info = f.solve(&mut x).expect("solve");
            (x, info)
        };
        let ((unchecked, info), (checked, _)) = (solve(false), solve(true));
        assert!(info.steps == 0 && info.residual.is_nan(), "{info:?}");
        assert_eq!(unchecked, checked, "case {case}");
        let want = dense_solve(&k.dense, &b);
        let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let err = unchecked
            .iter()
            .zip(&want)
            .fold(0.0f64, |m, (g, w)| m.max((g - w).abs()));
        assert!(
            err / scale <= 1e-5,
            "case {case}: relative error {}",
            err / scale
        );
    }
}

#[test]
fn inertia_matches_eigenvalues_also_when_indefinite() {
    let mut rng = Rng(11);
    let mut saw_wrong_inertia = false;
    for case in 0..30 {
        let (nx, m) = (4 + rng.below(14), 1 + rng.below(8));
        let m = m.min(nx);
        // A negative shift makes H indefinite: the KKT inertia is then not
        // (nx, m) and Ipopt must be told so.
        let shift = if case % 3 == 0 { -2.5 } else { 1.0 };
        let k = kkt(&mut rng, nx, m, shift, 0.0);
        let f = factor(&k);
        let ev = eigenvalues(&k.dense);
        if ev.iter().any(|e| e.abs() < 1e-6) {
            continue; // too close to singular to compare signs
        }
        let want = Inertia {
            positive: ev.iter().filter(|&&e| e > 0.0).count(),
            negative: ev.iter().filter(|&&e| e < 0.0).count(),
            zero: 0,
        };
        assert_eq!(f.inertia(), Some(want), "case {case}: eigenvalues {ev:?}");
        saw_wrong_inertia |= want.negative != m;
    }
    assert!(saw_wrong_inertia, "no indefinite case was generated");
}

#[test]
fn singular_matrices_report_zero_pivots() {
    // A constraint row that is a copy of another: J loses rank, the KKT
    // matrix is singular.
    let mut rng = Rng(3);
    let mut k = kkt(&mut rng, 6, 2, 1.0, 0.0);
    copy_first_constraint(&mut k, 6, 0.0);
    let n = k.n;
    let an = Analysis::new(n, &k.rows, &k.cols, &k.signs).expect("analysis");
    let mut f = Factor::new(Arc::new(an), Settings::default()).expect("factor");
    let inertia = f.factor(&k.vals).expect("numeric");
    // The regularisation keeps the factor defined; its D has one pivot of
    // size ε where A has a zero eigenvalue: the count of negative pivots is
    // the regularised matrix's, and the pivot is not below the tolerance.
    // Without regularisation the zero eigenvalue must be reported as such.
    assert_eq!(inertia.positive + inertia.negative + inertia.zero, n);
    let an = Analysis::new(n, &k.rows, &k.cols, &vec![0; n]).expect("analysis");
    let mut f = Factor::new(
        Arc::new(an),
        Settings {
            static_reg: 0.0,
            ..Settings::default()
        },
    )
    .expect("factor");
    let inertia = f.factor(&k.vals);
    // Without quasi-definite regularisation a zero pivot may also appear
    // earlier; at least one is reported, never a wrong finite factor.
    assert!(inertia.is_ok_and(|i| i.zero >= 1));
}

#[test]
fn nearly_singular_systems_are_solved_by_refinement() {
    // δ = 1e-10 on the constraint block, as small as the regularisation ε,
    // which would otherwise spoil the solution: refinement recovers the
    // unregularised one.
    let mut rng = Rng(5);
    for case in 0..10 {
        let k = kkt(&mut rng, 30, 12, 1e-6, 1e-10);
        let (err, info) = solve_both(&k, &mut rng);
        assert!(err <= 1e-8, "case {case}: relative error {err} ({info:?})");
        assert!(info.steps >= 1, "case {case}: refinement was not needed?");
    }
}

#[test]
fn dependent_constraints_with_a_small_slack_term_are_refined_to_the_solution() {
    // Two copies of one constraint row, each with −δ on its diagonal: near an
    // interior-point optimum where active constraints are dependent (R1 at
    // its least horizon, N = 80), δ is the slack term s/z and A's smallest
    // eigenvalue is −δ (y₁ − y₂ alone). Refinement with the factor of
    // A + diag(σε) contracts that mode by ε / (δ + ε) per step: the old
    // ε = 1e-9 = 2δ by two thirds, so that 10 steps leave a residual Ipopt
    // refuses, and it refines again through more solves (IpPDFullSpaceSolver
    // accepts ‖b − Ax‖ ≤ 1e-10 (min(‖x‖, 1e6 ‖b‖) + ‖b‖): residual_ratio_max).
    let delta = 5e-10;
    let mut rng = Rng(13);
    for case in 0..5 {
        let mut k = kkt(&mut rng, 8, 2, 1.0, delta);
        copy_first_constraint(&mut k, 8, delta);
        let n = k.n;
        let mut f = factor(&k);
        let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let mut x = b.clone();
        let info = f.solve(&mut x).expect("solve");
        let inf = |v: &[f64]| v.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        let r: Vec<f64> = (0..n)
            .map(|i| b[i] - (0..n).map(|j| k.dense[i][j] * x[j]).sum::<f64>())
            .collect();
        let ratio = inf(&r) / (inf(&x).min(1e6 * inf(&b)) + inf(&b));
        assert!(
            ratio <= 1e-10,
            "case {case}: residual ratio {ratio} ({info:?})"
        );
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let rows = [0, 1, 5];
    let cols = [0, 1, 0];
    assert!(matches!(
        Analysis::new(2, &rows, &cols, &[1, -1]),
        Err(kkt::Error::IndexOutOfRange { entry: 2, .. })
    ));
    let an = Analysis::new(2, &[0, 1, 1], &[0, 0, 1], &[1, -1]).expect("analysis");
    let mut f = Factor::new(Arc::new(an), Settings::default()).expect("factor");
    let mut rhs = [1.0, 2.0];
    assert_eq!(f.solve(&mut rhs), Err(kkt::Error::NotFactored));
    assert!(matches!(
        f.factor(&[1.0, f64::NAN, -1.0]),
        Err(kkt::Error::NotFinite { entry: 1, .. })
    ));
    assert!(f.factor(&[1.0, 2.0]).is_err());
    f.factor(&[2.0, 1.0, -1.0]).expect("factor");
    let mut rhs = [1.0, f64::INFINITY];
    assert_eq!(f.solve(&mut rhs), Err(kkt::Error::RhsNotFinite(1)));
    let bad = Settings {
        static_reg: -1.0,
        ..Settings::default()
    };
    assert!(matches!(
        bad.validate(),
        Err(kkt::Error::Setting {
            field: "static_reg",
            ..
        })
    ));
}
