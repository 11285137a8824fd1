//! Direct transcription: knots 0..=N of MODEL.md as one sparse NLP.
//!
//! Layout: knot k owns variables `NZ*k ..` (see [`super::blocks`]) and
//! constraint rows `14k ..`; the rate limits of interval k follow all knots.
use super::blocks::{KnotCost, KnotStatics, RateLimit, NZ, N_CONE, N_EQ};
use super::geometry::{add, rot_c, sub};
use super::pivots;
use super::scenario::Scenario;
use crate::model::State;
use crate::nlp::{Nlp, NlpBuilder};
use ipopt_ffi::Multipliers;

const ROWS_PER_KNOT: usize = N_EQ + N_CONE;

/// Index arithmetic of the transcription with `knots = N + 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub knots: usize,
}

impl Layout {
    pub fn new(horizon: usize) -> Self {
        Self { knots: horizon + 1 }
    }
    pub fn horizon(&self) -> usize {
        self.knots - 1
    }
    pub fn var(&self, k: usize, i: usize) -> usize {
        NZ * k + i
    }
    pub fn num_variables(&self) -> usize {
        NZ * self.knots
    }
    pub fn knot_row(&self, k: usize) -> usize {
        ROWS_PER_KNOT * k
    }
    pub fn rate_row(&self, k: usize) -> usize {
        ROWS_PER_KNOT * self.knots + 3 * k
    }
    pub fn num_constraints(&self) -> usize {
        self.rate_row(self.horizon())
    }

    /// Whether `x` and `mult` have this layout's sizes (what [`Self::shift`]
    /// needs; a solution from elsewhere may not).
    pub fn fits(&self, x: &[f64], mult: &Multipliers) -> bool {
        let n = self.num_variables();
        x.len() == n
            && mult.z_l.len() == n
            && mult.z_u.len() == n
            && mult.lambda.len() == self.num_constraints()
    }

    /// The variables `x` moved `by` knots earlier (the last knot repeated).
    pub fn shift_x(&self, x: &[f64], by: usize) -> Vec<f64> {
        let n = self.horizon();
        (0..self.knots)
            .flat_map(|k| {
                let src = (k + by).min(n);
                x[NZ * src..NZ * (src + 1)].iter().copied()
            })
            .collect()
    }

    /// Moves a solution `by` knots earlier (the last knot repeated), for a
    /// receding-horizon warm start: variables, bound multipliers and
    /// constraint multipliers alike (sizes as [`Self::fits`] checks).
    pub fn shift(&self, x: &[f64], mult: &Multipliers, by: usize) -> (Vec<f64>, Multipliers) {
        let n = self.horizon();
        let rows = ROWS_PER_KNOT;
        let mut lambda: Vec<f64> = (0..self.knots)
            .flat_map(|k| {
                let src = (k + by).min(n);
                mult.lambda[rows * src..rows * (src + 1)].iter().copied()
            })
            .collect();
        lambda.extend((0..n).flat_map(|k| {
            let src = self.rate_row((k + by).min(n - 1));
            mult.lambda[src..src + 3].iter().copied()
        }));
        (
            self.shift_x(x, by),
            Multipliers {
                z_l: self.shift_x(&mult.z_l, by),
                z_u: self.shift_x(&mult.z_u, by),
                lambda,
            },
        )
    }
}

/// Joins solutions of consecutive horizons that share their end and start
/// knot (the hand-overs of a hierarchical plan) into one horizon's: each
/// part after the first drops its knot 0, its rate rows follow. Returns the
/// variables and multipliers in the layout of the summed horizon.
pub fn stitch(parts: &[(Layout, &[f64], &Multipliers)]) -> (Vec<f64>, Multipliers) {
    let mut out = (Vec::new(), Multipliers::default());
    let (x, m) = (&mut out.0, &mut out.1);
    let mut rates = Vec::new();
    for (i, (l, xs, ms)) in parts.iter().enumerate() {
        let first = usize::from(i > 0);
        let vars = NZ * first..l.num_variables();
        x.extend_from_slice(&xs[vars.clone()]);
        m.z_l.extend_from_slice(&ms.z_l[vars.clone()]);
        m.z_u.extend_from_slice(&ms.z_u[vars]);
        m.lambda
            .extend_from_slice(&ms.lambda[l.knot_row(first)..l.rate_row(0)]);
        rates.extend_from_slice(&ms.lambda[l.rate_row(0)..l.num_constraints()]);
    }
    m.lambda.extend(rates);
    out
}

/// The forces (w_G, w_E, w_TO) that hold the bodies in equilibrium at the
/// angles `x`: E3 and E6 are linear in w_TO (a 2x2 system), then E1,E2 give
/// w_E and E4,E5 give w_G. `None` when the 2x2 system is singular.
pub fn statics_forces(sc: &Scenario, x: State) -> Option<[[f64; 2]; 3]> {
    let [th_o, th_t, th_g] = x.to_array();
    let (m_o_g, m_t_g) = (sc.object.mass * sc.g, sc.tool.mass * sc.g);
    // E3: (R(θ_O) r_B) × (R(θ_T) t) = (R(θ_O - θ_T) r_B) × t = m_O g (R(θ_O) r_O)_x
    let a = rot_c(th_o - th_t, sc.r_b_o());
    let b3 = m_o_g * rot_c(th_o, sc.r_o_o())[0];
    // E6: -(r_B^T × t) = m_T g (R(θ_T) r_T)_x   (rotation leaves × unchanged)
    let c = sc.tool.tip;
    let b6 = m_t_g * rot_c(th_t, sc.tool.com)[0];
    // Rows: a × t = a_x t_y - a_y t_x ;  -(c × t) = -c_x t_y + c_y t_x
    let (m11, m12, m21, m22) = (-a[1], a[0], c[1], -c[0]);
    let det = m11 * m22 - m12 * m21;
    if det.abs() < 1e-12 {
        return None;
    }
    let t = [(b3 * m22 - m12 * b6) / det, (m11 * b6 - m21 * b3) / det];
    let f_to = rot_c(th_t, t);
    let w_e = [-f_to[0], m_o_g - f_to[1]];
    let w_g = rot_c(-th_g, [f_to[0], f_to[1] + m_t_g]);
    Some([w_g, w_e, t])
}

/// A knot's full variable vector: angles and their statics forces (zero
/// forces when the statics are singular).
pub fn knot_guess(sc: &Scenario, x: State) -> [f64; NZ] {
    knot_vector(x, statics_forces(sc, x).unwrap_or([[0.0; 2]; 3]))
}

/// A knot's variables in [`super::blocks::z`] order: angles, then
/// (w_G, w_E, w_TO).
pub fn knot_vector(x: State, [w_g, w_e, w_to]: [[f64; 2]; 3]) -> [f64; NZ] {
    [
        x.theta_o, x.theta_t, x.theta_g, w_g[0], w_g[1], w_e[0], w_e[1], w_to[0], w_to[1],
    ]
}

/// What is fixed at the ends of the horizon.
#[derive(Debug, Clone, Copy)]
pub struct Ends {
    /// x_0 when fixed (x_s for a plan, x̂ for an MPC step); `None`: within
    /// the bounds ([`super::mpc::nearest_holdable`]).
    pub x0: Option<State>,
    /// θ_{O,N}, when fixed (the plan's goal).
    pub theta_o_final: Option<f64>,
}

/// Builds the NLP: statics and cones at every knot, rate limits between
/// knots, `costs[k]` at knot k, bounds and the fixed ends.
///
/// With `handover` (the next segment of a hierarchical plan), one more knot
/// follows knot N with knot N's angles (equalities) and its own forces
/// under the next segment's statics and cones: the hand-over state must be
/// one both pivots can hold. Its variables and rows come after all others
/// ([`strip_handover`] removes them).
pub fn build(
    sc: &Scenario,
    layout: Layout,
    ends: Ends,
    costs: &[KnotCost],
    handover: Option<&Scenario>,
) -> Nlp {
    let n = layout.horizon();
    let mut lo = Vec::with_capacity(layout.num_variables());
    let mut hi = Vec::with_capacity(layout.num_variables());
    for k in 0..layout.knots {
        for i in 0..3 {
            let (l, h) = match (k, ends.x0, ends.theta_o_final) {
                (0, Some(x0), _) => (x0.to_array()[i], x0.to_array()[i]),
                (k, _, Some(g)) if k == n && i == 0 => (g, g),
                _ => (sc.bounds[i].lo, sc.bounds[i].hi),
            };
            lo.push(l);
            hi.push(h);
        }
        lo.extend([-sc.f_max; 6]);
        hi.extend([sc.f_max; 6]);
    }
    if let Some(next) = handover {
        lo.extend(next.bounds.map(|r| r.lo));
        hi.extend(next.bounds.map(|r| r.hi));
        lo.extend([-next.f_max; 6]);
        hi.extend([next.f_max; 6]);
    }
    let mut b = NlpBuilder::new(lo, hi);
    let statics = KnotStatics::new(sc);
    let vars9 = |k: usize| std::array::from_fn::<usize, NZ, _>(|i| layout.var(k, i));
    let mut g_lo = vec![0.0; N_EQ];
    g_lo.extend([0.0; N_CONE]);
    let mut g_hi = vec![0.0; N_EQ];
    g_hi.extend([f64::INFINITY; N_CONE]);
    b.constraints(
        (0..layout.knots).map(|k| (statics.clone(), vars9(k))),
        &g_lo,
        &g_hi,
    );
    let rate_vars = |k: usize| {
        std::array::from_fn::<usize, 6, _>(|i| {
            if i < 3 {
                layout.var(k, i)
            } else {
                layout.var(k + 1, i - 3)
            }
        })
    };
    let neg = sc.rate.map(|d| -d);
    b.constraints((0..n).map(|k| (RateLimit, rate_vars(k))), &neg, &sc.rate);
    b.cost(
        costs
            .iter()
            .enumerate()
            .map(|(k, c)| (*c, std::array::from_fn(|i| layout.var(k, i)))),
    );
    if let Some(next) = handover {
        let extra = Layout::new(n + 1);
        let vars = std::array::from_fn::<usize, NZ, _>(|i| extra.var(n + 1, i));
        b.constraints([(KnotStatics::new(next), vars)], &g_lo, &g_hi);
        let same = std::array::from_fn(|i| {
            if i < 3 {
                layout.var(n, i)
            } else {
                extra.var(n + 1, i - 3)
            }
        });
        b.constraints([(RateLimit, same)], &[0.0; 3], &[0.0; 3]);
    }
    b.build()
}

/// A solution of [`build`] with a hand-over knot, without it: the layout's
/// variables and multipliers.
pub fn strip_handover(layout: Layout, x: &mut Vec<f64>, mult: &mut Multipliers) {
    let n = layout.num_variables();
    x.truncate(n);
    mult.z_l.truncate(n);
    mult.z_u.truncate(n);
    mult.lambda.truncate(layout.num_constraints());
}

/// Positions of the bodies at one knot (frame W).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Positions {
    pub p_b: [f64; 2],
    pub p_o: [f64; 2],
    /// The grasp centre S: the gripper's commanded position.
    pub p_s: [f64; 2],
    pub p_t: [f64; 2],
}

/// MODEL.md kinematics for the angles `x`, about the pivot of the segment
/// θ_O is on ([`Scenario::pivots`]: the scenario's own A unless the object
/// hands its pivot over).
pub fn kinematics(sc: &Scenario, x: State) -> Positions {
    let o = &sc.object;
    let p = &sc.pivots()[pivots::segment_at(sc.pivots(), x.theta_o)];
    let a = o.polygon[p.vertex];
    let p_b = add(p.p_a, rot_c(x.theta_o, sub(o.polygon[o.contact], a)));
    let p_o = add(p.p_a, rot_c(x.theta_o, sub(o.com, a)));
    let p_s = sub(p_b, rot_c(x.theta_t, sc.tool.tip));
    let p_t = add(p_s, rot_c(x.theta_t, sc.tool.com));
    Positions { p_b, p_o, p_s, p_t }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vector whose entry i is i: a shift shows where every value went.
    fn iota(n: usize) -> Vec<f64> {
        (0..n).map(|i| i as f64).collect()
    }

    #[test]
    fn shift_moves_knots_and_their_rows_earlier_repeating_the_last() {
        let l = Layout::new(3); // knots 0..=3, intervals 0..3
        let (n, m) = (l.num_variables(), l.num_constraints());
        assert_eq!((n, m), (4 * NZ, 4 * ROWS_PER_KNOT + 3 * 3));
        let mult = Multipliers {
            z_l: iota(n),
            z_u: iota(n).iter().map(|v| -v).collect(),
            lambda: iota(m),
        };
        let (x, s) = l.shift(&iota(n), &mult, 1);
        // Variables: knots 1, 2, 3, 3.
        let want_x: Vec<f64> = [1, 2, 3, 3]
            .iter()
            .flat_map(|&k| (NZ * k..NZ * (k + 1)).map(|i| i as f64))
            .collect();
        assert_eq!(x, want_x);
        assert_eq!(s.z_l, want_x);
        assert_eq!(s.z_u, want_x.iter().map(|v| -v).collect::<Vec<_>>());
        // Rows: each knot's statics and cones as its variables; then the
        // rate rows of intervals 1, 2, 2 (the last interval repeated).
        let r = ROWS_PER_KNOT;
        let mut want_l: Vec<f64> = [1, 2, 3, 3]
            .iter()
            .flat_map(|&k| (r * k..r * (k + 1)).map(|i| i as f64))
            .collect();
        for k in [1, 2, 2] {
            let row = 4 * r + 3 * k;
            want_l.extend((row..row + 3).map(|i| i as f64));
        }
        assert_eq!(s.lambda, want_l);
        assert!(l.fits(&x, &s));
    }

    #[test]
    fn shift_by_zero_is_the_identity_and_past_the_end_holds_the_last_knot() {
        let l = Layout::new(2);
        let x = iota(l.num_variables());
        assert_eq!(l.shift_x(&x, 0), x);
        let last: Vec<f64> = (0..3).flat_map(|_| x[2 * NZ..].to_vec()).collect();
        assert_eq!(l.shift_x(&x, 5), last);
    }

    #[test]
    fn fits_checks_every_size() {
        let l = Layout::new(2);
        let ok = Multipliers {
            z_l: vec![0.0; l.num_variables()],
            z_u: vec![0.0; l.num_variables()],
            lambda: vec![0.0; l.num_constraints()],
        };
        assert!(l.fits(&vec![0.0; l.num_variables()], &ok));
        assert!(!l.fits(&vec![0.0; l.num_variables() - 1], &ok));
        let short = Multipliers {
            lambda: vec![0.0; 3],
            ..ok.clone()
        };
        assert!(!l.fits(&vec![0.0; l.num_variables()], &short));
    }
}
