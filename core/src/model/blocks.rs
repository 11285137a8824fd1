//! The model's blocks (MODEL.md "Constraints" and costs), each written once,
//! generic over the scalar so that the NLP layer derives them exactly.
//!
//! Knot variables z = (θ_O, θ_T, θ_G, g_x, g_y, e_x, e_y, t_x, t_y):
//! θ_O object angle about A, θ_T tool angle, θ_G gripper angle,
//! w_G = (g_x, g_y) gripper force on the tool (frame G),
//! w_E = (e_x, e_y) table force on the object at A (frame W),
//! w_TO = (t_x, t_y) tool force on the object at B (frame T).
use super::geometry::{cross, rot, turn, turn_c};
use super::scenario::Scenario;
use crate::nlp::{Block, Scalar};

/// Variables per knot.
pub const NZ: usize = 9;

/// Where each quantity sits in a knot's variables z (shared by the blocks,
/// the trajectory and the transcription).
pub mod z {
    pub const THETA_O: usize = 0;
    pub const THETA_T: usize = 1;
    pub const THETA_G: usize = 2;
    /// w_G = (g_x, g_y).
    pub const W_G: usize = 3;
    /// w_E = (e_x, e_y).
    pub const W_E: usize = 5;
    /// w_TO = (t_x, t_y).
    pub const W_TO: usize = 7;
}
/// Statics equalities (E1-E6) per knot.
pub const N_EQ: usize = 6;
/// Cone inequalities (A, B, C, V; two each) per knot.
pub const N_CONE: usize = 8;

/// E1-E6 and the four cones at one knot.
#[derive(Debug, Clone, PartialEq)]
pub struct KnotStatics {
    m_o_g: f64,
    m_t_g: f64,
    r_b_o: [f64; 2],
    r_o_o: [f64; 2],
    r_b_t: [f64; 2],
    r_t_t: [f64; 2],
    mu: [f64; 3],
    phi_v: f64,
    rho: f64,
}

impl KnotStatics {
    pub fn new(sc: &Scenario) -> Self {
        Self {
            m_o_g: sc.object.mass * sc.g,
            m_t_g: sc.tool.mass * sc.g,
            r_b_o: sc.r_b_o(),
            r_o_o: sc.r_o_o(),
            r_b_t: sc.tool.tip,
            r_t_t: sc.tool.com,
            mu: [sc.friction.mu_a, sc.friction.mu_b, sc.friction.mu_c],
            phi_v: sc.phi_v(),
            rho: sc.rho(),
        }
    }
}

impl Block<NZ> for KnotStatics {
    fn outputs(&self) -> usize {
        N_EQ + N_CONE
    }

    fn eval<D: Scalar>(&self, z: &[D; NZ], out: &mut [D]) {
        let [th_o, th_t, th_g, gx, gy, ex, ey, tx, ty] = *z;
        let (sc_o, sc_t) = (th_o.sin_cos(), th_t.sin_cos());
        let f_to = turn(sc_t, [tx, ty]);
        let f_g = rot(th_g, [gx, gy]);
        let r_b = turn_c(sc_o, self.r_b_o); // p_B - p_A
        let r_o = turn_c(sc_o, self.r_o_o); // p_O - p_A
        let s_b = turn_c(sc_t, self.r_b_t); // p_B - p_S
        let s_t = turn_c(sc_t, self.r_t_t); // p_T - p_S
                                            // Object: force balance and moment about A (gravity (0, -m_O g) at p_O).
        out[0] = ex + f_to[0];
        out[1] = ey + f_to[1] - self.m_o_g;
        out[2] = cross(r_b, f_to) - r_o[0] * self.m_o_g;
        // Tool: force balance and moment about S (the grasp transmits no moment).
        out[3] = f_g[0] - f_to[0];
        out[4] = f_g[1] - f_to[1] - self.m_t_g;
        out[5] = -cross(s_b, f_to) - s_t[0] * self.m_t_g;
        // Friction cones at A, B, C (>= 0).
        let [mu_a, mu_b, mu_c] = self.mu;
        out[6] = ey * mu_a - ex;
        out[7] = ey * mu_a + ex;
        out[8] = ty * mu_b - tx;
        out[9] = ty * mu_b + tx;
        out[10] = gy * mu_c - gx;
        out[11] = gy * mu_c + gx;
        // Vertex cone: w_TO seen in the vertex frame V (angle θ_O + φ_V).
        let v = rot(th_t - th_o - self.phi_v, [tx, ty]);
        out[12] = v[1] * self.rho - v[0];
        out[13] = v[1] * self.rho + v[0];
    }

    fn same_structure(&self, other: &Self) -> bool {
        self == other // the same parameters at every knot of a problem
    }
}

/// Rate limit between consecutive knots: x_{k+1} - x_k (bounded by ±Δ).
/// Variables: (x_k, x_{k+1}).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimit;

impl Block<6> for RateLimit {
    fn outputs(&self) -> usize {
        3
    }
    fn eval<D: Scalar>(&self, z: &[D; 6], out: &mut [D]) {
        for i in 0..3 {
            out[i] = z[3 + i] - z[i];
        }
    }

    fn same_structure(&self, _: &Self) -> bool {
        true
    }
}

/// One knot's cost: Σ_i q_i (x_i - x̄_i)² + u_kᵀ R u_k with R = diag(r).
/// Variables: (θ_O, θ_T, θ_G, g_x, g_y). PlanTrajectory uses Q and x_g;
/// SolveMpcStep uses q = (1, 0, 0) and x̄ = (θ̄_O, ·, ·).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnotCost {
    pub q: [f64; 3],
    pub target: [f64; 3],
    pub r: [f64; 2],
    /// (w, s̄): w (θ_T − θ_G − s̄)², the grasp angle held at s̄ (off
    /// MODEL.md; w = 0 everywhere it is MODEL.md's cost).
    pub grasp: [f64; 2],
}

impl Block<5> for KnotCost {
    fn outputs(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, z: &[D; 5], out: &mut [D]) {
        let mut c = z[3] * z[3] * self.r[0] + z[4] * z[4] * self.r[1];
        if self.grasp[0] != 0.0 {
            let s = z[1] - z[2] - self.grasp[1];
            c += s * s * self.grasp[0];
        }
        for ((&x, t), q) in z.iter().zip(self.target).zip(self.q) {
            let e = x - t;
            c += e * e * q;
        }
        out[0] = c;
    }

    /// The targets do not change the structure; zero weights do.
    fn same_structure(&self, o: &Self) -> bool {
        self.q.map(|q| q == 0.0) == o.q.map(|q| q == 0.0)
            && self.r.map(|r| r == 0.0) == o.r.map(|r| r == 0.0)
            && (self.grasp[0] == 0.0) == (o.grasp[0] == 0.0)
    }
}
