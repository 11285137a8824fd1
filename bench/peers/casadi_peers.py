#!/usr/bin/env python3
"""The peers of `tactool bench solver`: MODEL.md's R1, M1, M2 (and R1 at other
horizons) written independently in CasADi and solved with CasADi + Ipopt and
CasADi + FATROP, each with its own best warm start. Prints one JSON object.

The NLP is written in stage form, as FATROP needs it: stage k has the states
x_k = (θ_O, θ_T, θ_G) and the controls u_k = (Δθ_k, w_G, w_E, w_TO)
(3 + 6), with x_{k+1} = x_k + Δθ_k; the rate limits are bounds on Δθ. The
last knot N has the forces as controls too (MODEL.md's statics hold at every
knot). The same NLP goes to Ipopt, so both peers solve the same problem as
tactool (the caller compares objectives).

Usage: casadi_peers.py --solver ipopt|fatrop [--runs R] [--steps 40]
                       [--horizons 80,160,320,640] [--serve]

With --serve it builds its solvers, prints `ready`, then for each line read
on stdin runs one group of cases and prints their solves as one JSON line:
`mpc` (R1, M1 from it and the M2 steps) or a horizon N (R1 at N). `tactool
bench solver` runs each group with our solver and then with the peers, so
that both meet the machine in the same seconds; it ends at end of input.
"""
import argparse
import json
import math
import statistics
import sys
import time

import casadi as ca

D = math.pi / 180
# MODEL.md, reference scenario R1.
R1 = dict(
    g=9.81, m_o=0.10, r_b=(0.06, 0.12), r_o=(0.03, 0.06), phi_v=135 * D, rho=1.0,
    tip=(0.0, 0.18), com=(0.0, 0.08), m_t=0.05, mu=(0.6, 0.5, 0.8),
    start=(0.0, 135 * D, 135 * D), goal=20 * D, rate=(0.25 * D, 0.5 * D, 0.5 * D),
    lo=(-1 * D, 90 * D, 90 * D), hi=(30 * D, 180 * D, 180 * D), f_max=5.0,
    q=(1.0, 0.01, 0.01), r=(0.01, 0.01),
)


def rot(a, v):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(c * v[0] - s * v[1], s * v[0] + c * v[1])


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def knot_constraints(p, x, w):
    """E1-E6 (= 0) and the 8 cone rows (>= 0) of MODEL.md at one knot."""
    th_o, th_t, th_g = x[0], x[1], x[2]
    gx, gy, ex, ey, tx, ty = (w[i] for i in range(6))
    f_to = rot(th_t, [tx, ty])
    f_g = rot(th_g, [gx, gy])
    r_b, r_o = rot(th_o, p["r_b"]), rot(th_o, p["r_o"])
    s_b, s_t = rot(th_t, p["tip"]), rot(th_t, p["com"])
    mog, mtg = p["m_o"] * p["g"], p["m_t"] * p["g"]
    eq = [ex + f_to[0], ey + f_to[1] - mog, cross(r_b, f_to) - r_o[0] * mog,
          f_g[0] - f_to[0], f_g[1] - f_to[1] - mtg, -cross(s_b, f_to) - s_t[0] * mtg]
    mu_a, mu_b, mu_c = p["mu"]
    v = rot(th_t - th_o - p["phi_v"], [tx, ty])
    cones = [mu_a * ey - ex, mu_a * ey + ex, mu_b * ty - tx, mu_b * ty + tx,
             mu_c * gy - gx, mu_c * gy + gx, p["rho"] * v[1] - v[0], p["rho"] * v[1] + v[0]]
    return eq, cones


def statics_forces(p, x):
    """The forces that balance the angles x (E3, E6 as a 2x2 system first)."""
    th_o, th_t, th_g = x
    mog, mtg = p["m_o"] * p["g"], p["m_t"] * p["g"]
    c, s = math.cos(th_o - th_t), math.sin(th_o - th_t)
    a = (c * p["r_b"][0] - s * p["r_b"][1], s * p["r_b"][0] + c * p["r_b"][1])
    b3 = mog * (math.cos(th_o) * p["r_o"][0] - math.sin(th_o) * p["r_o"][1])
    tip = p["tip"]
    b6 = mtg * (math.cos(th_t) * p["com"][0] - math.sin(th_t) * p["com"][1])
    m11, m12, m21, m22 = -a[1], a[0], tip[1], -tip[0]
    det = m11 * m22 - m12 * m21
    t = ((b3 * m22 - m12 * b6) / det, (m11 * b6 - m21 * b3) / det)
    ct, st = math.cos(th_t), math.sin(th_t)
    f = (ct * t[0] - st * t[1], st * t[0] + ct * t[1])
    w_e = (-f[0], mog - f[1])
    cg, sg = math.cos(-th_g), math.sin(-th_g)
    fy = f[1] + mtg
    w_g = (cg * f[0] - sg * fy, sg * f[0] + cg * fy)
    return [w_g[0], w_g[1], w_e[0], w_e[1], t[0], t[1]]


class Ocp:
    """One horizon N in stage form: variables [x0 u0 x1 u1 ... xN uN]."""

    def __init__(self, p, n, solver):
        self.p, self.n = p, n
        X = [ca.SX.sym(f"x{k}", 3) for k in range(n + 1)]
        U = [ca.SX.sym(f"u{k}", 9 if k < n else 6) for k in range(n + 1)]
        self.x0 = ca.SX.sym("x0p", 3)       # the fixed start (parameter)
        self.ref = ca.SX.sym("ref", n, 3)   # targets of knots 1..N
        self.qw = ca.SX.sym("qw", 3)        # Q (plan) or (1, 0, 0) (MPC)
        # Rows in FATROP's stage order: for k < N the dynamics x_{k+1} = x_k +
        # Δθ_k, then stage k's path rows (x_0 = x̂ at k = 0; statics; cones);
        # the last stage's path rows end with θ_{O,N} = goal (a plan only).
        self.goal = ca.SX.sym("goal")
        self.fix_goal = ca.SX.sym("fix_goal")
        g, lbg, ubg, eqf = [], [], [], []
        f = 0

        def rows(expr, lo, hi, eq):
            g.append(ca.vertcat(*expr) if isinstance(expr, list) else expr)
            lbg.extend(lo); ubg.extend(hi); eqf.extend(eq)

        for k in range(n + 1):
            w = U[k][3:] if k < n else U[k]
            if k < n:
                rows(X[k + 1] - (X[k] + U[k][:3]), [0] * 3, [0] * 3, [True] * 3)
            if k == 0:
                rows(X[0] - self.x0, [0] * 3, [0] * 3, [True] * 3)
            eq, cones = knot_constraints(p, X[k], w)
            rows(eq + cones, [0] * 14, [0] * 6 + [ca.inf] * 8, [True] * 6 + [False] * 8)
            if k < n:
                f += p["r"][0] * w[0] ** 2 + p["r"][1] * w[1] ** 2
            if k >= 1:
                e = X[k] - self.ref[k - 1, :].T
                f += self.qw[0] * e[0] ** 2 + self.qw[1] * e[1] ** 2 + self.qw[2] * e[2] ** 2
        # θ_{O,N} = goal when fix_goal = 1 (a plan); void when 0 (MPC).
        rows(self.fix_goal * (X[n][0] - self.goal), [0], [0], [True])
        self.structure = dict(N=n, nx=[3] * (n + 1), nu=[9] * n + [6],
                              ng=[17] + [14] * (n - 1) + [15])
        var = []
        for k in range(n + 1):
            var += [X[k], U[k]]
        self.var = ca.vertcat(*var)
        par = ca.vertcat(self.x0, ca.vec(self.ref), self.qw, self.goal, self.fix_goal)
        self.lbg, self.ubg = lbg, ubg
        lbx, ubx = [], []
        for k in range(n + 1):
            lbx += list(p["lo"]); ubx += list(p["hi"])
            if k < n:
                lbx += [-r for r in p["rate"]]; ubx += list(p["rate"])
            lbx += [-p["f_max"]] * 6; ubx += [p["f_max"]] * 6
        self.lbx, self.ubx = lbx, ubx
        nlp = {"x": self.var, "p": par, "f": f, "g": ca.vertcat(*g)}
        self.solver_name = solver
        common = {"print_time": False, "expand": True}
        if solver == "ipopt":
            opts = dict(common, ipopt={"print_level": 0, "tol": 1e-8, "sb": "yes",
                                       "linear_solver": "mumps"})
            self.warm_opts = dict(common, ipopt={
                "print_level": 0, "tol": 1e-8, "sb": "yes", "linear_solver": "mumps",
                "warm_start_init_point": "yes", "mu_init": 1e-6,
                "warm_start_bound_push": 1e-9, "warm_start_bound_frac": 1e-9,
                "warm_start_slack_bound_push": 1e-9, "warm_start_slack_bound_frac": 1e-9,
                "warm_start_mult_bound_push": 1e-9})
        else:
            fat = {"print_level": 0, "tol": 1e-8}
            opts = dict(common, structure_detection="manual", equality=eqf, fatrop=fat,
                        **self.structure)
            self.warm_opts = dict(opts, fatrop=dict(fat, mu_init=1e-8,
                                                    bound_push=1e-7, bound_frac=1e-7))
        self.cold = ca.nlpsol("cold", solver, nlp, opts)
        self.warm = ca.nlpsol("warm", solver, nlp, self.warm_opts)

    def params(self, x0, ref, qw, goal=None):
        ref = list(ref)
        cols = [[r[i] for r in ref] for i in range(3)]
        flat = cols[0] + cols[1] + cols[2]
        return list(x0) + flat + list(qw) + [goal or 0.0, 1.0 if goal is not None else 0.0]

    def guess(self, angles):
        """Stage-form vector from knot angles (forces from the statics)."""
        v = []
        n = self.n
        for k in range(n + 1):
            a = angles[k]
            v += list(a)
            if k < n:
                v += [angles[k + 1][i] - a[i] for i in range(3)]
            v += statics_forces(self.p, a)
        return v

    def solve(self, x_init, par, warm=None):
        args = dict(x0=x_init, p=par, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        fn = self.cold
        if warm is not None:
            fn = self.warm
            if self.solver_name == "ipopt":  # FATROP takes a primal start only
                args.update(lam_x0=warm[0], lam_g0=warm[1])
        t0 = time.perf_counter()
        sol = fn(**args)
        ms = (time.perf_counter() - t0) * 1e3
        st = fn.stats()
        return dict(ms=ms, iterations=int(st.get("iter_count", -1)),
                    ok=bool(st.get("success", False)), status=str(st.get("return_status", "")),
                    objective=float(sol["f"]), x=sol["x"], lam_x=sol["lam_x"], lam_g=sol["lam_g"])

    def angles(self, v):
        v = [float(a) for a in ca.vertsplit(v)]
        out, i = [], 0
        for k in range(self.n + 1):
            out.append(v[i:i + 3])
            i += 3 + (9 if k < self.n else 6)
        return out


def shift(ocp, vec, by):
    """A stage-form vector (or multiplier vector) moved `by` stages earlier,
    the last stage repeated; knot 0's angles are set by the caller."""
    if vec is None:
        return None
    v = [float(a) for a in ca.vertsplit(vec)]
    n = ocp.n
    size = [12] * n + [9]
    starts = [sum(size[:k]) for k in range(n + 1)]
    out = []
    for k in range(n + 1):
        src = min(k + by, n)
        seg = v[starts[src]:starts[src] + size[src]]
        if k < n and src == n:  # the last stage has no Δθ: hold still
            seg = seg[:3] + [0.0, 0.0, 0.0] + seg[3:]
        if k == n and size[src] == 12:
            seg = seg[:3] + seg[6:]
        out += seg
    return out


def shift_g(ocp, lam, by):
    """Constraint multipliers moved like the stages (stage k < N: 3 dynamics
    rows, the start's 3 at k = 0, 14 statics and cones; stage N: 14, goal)."""
    v = [float(a) for a in ca.vertsplit(lam)]
    n = ocp.n
    rows = [20] + [17] * (n - 1) + [14]
    starts = [sum(rows[:k]) for k in range(n + 1)]

    def knot(src):  # (dynamics, statics and cones) of stage src
        s = starts[src]
        if src == n:
            return [0.0] * 3, v[s:s + 14]
        skip = 6 if src == 0 else 3
        return v[s:s + 3], v[s + skip:s + skip + 14]

    out = []
    for k in range(n + 1):
        dyn, path = knot(min(k + by, n))
        out += (dyn if k < n else []) + ([0.0] * 3 if k == 0 else []) + path
    return out + [0.0]


def plan(ocp):
    p, n = ocp.p, ocp.n
    angles = [[p["start"][0] + (p["goal"] - p["start"][0]) * k / n, p["start"][1], p["start"][2]]
              for k in range(n + 1)]
    target = [p["goal"], p["start"][1], p["start"][2]]
    par = ocp.params(p["start"], [target] * n, p["q"], goal=p["goal"])
    return ocp.solve(ocp.guess(angles), par)


def mpc_cases(ocp, planned, steps):
    """M1 (knot 20, 10° slip, the plan shifted as a primal start) and `steps`
    M2 steps, each warm-started from the one before, shifted by one knot."""
    p, n = ocp.p, ocp.n
    th_plan = [a[0] for a in ocp.angles(planned["x"])]

    def ref(t):
        return [[th_plan[min(t + k, n)], 0.0, 0.0] for k in range(1, n + 1)]

    a20 = ocp.angles(planned["x"])[20]
    x_hat = [a20[0], a20[1] + 10 * D, a20[2]]
    x1 = shift(ocp, planned["x"], 20)
    x1[:3] = x_hat
    x1[6:12] = statics_forces(p, x_hat)
    m1 = ocp.solve(x1, ocp.params(x_hat, ref(20), (1.0, 0.0, 0.0)))
    out, prev = [], m1
    for j in range(1, steps + 1):
        a = ocp.angles(prev["x"])[1]
        x = shift(ocp, prev["x"], 1)
        x[:3] = a
        x[6:12] = statics_forces(p, a)
        warm = (shift(ocp, prev["lam_x"], 1), shift_g(ocp, prev["lam_g"], 1))
        r = ocp.solve(x, ocp.params(a, ref(20 + j), (1.0, 0.0, 0.0)), warm=warm)
        out.append(r)
        prev = r
    return m1, out


def record(r):
    """What a round reports of one solve."""
    return {k: r[k] for k in ("ms", "iterations", "objective", "ok", "status")}


def group(ocps, name, steps):
    """One group of cases (`mpc`: R1, M1 and `steps` of M2; a horizon N: R1
    at N): each case's solves, recorded."""
    if name == "mpc":
        pl = plan(ocps[160])
        m1, m2 = mpc_cases(ocps[160], pl, steps)
        cases = {"R1": [pl], "M1": [m1], "M2": m2}
    else:
        n = int(name)
        cases = {f"R1 N={n}": [plan(ocps[n])]}
    return {k: [record(r) for r in rs] for k, rs in cases.items()}


def one_round(ocps, horizons, steps):
    """Every group once."""
    out = {}
    for name in ["mpc"] + [str(n) for n in horizons]:
        out.update(group(ocps, name, steps))
    return out


def summary(results, first=1):
    """Medians over all solves; the objectives of the first run's `first`."""
    return dict(
        median_ms=statistics.median(r["ms"] for r in results),
        median_iterations=statistics.median(r["iterations"] for r in results),
        objectives=[r["objective"] for r in results[:first]],
        solved=all(r["ok"] for r in results),
        statuses=sorted({r["status"] for r in results}),
        solves=len(results),
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--solver", choices=["ipopt", "fatrop"], required=True)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--horizons", default="80,160,320,640")
    ap.add_argument("--serve", action="store_true",
                    help="one group of cases per line on stdin, one JSON line each")
    a = ap.parse_args()
    if a.runs < 1 or a.steps < 1:
        ap.error("--runs and --steps must be at least 1")
    horizons = [int(h) for h in a.horizons.split(",") if h]
    ocps = {n: Ocp(R1, n, a.solver) for n in {160, *horizons}}
    if a.serve:
        print("ready", flush=True)
        for line in sys.stdin:
            name = line.strip()
            if name != "mpc" and not (name.isdigit() and int(name) in ocps):
                print(json.dumps({"error": f"no group {name!r}"}), flush=True)
                continue
            print(json.dumps({"cases": group(ocps, name, a.steps)}), flush=True)
        return
    rounds = [one_round(ocps, horizons, a.steps) for _ in range(a.runs)]
    firsts = {"M2": a.steps}
    cases = {name: summary([r for rd in rounds for r in rd[name]], first=firsts.get(name, 1))
             for name in rounds[0]}
    json.dump({"solver": a.solver, "casadi": ca.__version__, "cases": cases}, sys.stdout)
    print()


if __name__ == "__main__":
    main()
