//! Exact derivatives of every block and of the assembled NLP against finite
//! differences, and Ipopt's own second-order derivative checker on R1.
use ipopt_ffi::Problem;
use tactool::model::blocks::{KnotCost, KnotStatics, RateLimit, NZ};
use tactool::model::plan::initial_guess;
use tactool::model::transcription::{build, Ends, Layout};
use tactool::model::Scenario;
use tactool::nlp::{block_hessian, block_jacobian, Block};

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn point<const N: usize>(&mut self, lo: f64, hi: f64) -> [f64; N] {
        std::array::from_fn(|_| lo + (hi - lo) * self.next())
    }
}

fn values<B: Block<N>, const N: usize>(b: &B, z: &[f64; N]) -> Vec<f64> {
    let mut out = vec![0.0; b.outputs()];
    b.eval(z, &mut out);
    out
}

/// Central differences of the Jacobian and of the weighted Hessian.
fn check_block<B: Block<N>, const N: usize>(name: &str, b: &B, rng: &mut Rng) {
    let nc = b.outputs();
    for _ in 0..5 {
        let z: [f64; N] = rng.point(-1.5, 2.5);
        let w: Vec<f64> = (0..nc).map(|_| rng.next() * 2.0 - 1.0).collect();
        let mut jac = vec![0.0; nc * N];
        block_jacobian(b, &z, &mut jac);
        let h = 1e-6;
        for c in 0..N {
            let (mut zp, mut zm) = (z, z);
            zp[c] += h;
            zm[c] -= h;
            let (fp, fm) = (values(b, &zp), values(b, &zm));
            for r in 0..nc {
                let fd = (fp[r] - fm[r]) / (2.0 * h);
                let ad = jac[r * N + c];
                assert!(
                    (fd - ad).abs() <= 1e-7 * (1.0 + ad.abs()),
                    "{name} ∂{r}/∂{c}: {ad} vs fd {fd}"
                );
            }
        }
        let mut hess = vec![0.0; N * N];
        block_hessian(b, &z, &w, &[true; N], &mut hess);
        let lag = |z: &[f64; N]| values(b, z).iter().zip(&w).map(|(v, w)| v * w).sum::<f64>();
        let h = 1e-4;
        for i in 0..N {
            for j in 0..N {
                let at = |di: f64, dj: f64| {
                    let mut p = z;
                    p[i] += di;
                    p[j] += dj;
                    lag(&p)
                };
                let fd = (at(h, h) - at(h, -h) - at(-h, h) + at(-h, -h)) / (4.0 * h * h);
                let ad = hess[i * N + j];
                assert!(
                    (fd - ad).abs() <= 1e-5 * (1.0 + ad.abs()),
                    "{name} H[{i},{j}]: {ad} vs fd {fd}"
                );
                assert_eq!(ad, hess[j * N + i], "{name} Hessian not symmetric");
            }
        }
    }
}

#[test]
fn blocks_match_finite_differences() {
    let sc = Scenario::r1().unwrap();
    let mut rng = Rng(7);
    check_block::<_, NZ>("statics+cones", &KnotStatics::new(&sc), &mut rng);
    check_block::<_, 6>("rate limit", &RateLimit, &mut rng);
    let cost = KnotCost {
        q: [1.0, 0.3, 0.02],
        target: [0.3, 2.0, 2.3],
        r: [0.01, 0.05],
        grasp: [0.0; 2],
    };
    check_block::<_, 5>("knot cost", &cost, &mut rng);
    // With the MPC's grasp term (θ_T − θ_G − s̄)².
    let cost = KnotCost {
        grasp: [0.7, 0.2],
        ..cost
    };
    check_block::<_, 5>("knot cost with the grasp term", &cost, &mut rng);
}

/// The assembled NLP on a short R1 horizon: gradient, sparse Jacobian and
/// sparse lower-triangle Hessian of the Lagrangian against differences of
/// the values (Jacobian) and of the exact first derivatives (Hessian).
#[test]
fn assembled_nlp_matches_finite_differences() {
    // Also with a hand-over knot (a hierarchical plan's segment end, held
    // by the next pivot too: the peg's head corner).
    let peg = Scenario::r1()
        .unwrap()
        .with_goal_deg(15.0)
        .unwrap()
        .with_parts(Some("peg"), None, None)
        .unwrap();
    for handover in [None, Some(peg.segment(1, peg.start, 3).unwrap())] {
        let sc = Scenario::r1().unwrap().with_horizon(3).unwrap();
        let layout = Layout::new(3);
        let costs: Vec<KnotCost> = (0..4)
            .map(|k| KnotCost {
                q: [1.0, 0.01 * k as f64, 0.02],
                target: [0.3, 2.3, 2.4],
                r: [0.01, 0.02],
                // The grasp term on some knots: its Hessian entries in the
                // assembled structure too.
                grasp: [0.3 * (k % 2) as f64, 0.1],
            })
            .collect();
        let nlp = build(
            &sc,
            layout,
            Ends {
                x0: Some(sc.start),
                theta_o_final: Some(0.01),
            },
            &costs,
            handover.as_ref(),
        );
        let (n, m) = (nlp.num_variables(), nlp.num_constraints());
        let mut rng = Rng(11);
        let mut guess = initial_guess(&sc);
        if handover.is_some() {
            guess.extend(guess[guess.len() - 9..].to_vec());
        }
        let x: Vec<f64> = guess.iter().map(|v| v + 0.1 * (rng.next() - 0.5)).collect();
        let lambda: Vec<f64> = (0..m).map(|_| rng.next() - 0.5).collect();
        let sigma = 0.7;

        let dense_jac = |x: &[f64]| {
            let pat = nlp.jacobian_structure();
            let mut v = vec![0.0; pat.len()];
            assert!(nlp.jacobian_values(x, &mut v));
            let mut d = vec![0.0; m * n];
            pat.iter()
                .zip(&v)
                .for_each(|(&(r, c), v)| d[r * n + c] += v);
            d
        };
        let grad_lag = |x: &[f64]| {
            let mut g = vec![0.0; n];
            assert!(nlp.gradient(x, &mut g));
            let j = dense_jac(x);
            (0..n)
                .map(|c| sigma * g[c] + (0..m).map(|r| lambda[r] * j[r * n + c]).sum::<f64>())
                .collect::<Vec<_>>()
        };

        let mut g = vec![0.0; n];
        assert!(nlp.gradient(&x, &mut g));
        let j = dense_jac(&x);
        let h = 1e-6;
        for c in 0..n {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[c] += h;
            xm[c] -= h;
            let fd = (nlp.objective_value(&xp) - nlp.objective_value(&xm)) / (2.0 * h);
            assert!((fd - g[c]).abs() < 1e-7, "∂f/∂x{c}: {} vs {fd}", g[c]);
            let (gp, gm) = (nlp.constraint_values(&xp), nlp.constraint_values(&xm));
            for r in 0..m {
                let fd = (gp[r] - gm[r]) / (2.0 * h);
                assert!(
                    (fd - j[r * n + c]).abs() < 1e-7,
                    "∂g{r}/∂x{c}: {} vs {fd}",
                    j[r * n + c]
                );
            }
        }
        let pat = nlp.hessian_structure();
        assert!(
            pat.iter().all(|&(r, c)| r >= c),
            "Hessian entries must be in the lower triangle"
        );
        let mut hv = vec![0.0; pat.len()];
        assert!(nlp.hessian_values(&x, sigma, &lambda, &mut hv));
        let mut hd = vec![0.0; n * n];
        pat.iter()
            .zip(&hv)
            .for_each(|(&(r, c), v)| hd[r * n + c] += v);
        for c in 0..n {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[c] += h;
            xm[c] -= h;
            let (lp, lm) = (grad_lag(&xp), grad_lag(&xm));
            for r in c..n {
                let fd = (lp[r] - lm[r]) / (2.0 * h);
                assert!(
                    (fd - hd[r * n + c]).abs() < 1e-6,
                    "H[{r},{c}]: {} vs {fd}",
                    hd[r * n + c]
                );
            }
        }
    }
}

/// Ipopt's checker output for R1's model over `horizon` knots, optionally
/// with one Hessian entry made wrong.
fn ipopt_checker(horizon: usize, break_hessian: bool) -> String {
    struct Wrong<'a>(&'a tactool::nlp::Nlp);
    impl Problem for Wrong<'_> {
        fn num_variables(&self) -> usize {
            self.0.num_variables()
        }
        fn num_constraints(&self) -> usize {
            self.0.num_constraints()
        }
        fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
            Problem::variable_bounds(self.0, l, u)
        }
        fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
            Problem::constraint_bounds(self.0, l, u)
        }
        fn jacobian_structure(&self) -> Vec<(usize, usize)> {
            self.0.jacobian_structure()
        }
        fn hessian_structure(&self) -> Vec<(usize, usize)> {
            self.0.hessian_structure()
        }
        fn objective(&self, x: &[f64]) -> Option<f64> {
            self.0.objective(x)
        }
        fn gradient(&self, x: &[f64], g: &mut [f64]) -> bool {
            self.0.gradient(x, g)
        }
        fn constraints(&self, x: &[f64], g: &mut [f64]) -> bool {
            Problem::constraints(self.0, x, g)
        }
        fn jacobian_values(&self, x: &[f64], v: &mut [f64]) -> bool {
            self.0.jacobian_values(x, v)
        }
        fn hessian_values(&self, x: &[f64], s: f64, l: &[f64], v: &mut [f64]) -> bool {
            let ok = self.0.hessian_values(x, s, l, v);
            let last = v.len() - 1;
            v[last] += 0.5;
            ok
        }
    }
    let sc = Scenario::r1().unwrap().with_horizon(horizon).unwrap();
    let layout = Layout::new(horizon);
    let costs: Vec<KnotCost> = (0..=horizon)
        .map(|k| KnotCost {
            q: if k == 0 { [0.0; 3] } else { sc.q },
            target: [sc.goal, sc.start.theta_t, sc.start.theta_g],
            r: sc.r,
            grasp: [0.0; 2],
        })
        .collect();
    let nlp = build(
        &sc,
        layout,
        Ends {
            x0: Some(sc.start),
            theta_o_final: None,
        },
        &costs,
        None,
    );
    let mut rng = Rng(3);
    // A generic point (not the statics guess), so that no term vanishes.
    let x: Vec<f64> = initial_guess(&sc.clone().with_horizon(horizon).unwrap())
        .iter()
        .map(|v| v + 0.05 * (rng.next() - 0.5))
        .collect();
    let log = std::env::temp_dir().join(format!(
        "tactool-dercheck-{}-{break_hessian}.log",
        std::process::id()
    ));
    let mut solver = ipopt_ffi::Solver::new();
    solver
        .int_option("max_iter", 0)
        .str_option("derivative_test", "second-order")
        // Ipopt 3.14's finite differences flag entries of 5e-4 at a relative
        // 4e-4 (3.11's pass at the default 1e-4); a wrong entry is off by
        // far more, and the test below still finds one.
        .num_option("derivative_test_tol", 1e-3)
        .str_option("output_file", &log.display().to_string())
        .int_option("file_print_level", 5);
    let problem: &dyn Problem = if break_hessian { &Wrong(&nlp) } else { &nlp };
    solver
        .solve(problem, &ipopt_ffi::StartingPoint::primal(x))
        .unwrap();
    let text = std::fs::read_to_string(&log).unwrap();
    std::fs::remove_file(&log).ok();
    assert!(
        text.contains("Starting derivative checker for second derivatives"),
        "the checker did not run"
    );
    text
}

/// Ipopt 3.11's second-order checker costs (m+1)·n Jacobian evaluations
/// (it checks each constraint's Hessian on its own): minutes at R1's full
/// N = 160, so the test runs R1's model over 12 knots; the full size is the
/// ignored test below (`cargo test --release -- --ignored`).
#[test]
fn ipopt_second_order_derivative_checker_on_r1() {
    let text = ipopt_checker(12, false);
    assert!(
        text.contains("No errors detected by derivative checker"),
        "{}",
        &text[..text.len().min(4000)]
    );
    // The same check finds a wrong Hessian entry.
    let text = ipopt_checker(12, true);
    assert!(
        text.contains("Derivative checker detected"),
        "the checker missed a wrong Hessian"
    );
}

#[test]
#[ignore = "over 20 minutes with Ipopt 3.11"]
fn ipopt_second_order_derivative_checker_on_r1_full_horizon() {
    let text = ipopt_checker(160, false);
    assert!(text.contains("No errors detected by derivative checker"));
}

#[test]
fn a_non_finite_value_is_an_evaluation_failure_never_a_number_for_ipopt() {
    let sc = Scenario::r1().unwrap().with_horizon(3).unwrap();
    let costs: Vec<KnotCost> = (0..4)
        .map(|_| KnotCost {
            q: [1.0, 0.01, 0.02],
            target: [0.3, 2.3, 2.4],
            r: [0.01, 0.02],
            grasp: [0.0; 2],
        })
        .collect();
    let ends = Ends {
        x0: Some(sc.start),
        theta_o_final: Some(0.01),
    };
    let nlp = build(&sc, Layout::new(3), ends, &costs, None);
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    let good = initial_guess(&sc);
    let (jac, hess) = (
        nlp.jacobian_structure().len(),
        nlp.hessian_structure().len(),
    );
    let lambda = vec![0.5; m];
    // Which callbacks accept x; an accepted one must have given finite
    // values only.
    let ok = |x: &[f64]| {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let (mut gr, mut g) = (vec![0.0; n], vec![0.0; m]);
        let (mut j, mut h) = (vec![0.0; jac], vec![0.0; hess]);
        let r = [
            nlp.objective(x).is_some(),
            nlp.gradient(x, &mut gr),
            nlp.constraints(x, &mut g),
            nlp.jacobian_values(x, &mut j),
            nlp.hessian_values(x, 1.0, &lambda, &mut h),
        ];
        for (accepted, v) in r[1..].iter().zip([&gr, &g, &j, &h]) {
            assert!(
                !accepted || finite(v),
                "a callback accepted a non-finite value"
            );
        }
        r
    };
    assert_eq!(ok(&good), [true; 5]);
    // A NaN in any variable: the constraints refuse (every variable enters
    // one), and no callback hands Ipopt a NaN as a value (checked in `ok`).
    for i in 0..n {
        let mut x = good.clone();
        x[i] = f64::NAN;
        let r = ok(&x);
        assert!(!r[2], "x[{i}] = NaN: {r:?}");
    }
    // θ_O at knot 0 enters everything, the costs quadratically: a finite
    // 1e200 overflows the objective (its square is +inf; its gradient,
    // 2e200, is finite).
    let mut x = good.clone();
    x[0] = f64::NAN;
    assert_eq!(ok(&x), [false; 5]);
    x[0] = 1e200;
    let r = ok(&x);
    assert!(!r[0], "{r:?}");
}
