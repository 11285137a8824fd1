//! An independent check of MODEL.md, written from the text in world
//! coordinates (points p_A, p_B, p_O, p_S, p_T), not from the solver's blocks.
#![allow(dead_code, clippy::needless_range_loop)]
pub mod server;

use tactool::model::{Scenario, Trajectory};

fn r(a: f64, v: [f64; 2]) -> [f64; 2] {
    [
        a.cos() * v[0] - a.sin() * v[1],
        a.sin() * v[0] + a.cos() * v[1],
    ]
}
fn x(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

/// Worst residuals of a trajectory: (max |equality|, min inequality).
pub struct Residuals {
    pub max_eq: f64,
    pub min_ineq: f64,
}

/// Statics E1-E6 at one knot, from world points.
pub fn statics(
    sc: &Scenario,
    th: [f64; 3],
    w_g: [f64; 2],
    w_e: [f64; 2],
    w_to: [f64; 2],
) -> [f64; 6] {
    let o = &sc.object;
    let a = o.polygon[o.pivot];
    let p_a = o.p_a;
    let p_b = add(p_a, r(th[0], sub(o.polygon[o.contact], a)));
    let p_o = add(p_a, r(th[0], sub(o.com, a)));
    let p_s = sub(p_b, r(th[1], sc.tool.tip));
    let p_t = add(p_s, r(th[1], sc.tool.com));
    let f_to = r(th[1], w_to);
    let f_g = r(th[2], w_g);
    let g_o = [0.0, -o.mass * sc.g];
    let g_t = [0.0, -sc.tool.mass * sc.g];
    let neg = [-f_to[0], -f_to[1]];
    [
        w_e[0] + f_to[0] + g_o[0],
        w_e[1] + f_to[1] + g_o[1],
        x(sub(p_b, p_a), f_to) + x(sub(p_o, p_a), g_o),
        f_g[0] - f_to[0] + g_t[0],
        f_g[1] - f_to[1] + g_t[1],
        x(sub(p_b, p_s), neg) + x(sub(p_t, p_s), g_t),
    ]
}

/// The eight cone inequalities at one knot (>= 0).
pub fn cones(
    sc: &Scenario,
    th: [f64; 3],
    w_g: [f64; 2],
    w_e: [f64; 2],
    w_to: [f64; 2],
) -> [f64; 8] {
    let f = sc.friction;
    let v = r(th[1] - th[0] - sc.phi_v(), w_to);
    [
        f.mu_a * w_e[1] - w_e[0],
        f.mu_a * w_e[1] + w_e[0],
        f.mu_b * w_to[1] - w_to[0],
        f.mu_b * w_to[1] + w_to[0],
        f.mu_c * w_g[1] - w_g[0],
        f.mu_c * w_g[1] + w_g[0],
        sc.rho() * v[1] - v[0],
        sc.rho() * v[1] + v[0],
    ]
}

/// Every constraint of MODEL.md on `t`, with x_0 = `x0` and, if given,
/// θ_{O,N} = `theta_o_final`. Bounds and rate limits count as inequalities.
pub fn residuals(
    sc: &Scenario,
    t: &Trajectory,
    x0: impl Into<[f64; 3]>,
    theta_o_final: Option<f64>,
) -> Residuals {
    let x0: [f64; 3] = x0.into();
    let n = t.theta_o.len();
    let mut max_eq: f64 = 0.0;
    let mut min_ineq = f64::INFINITY;
    for k in 0..n {
        let th = [t.theta_o[k], t.theta_t[k], t.theta_g[k]];
        for e in statics(sc, th, t.w_g[k], t.w_e[k], t.w_to[k]) {
            max_eq = max_eq.max(e.abs());
        }
        for c in cones(sc, th, t.w_g[k], t.w_e[k], t.w_to[k]) {
            min_ineq = min_ineq.min(c);
        }
        if k > 0 {
            for i in 0..3 {
                min_ineq = min_ineq
                    .min(th[i] - sc.bounds[i].lo)
                    .min(sc.bounds[i].hi - th[i]);
            }
        }
        for f in [t.w_g[k], t.w_e[k], t.w_to[k]].iter().flatten() {
            min_ineq = min_ineq.min(sc.f_max - f.abs());
        }
        if k + 1 < n {
            let next = [t.theta_o[k + 1], t.theta_t[k + 1], t.theta_g[k + 1]];
            for i in 0..3 {
                min_ineq = min_ineq.min(sc.rate[i] - (next[i] - th[i]).abs());
            }
        }
    }
    for i in 0..3 {
        max_eq = max_eq.max((t.state(0).to_array()[i] - x0[i]).abs());
    }
    if let Some(g) = theta_o_final {
        max_eq = max_eq.max((t.theta_o[n - 1] - g).abs());
    }
    Residuals { max_eq, min_ineq }
}

/// PlanTrajectory's objective, from MODEL.md.
pub fn plan_objective(sc: &Scenario, t: &Trajectory) -> f64 {
    let n = t.theta_o.len() - 1;
    let goal = [sc.goal, sc.start.theta_t, sc.start.theta_g];
    let mut j = 0.0;
    for k in 1..=n {
        let s = t.state(k).to_array();
        for i in 0..3 {
            j += sc.q[i] * (s[i] - goal[i]).powi(2);
        }
    }
    for k in 0..n {
        j += sc.r[0] * t.w_g[k][0].powi(2) + sc.r[1] * t.w_g[k][1].powi(2);
    }
    j
}

/// SolveMpcStep's objective, from MODEL.md.
pub fn mpc_objective(sc: &Scenario, t: &Trajectory, reference: &[f64]) -> f64 {
    let n = t.theta_o.len() - 1;
    let mut j = 0.0;
    for k in 1..=n {
        j += (t.theta_o[k] - reference[k - 1]).powi(2);
    }
    for k in 0..n {
        j += sc.r[0] * t.w_g[k][0].powi(2) + sc.r[1] * t.w_g[k][1].powi(2);
    }
    j
}

/// The library's 36 combinations that plan at R1's task with a 15° goal:
/// (name, scenario).
pub fn library_scenarios() -> Vec<(String, Scenario)> {
    let mut out = Vec::new();
    for o in ["box", "trapezoid", "heavy_box", "bottom_heavy"] {
        for t in ["stick", "short_stick", "spatula"] {
            for s in ["wood", "rubber_mat", "cardboard"] {
                let sc = Scenario::r1()
                    .unwrap()
                    .with_goal_deg(15.0)
                    .unwrap()
                    .with_parts(Some(o), Some(t), Some(s))
                    .unwrap();
                out.push((format!("{o}/{t}/{s}"), sc));
            }
        }
    }
    out
}

/// A minimal HTTP/1.0 GET (the metrics endpoint), to avoid a client crate.
pub fn http_get(addr: &str, path: &str) -> String {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    write!(s, "GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    out
}

/// Whether our LDLᵀ (`ldl`) can solve here. When it cannot, the test that
/// needs it (for `what`) returns early and says so on a `skipped:` line,
/// which `deploy/test.sh` fails the Debian 13 suite on.
pub fn ldl_or_skip(what: &str) -> bool {
    let why = ipopt_ffi::LinearSolver::Ldl.unavailable();
    if let Some(why) = why {
        eprintln!("skipped: {what}: our LDLᵀ is not available here: {why}");
    }
    why.is_none()
}
