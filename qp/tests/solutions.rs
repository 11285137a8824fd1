//! The interior point against solutions derived by hand, and against an
//! enumeration of active sets (a second method) on random small QPs.
use qp::{Error, Qp, Settings, Solver};

const INF: f64 = f64::INFINITY;

fn solver() -> Solver {
    Solver::new(Settings::default()).unwrap()
}

fn close(a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= tol, "{a:?} vs {b:?}");
    }
}

/// min ½(x1² + x2²) s.t. x1 + x2 ≥ 2: x = (1, 1) and, from x + Aᵀy = 0,
/// y = −1.
#[test]
fn a_halfplane_projects_the_origin_onto_its_edge() {
    let qp = Qp {
        n: 2,
        h: vec![(0, 0, 1.0), (1, 1, 1.0)],
        q: vec![0.0; 2],
        a: vec![(0, 0, 1.0), (0, 1, 1.0)],
        a_lo: vec![2.0],
        a_hi: vec![INF],
        x_lo: vec![-INF; 2],
        x_hi: vec![INF; 2],
    };
    let s = solver().solve(&qp).unwrap();
    close(&s.x, &[1.0, 1.0], 1e-7);
    close(&s.y, &[-1.0], 1e-7);
}

/// The same half-plane x0 + x1 ≥ 2 with its row's x0 entry given twice
/// (0.25 + 0.75) and once more across a third variable with no curvature
/// coupling, so each lands in a different H component: the condensed row
/// must sum the duplicates before squaring them (x = (1, 1, 0), y = −1).
#[test]
fn a_row_given_as_duplicate_triplets_is_the_row_of_their_sum() {
    let qp = Qp {
        n: 3,
        h: vec![(0, 0, 1.0), (1, 1, 1.0), (2, 2, 1.0)],
        q: vec![0.0; 3],
        a: vec![
            (0, 0, 0.25),
            (0, 1, 1.0),
            (0, 0, 0.75),
            (0, 2, 0.5),
            (0, 2, -0.5),
        ],
        a_lo: vec![2.0],
        a_hi: vec![INF],
        x_lo: vec![-INF; 3],
        x_hi: vec![INF; 3],
    };
    let s = solver().solve(&qp).unwrap();
    close(&s.x, &[1.0, 1.0, 0.0], 1e-7);
    close(&s.y, &[-1.0], 1e-7);
}

/// min ½ Σ (x_i − c_i)² on a box: x = clamp(c), z = the clipped gradient.
#[test]
fn a_box_clamps_the_unconstrained_minimum() {
    let c = [3.0, -0.5, -4.0];
    let qp = Qp {
        n: 3,
        h: (0..3).map(|i| (i, i, 1.0)).collect(),
        q: c.iter().map(|v| -v).collect(),
        x_lo: vec![-1.0; 3],
        x_hi: vec![1.0; 3],
        ..Qp::default()
    };
    let s = solver().solve(&qp).unwrap();
    close(&s.x, &[1.0, -0.5, -1.0], 1e-7);
    // x − c − z_lo + z_hi = 0: z_hi = 2 on the first, z_lo = 3 on the last.
    close(&s.z_hi, &[2.0, 0.0, 0.0], 1e-6);
    close(&s.z_lo, &[0.0, 0.0, 3.0], 1e-6);
}

/// min ½‖x‖² s.t. x1 + 2 x2 + 3 x3 = 14: x = a b / ‖a‖² = (1, 2, 3).
#[test]
fn an_equality_gives_the_minimum_norm_point() {
    let qp = Qp {
        n: 3,
        h: (0..3).map(|i| (i, i, 1.0)).collect(),
        q: vec![0.0; 3],
        a: (0..3).map(|i| (0, i, (i + 1) as f64)).collect(),
        a_lo: vec![14.0],
        a_hi: vec![14.0],
        x_lo: vec![-INF; 3],
        x_hi: vec![INF; 3],
    };
    let s = solver().solve(&qp).unwrap();
    close(&s.x, &[1.0, 2.0, 3.0], 1e-8);
    close(&s.y, &[-1.0], 1e-8);
}

/// x0 is a parameter (fixed); min ½(x1 − x0)² + ½x1² s.t. x1 ≤ 1 gives
/// x1 = x0/2 while x0 ≤ 2. The tangent moves it exactly while the bound is
/// inactive, and says so when the move would cross it.
#[test]
fn the_tangent_moves_a_parametric_solution_and_flags_a_changed_active_set() {
    let qp = |x0: f64| Qp {
        n: 2,
        h: vec![(0, 0, 1.0), (1, 0, -1.0), (1, 1, 2.0)],
        q: vec![0.0; 2],
        x_lo: vec![x0, -INF],
        x_hi: vec![x0, 1.0],
        ..Qp::default()
    };
    let mut s = solver();
    let first = s.solve(&qp(1.0)).unwrap();
    close(&first.x, &[1.0, 0.5], 1e-8);
    let t = s.tangent(&qp(1.6)).unwrap();
    close(&t.solution.x, &[1.6, 0.8], 1e-7);
    assert!(t.primal_violation <= 1e-9 && t.dual_violation <= 1e-9);
    let t = s.tangent(&qp(3.0)).unwrap();
    assert!((t.solution.x[1] - 1.5).abs() < 1e-6);
    assert!((t.primal_violation - 0.5).abs() < 1e-6, "{t:?}");
    // H changed: not a tangent of the solved QP.
    let mut other = qp(1.0);
    other.h[2].2 = 3.0;
    assert!(matches!(s.tangent(&other), Err(Error::Tangent(_))));
}

/// H = [[0, 1], [1, 0]] is indefinite; projected, the QP is convex and
/// its minimum is a corner of the box, with a multiplier of 1 on each.
#[test]
fn an_indefinite_hessian_is_projected_and_the_qp_still_solves() {
    let qp = Qp {
        n: 2,
        h: vec![(1, 0, 1.0)],
        q: vec![2.0, 2.0],
        x_lo: vec![-1.0; 2],
        x_hi: vec![1.0; 2],
        ..Qp::default()
    };
    let s = solver().solve(&qp).unwrap();
    assert_eq!(s.projected, 1);
    // The projection is ≈ ½[[1, 1], [1, 1]] (+ δ/2 across): with
    // s = x1 + x2 the objective is s²/4 + 2s, least at s = −4: the box
    // stops it at (−1, −1), where ∂f/∂x_i = s/2 + 2 = 1 = z_lo.
    close(&s.x, &[-1.0, -1.0], 1e-7);
    close(&s.z_lo, &[1.0, 1.0], 1e-5);
}

#[test]
fn bad_data_is_refused_naming_the_field() {
    let mut qp = Qp {
        n: 1,
        h: vec![(0, 0, 1.0)],
        q: vec![0.0],
        x_lo: vec![1.0],
        x_hi: vec![0.0],
        ..Qp::default()
    };
    assert_eq!(
        solver().solve(&qp),
        Err(Error::Bounds {
            field: "x_lo",
            entry: 0
        })
    );
    qp.x_hi[0] = 2.0;
    qp.q[0] = f64::NAN;
    assert_eq!(
        solver().solve(&qp),
        Err(Error::NotFinite {
            field: "q",
            entry: 0
        })
    );
    assert!(matches!(
        Solver::new(Settings {
            tol: 0.0,
            ..Settings::default()
        }),
        Err(Error::Setting { field: "tol", .. })
    ));
}

/// A tiny deterministic generator.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// Dense Gaussian elimination with partial pivoting; `None` if singular.
fn dense_solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-12 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        let pivot = a[c].clone();
        for r in c + 1..n {
            let f = a[r][c] / pivot[c];
            for (x, p) in a[r][c..].iter_mut().zip(&pivot[c..]) {
                *x -= f * p;
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for c in (0..n).rev() {
        x[c] = (b[c] - (c + 1..n).map(|k| a[c][k] * x[k]).sum::<f64>()) / a[c][c];
    }
    Some(x)
}

/// min ½xᵀHx + qᵀx s.t. G x ≤ h by trying every active set: the one whose
/// equality-constrained solution is feasible with multipliers ≥ 0.
fn by_active_sets(h: &[Vec<f64>], q: &[f64], g: &[Vec<f64>], hv: &[f64]) -> Vec<f64> {
    let (n, m) = (q.len(), hv.len());
    for mask in 0..(1u32 << m) {
        let act: Vec<usize> = (0..m).filter(|i| mask >> i & 1 == 1).collect();
        let k = n + act.len();
        let mut a = vec![vec![0.0; k]; k];
        let mut b = vec![0.0; k];
        for i in 0..n {
            a[i][..n].copy_from_slice(&h[i]);
            b[i] = -q[i];
        }
        for (r, &i) in act.iter().enumerate() {
            for c in 0..n {
                a[i_row(n, r)][c] = g[i][c];
                a[c][i_row(n, r)] = g[i][c];
            }
            b[i_row(n, r)] = hv[i];
        }
        let Some(sol) = dense_solve(a, b) else {
            continue;
        };
        let x = &sol[..n];
        let feasible = (0..m).all(|i| (0..n).map(|c| g[i][c] * x[c]).sum::<f64>() <= hv[i] + 1e-9);
        // Stationarity H x + q + Gᵀν = 0, ν ≥ 0, with ν in the solve's rows.
        let duals_ok = sol[n..].iter().all(|&v| v >= -1e-9);
        if feasible && duals_ok {
            return x.to_vec();
        }
    }
    panic!("no active set solves the QP");
}

fn i_row(n: usize, r: usize) -> usize {
    n + r
}

#[test]
fn random_strictly_convex_qps_agree_with_the_enumeration_of_active_sets() {
    let mut rng = Lcg(7);
    for case in 0..40 {
        let (n, m) = (3, 4);
        // H = MᵀM + 0.1 I.
        let mm: Vec<Vec<f64>> = (0..n)
            .map(|_| (0..n).map(|_| rng.next()).collect())
            .collect();
        let h: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        (0..n).map(|k| mm[k][i] * mm[k][j]).sum::<f64>()
                            + if i == j { 0.1 } else { 0.0 }
                    })
                    .collect()
            })
            .collect();
        let q: Vec<f64> = (0..n).map(|_| 2.0 * rng.next()).collect();
        let g: Vec<Vec<f64>> = (0..m)
            .map(|_| (0..n).map(|_| rng.next()).collect())
            .collect();
        // x = 0 strictly feasible: h > 0.
        let hv: Vec<f64> = (0..m).map(|_| 0.2 + rng.next().abs()).collect();
        let want = by_active_sets(&h, &q, &g, &hv);
        let qp = Qp {
            n,
            h: (0..n)
                .flat_map(|i| (0..=i).map(move |j| (i, j)))
                .map(|(i, j)| (i, j, h[i][j]))
                .collect(),
            q,
            a: (0..m)
                .flat_map(|r| (0..n).map(move |c| (r, c)))
                .map(|(r, c)| (r, c, g[r][c]))
                .collect(),
            a_lo: vec![-INF; m],
            a_hi: hv,
            x_lo: vec![-INF; n],
            x_hi: vec![INF; n],
        };
        let got = solver().solve(&qp).unwrap();
        for (a, b) in got.x.iter().zip(&want) {
            assert!((a - b).abs() < 1e-6, "case {case}: {:?} vs {want:?}", got.x);
        }
    }
}
