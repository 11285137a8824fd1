//! The simulated robot: table, object and tool as rigid bodies in rapier2d
//! (never the planner's equations: a plant that shares the model proves
//! nothing), a gripper driven like the paper's stiffness controller, and a
//! compliant grasp that lets the tool turn (θ_S) and slips past a torque.
//!
//! - Table: a fixed box, top at y = p_A,y, friction μ_A (contact A).
//! - Object: a dynamic convex polygon, body origin at the pivot vertex A,
//!   so the body's angle is θ_O and its origin's drift is A's slide.
//! - Tool: a dynamic bar, body origin at the grasp centre S, angle θ_T; its
//!   end face holds the contact point ^T r_B; friction μ_B (contact B).
//! - Gripper: a commanded pose (p_G, θ_G). The grasp is a spring-damper
//!   from the gripper to S (stiffness K: commanding p_S + F_G/K makes the
//!   gripper push with F_G, the paper's stiffness control) and a rotational
//!   spring (the pads) whose rest angle slips when its torque exceeds a
//!   limit set by the grip ([`Grip`]): a firm grip holds the tool against
//!   its weight, a pivot grip lets it turn in the grasp as MODEL.md assumes
//!   (no moment at S).

use crate::model::geometry::{add, rot_c, sub};
use crate::model::pivots::{self, Pivot};
use crate::model::Scenario;
use rapier2d_f64::prelude::*;

/// Simulator settings (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Physics step (s).
    pub step: f64,
    /// Grasp translational stiffness K (N/m) and damping (N s/m). The
    /// gripper's force is K times a position offset, so K sets how finely
    /// force is commanded: R1 pushes with about 0.2 N, 0.4 mm at 500 N/m
    /// (at 2000 N/m, 0.1 mm, below the pads' twist at the tip, and the
    /// object fell back after a slip: measured).
    pub grasp_stiffness: f64,
    pub grasp_damping: f64,
    /// Pads' rotational stiffness (N m/rad) and damping (N m s/rad).
    pub pad_stiffness: f64,
    pub pad_damping: f64,
    /// The torque beyond which the tool turns in the grasp (N m), with a
    /// firm grip and with a pivot grip. The tool's weight pulls with up to
    /// m_T g |^T r_T| (0.039 N m on R1): the firm grip holds it, the pivot
    /// grip does not, so the tool only pivots when B supports it.
    pub hold_torque_limit: f64,
    pub pivot_torque_limit: f64,
    /// The object's mass in the plant (the planner may believe another).
    pub object_mass: Option<f64>,
    /// The plant's μ_A and μ_B as multiples of the scenario's.
    pub friction_scale: [f64; 2],
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            step: 1e-3,
            grasp_stiffness: 500.0,
            grasp_damping: 7.0,
            pad_stiffness: 1.0,
            pad_damping: 0.01,
            hold_torque_limit: 0.08,
            pivot_torque_limit: 0.02,
            object_mass: None,
            friction_scale: [1.0, 1.0],
        }
    }
}

/// Ground truth at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Truth {
    pub t: f64,
    pub theta_o: f64,
    pub theta_t: f64,
    pub theta_g: f64,
    /// The tool's rotation in the grasp relative to the start, θ_S.
    pub theta_s: f64,
    /// The commanded gripper position, and where the stiffness-controlled
    /// gripper is: the grasp centre S (what the encoders read).
    pub p_g: [f64; 2],
    pub p_s: [f64; 2],
    /// Contact B (tool-object) touching.
    pub contact_b: bool,
    /// How far vertex A has moved from its start (m).
    pub slide_a: f64,
    /// How much of that move is upwards (m): A off the table, the object on
    /// another vertex or in the air, rather than sliding along it.
    pub lift_a: f64,
    /// Distance of the object's vertex B from the tool's contact point ^T r_B
    /// (m): grows when B slides along the tool face.
    pub slide_b: f64,
}

/// How hard the gripper squeezes the tool (what a force-controlled parallel
/// gripper sets): firmly while the tool is in the air, lightly while it
/// pushes, so that it pivots in the grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Grip {
    Firm,
    Pivot,
}

/// An external push on the object: an unexpected contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    pub at: f64,
    pub duration: f64,
    /// Force (N) in W.
    pub force: [f64; 2],
    /// Where it acts, in the object's frame (origin A; `None`: the centre
    /// of mass).
    pub point: Option<[f64; 2]>,
}

/// When the tool slipped in the grasp, relative to touching B.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SlipAt {
    /// After contact (the paper's failure case 1: too much force at B turned
    /// the tool): the tool touches B with θ_S slipped, the gripper where the
    /// slipped tool's face meets B.
    Contact,
    /// Before contact: the gripper at the plan's start pose, the slipped
    /// tool's tip off B (3 cm for 10° on R1).
    #[default]
    Before,
}

/// How the scene starts, against what the planner believes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Start {
    /// θ_S at t = 0 (rad).
    pub slip: f64,
    pub slip_at: SlipAt,
    /// The object's displacement along the table (m, +x) and its tilt about
    /// A (rad, ≥ 0: the table holds it from going below) from where the
    /// planner believes it. The tool is set up on the object's actual B.
    pub object_shift: f64,
    pub object_tilt: f64,
}

/// rapier's sets and pipeline: the physics world, stepped as one.
struct World {
    gravity: Vector,
    params: IntegrationParameters,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad: BroadPhaseBvh,
    narrow: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft: SoftBodySet,
    ccd: CCDSolver,
}

impl World {
    /// A world of these bodies, nothing in contact yet.
    fn new(
        gravity: Vector,
        params: IntegrationParameters,
        bodies: RigidBodySet,
        colliders: ColliderSet,
    ) -> Self {
        Self {
            gravity,
            params,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad: BroadPhaseBvh::new(),
            narrow: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft: SoftBodySet::new(),
            ccd: CCDSolver::new(),
        }
    }

    /// One step of `params.dt`.
    fn step(&mut self) {
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad,
            &mut self.narrow,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft,
            &mut self.ccd,
            &(),
            &(),
        );
    }
}

pub struct Sim {
    cfg: SimConfig,
    world: World,
    object: RigidBodyHandle,
    tool: RigidBodyHandle,
    object_collider: ColliderHandle,
    tool_collider: ColliderHandle,
    p_a0: [f64; 2],
    /// The pivot sequence the planner derives ([`Scenario::pivots`]), and
    /// each pivot vertex from A in the body frame: the judge's reference for
    /// "A slides" on each segment.
    pivots: Vec<Pivot>,
    pivot_offsets: Vec<[f64; 2]>,
    /// Where the scenario believes A rests (the pivots' `p_a` are from it).
    p_a_model: [f64; 2],
    /// Commanded gripper pose.
    p_g: [f64; 2],
    theta_g: f64,
    grip: Grip,
    /// The pads' rest angle θ_T - θ_G (changes when the tool slips).
    grasp_rest: f64,
    /// θ_T - θ_G at the start (δ of MODEL.md, without slip).
    delta0: f64,
    pushes: Vec<Push>,
    r_b_o: [f64; 2],
    tool_tip: [f64; 2],
    t: f64,
    last_theta_t: f64,
    /// The grasp spring's force on the tool at S (W, N: what the arm's
    /// stiffness controller applies), its mean over the last
    /// [`Sim::advance`].
    mean_grip_force: [f64; 2],
}

fn v(a: [f64; 2]) -> Vector {
    Vector::new(a[0], a[1])
}

fn unwrap_near(angle: f64, near: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    angle + tau * ((near - angle) / tau).round()
}

/// The object, its origin at A (at `p_a`, turned by `tilt`), with its mass
/// and a non-convex outline as convex pieces.
fn add_object(
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    sc: &Scenario,
    mass: f64,
    (p_a, tilt): ([f64; 2], f64),
) -> (RigidBodyHandle, ColliderHandle) {
    let a = sc.object.polygon[sc.object.pivot];
    let pts: Vec<Vector> = sc.object.polygon.iter().map(|p| v(sub(*p, a))).collect();
    let (w, h) = extent(&pts);
    let object = bodies.insert(
        RigidBodyBuilder::dynamic()
            .translation(v(p_a))
            .rotation(tilt)
            .additional_mass_properties(MassProperties::new(
                v(sc.r_o_o()),
                mass,
                mass * (w * w + h * h) / 12.0,
            ))
            .can_sleep(false),
    );
    // A non-convex outline as convex pieces (its edges as the boundary).
    let n = pts.len() as u32;
    let edges: Vec<[u32; 2]> = (0..n).map(|i| [i, (i + 1) % n]).collect();
    let shape = if is_convex(&sc.object.polygon) {
        ColliderBuilder::convex_hull(&pts)
    } else {
        Some(ColliderBuilder::convex_decomposition(&pts, &edges))
    };
    let hull = shape
        .unwrap_or_else(|| ColliderBuilder::cuboid(w / 2.0, h / 2.0))
        .density(0.0)
        .friction(10.0)
        .friction_combine_rule(CoefficientCombineRule::Min);
    let collider = colliders.insert_with_parent(hull, object, bodies);
    (object, collider)
}

/// The tool, its origin at S: its tip face 0.2 mm into B (so that the
/// contact exists from the start) at the plan's tool angle, or at the
/// slipped one when the slip came after contact; a slip before contact
/// turns the tool about S, moving its tip off B. Where S starts.
fn add_tool(
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    sc: &Scenario,
    start: &Start,
    (p_a, tilt): ([f64; 2], f64),
    mu_b: f64,
) -> (RigidBodyHandle, ColliderHandle, [f64; 2]) {
    let theta_t = sc.start.theta_t + start.slip;
    let p_b = add(p_a, rot_c(tilt, sc.r_b_o()));
    let touching = match start.slip_at {
        SlipAt::Contact => theta_t,
        SlipAt::Before => sc.start.theta_t,
    };
    let p_s = sub(
        sub(p_b, rot_c(touching, sc.tool.tip)),
        rot_c(touching, [0.0, -2e-4]),
    );
    let tip = sc.tool.tip;
    let len = tip[1].abs().max(1e-3);
    let m_t = sc.tool.mass;
    let tool = bodies.insert(
        RigidBodyBuilder::dynamic()
            .translation(v(p_s))
            .rotation(theta_t)
            .additional_mass_properties(MassProperties::new(
                v(sc.tool.com),
                m_t,
                m_t * len * len / 12.0,
            ))
            .can_sleep(false),
    );
    let bar = ColliderBuilder::cuboid(0.012, len / 2.0)
        .translation(Vector::new(tip[0], tip[1] - len / 2.0))
        .density(0.0)
        .friction(mu_b)
        .friction_combine_rule(CoefficientCombineRule::Min);
    let collider = colliders.insert_with_parent(bar, tool, bodies);
    (tool, collider, p_s)
}

impl Sim {
    /// A scene at the scenario's start, the object and the tool's grasp as
    /// `start` says.
    pub fn new(sc: &Scenario, cfg: SimConfig, start: Start) -> Self {
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mu = crate::model::scenario::Friction {
            mu_a: sc.friction.mu_a * cfg.friction_scale[0],
            mu_b: sc.friction.mu_b * cfg.friction_scale[1],
            ..sc.friction
        };
        let p_a = add(sc.object.p_a, [start.object_shift, 0.0]);
        let tilt = start.object_tilt.max(0.0);
        // Table.
        let table = bodies
            .insert(RigidBodyBuilder::fixed().translation(Vector::new(p_a[0], p_a[1] - 0.05)));
        colliders.insert_with_parent(
            ColliderBuilder::cuboid(2.0, 0.05)
                .friction(mu.mu_a)
                .friction_combine_rule(CoefficientCombineRule::Min),
            table,
            &mut bodies,
        );
        let a = sc.object.polygon[sc.object.pivot];
        let mass = cfg.object_mass.unwrap_or(sc.object.mass);
        let (object, object_collider) =
            add_object(&mut bodies, &mut colliders, sc, mass, (p_a, tilt));
        let theta_t = sc.start.theta_t + start.slip;
        let (tool, tool_collider, p_s) = add_tool(
            &mut bodies,
            &mut colliders,
            sc,
            &start,
            (p_a, tilt),
            mu.mu_b,
        );
        // More solver iterations and no contact recycling: the defaults let B
        // creep millimetres along the tool face. Decimetre-sized bodies:
        // scale the tolerances.
        let params = IntegrationParameters {
            dt: cfg.step,
            num_solver_iterations: 12,
            contact_recycling: false,
            length_unit: 0.1,
            ..IntegrationParameters::default()
        };
        Self {
            cfg,
            world: World::new(Vector::new(0.0, -sc.g), params, bodies, colliders),
            object,
            tool,
            object_collider,
            tool_collider,
            p_a0: p_a,
            pivots: sc.pivots().to_vec(),
            pivot_offsets: sc
                .pivots()
                .iter()
                .map(|p| sub(sc.object.polygon[p.vertex], a))
                .collect(),
            p_a_model: sc.object.p_a,
            p_g: p_s,
            theta_g: sc.start.theta_g,
            grip: Grip::Firm,
            grasp_rest: theta_t - sc.start.theta_g,
            delta0: sc.start.theta_t - sc.start.theta_g,
            pushes: Vec::new(),
            r_b_o: sc.r_b_o(),
            tool_tip: sc.tool.tip,
            t: 0.0,
            last_theta_t: theta_t,
            mean_grip_force: [0.0; 2],
        }
    }

    pub fn add_push(&mut self, p: Push) {
        self.pushes.push(p);
    }

    /// Commands the gripper pose (position of its centre, angle).
    pub fn command(&mut self, p_g: [f64; 2], theta_g: f64) {
        if p_g.iter().all(|x| x.is_finite()) && theta_g.is_finite() {
            self.p_g = p_g;
            self.theta_g = theta_g;
        }
    }

    pub fn set_grip(&mut self, grip: Grip) {
        self.grip = grip;
    }

    pub fn commanded(&self) -> ([f64; 2], f64) {
        (self.p_g, self.theta_g)
    }

    pub fn grasp_stiffness(&self) -> f64 {
        self.cfg.grasp_stiffness
    }

    /// The force the gripper applied to the tool at S (W, N: the grasp
    /// spring and its damper), averaged over the last [`Sim::advance`], as
    /// an arm low-passes its wrench estimate: a physics step's own force
    /// rings with the tool on its spring (16 Hz) and read one step at a
    /// time put R1's mass estimate 15 % low.
    pub fn mean_grip_force(&self) -> [f64; 2] {
        self.mean_grip_force
    }

    /// Advances by `duration` seconds.
    pub fn advance(&mut self, duration: f64) {
        let steps = (duration / self.cfg.step).round().max(1.0) as usize;
        let mut sum = [0.0; 2];
        for _ in 0..steps {
            sum = add(sum, self.substep());
        }
        self.mean_grip_force = [sum[0] / steps as f64, sum[1] / steps as f64];
    }

    /// One physics step; the grasp spring's force on the tool in it.
    fn substep(&mut self) -> [f64; 2] {
        let (p_s, theta_t, v_s, w_t) = {
            let b = &self.world.bodies[self.tool];
            let p = b.translation();
            let theta_t = unwrap_near(b.rotation().angle(), self.last_theta_t);
            // Velocity of the point S (the body origin).
            let com = b.center_of_mass();
            let (vl, w) = (b.linvel(), b.angvel());
            let r = [p.x - com.x, p.y - com.y];
            ([p.x, p.y], theta_t, [vl.x - w * r[1], vl.y + w * r[0]], w)
        };
        self.last_theta_t = theta_t;
        let k = self.cfg.grasp_stiffness;
        let c = self.cfg.grasp_damping;
        let f = [
            k * (self.p_g[0] - p_s[0]) - c * v_s[0],
            k * (self.p_g[1] - p_s[1]) - c * v_s[1],
        ];
        // The pads: a rotational spring that slips past the grip's limit.
        let twist = self.theta_g + self.grasp_rest - theta_t;
        let limit = match self.grip {
            Grip::Firm => self.cfg.hold_torque_limit,
            Grip::Pivot => self.cfg.pivot_torque_limit,
        } / self.cfg.pad_stiffness;
        if twist.abs() > limit {
            self.grasp_rest -= twist - limit * twist.signum();
        }
        let torque = self.cfg.pad_stiffness * (self.theta_g + self.grasp_rest - theta_t)
            - self.cfg.pad_damping * w_t;
        {
            let b = &mut self.world.bodies[self.tool];
            b.reset_forces(true);
            b.reset_torques(true);
            b.add_force_at_point(v(f), v(p_s), true);
            b.add_torque(torque, true);
        }
        {
            let b = &mut self.world.bodies[self.object];
            b.reset_forces(true);
            b.reset_torques(true);
            for p in self
                .pushes
                .iter()
                .filter(|p| self.t >= p.at && self.t < p.at + p.duration)
            {
                match p.point {
                    None => b.add_force(v(p.force), true),
                    Some(r) => {
                        let at = add(
                            [b.translation().x, b.translation().y],
                            rot_c(b.rotation().angle(), r),
                        );
                        b.add_force_at_point(v(p.force), v(at), true);
                    }
                }
            }
        }
        self.world.step();
        self.t += self.cfg.step;
        f
    }

    /// The ground truth now.
    pub fn truth(&self) -> Truth {
        let o = &self.world.bodies[self.object];
        let tb = &self.world.bodies[self.tool];
        let a = o.translation();
        let p = tb.translation();
        let theta_t = unwrap_near(tb.rotation().angle(), self.last_theta_t);
        let contact_b = self
            .world
            .narrow
            .contact_pair(self.object_collider, self.tool_collider)
            .is_some_and(|c| c.has_any_active_contact());
        let moved = self.pivot_moved([a.x, a.y], o.rotation().angle());
        let vb = add([a.x, a.y], rot_c(o.rotation().angle(), self.r_b_o));
        let tip = add([p.x, p.y], rot_c(theta_t, self.tool_tip));
        Truth {
            slide_b: (vb[0] - tip[0]).hypot(vb[1] - tip[1]),
            t: self.t,
            theta_o: o.rotation().angle(),
            theta_t,
            theta_g: self.theta_g,
            theta_s: theta_t - self.theta_g - self.delta0,
            p_g: self.p_g,
            p_s: [p.x, p.y],
            contact_b,
            slide_a: moved[0].hypot(moved[1]),
            lift_a: moved[1],
        }
    }
}

impl Sim {
    /// How far the pivot of the segment θ_O is on has moved from where it
    /// rests (A's drift from its start on a single-pivot object), in the
    /// table's frame.
    fn pivot_moved(&self, origin: [f64; 2], theta_o: f64) -> [f64; 2] {
        let i = pivots::segment_at(&self.pivots, theta_o);
        let (vtx, rest) = match (self.pivot_offsets.get(i), self.pivots.get(i)) {
            (Some(v), Some(p)) => (*v, sub(p.p_a, self.p_a_model)),
            _ => ([0.0; 2], [0.0; 2]),
        };
        let at = add(origin, rot_c(theta_o, vtx));
        sub(at, add(self.p_a0, rest))
    }
}

/// Whether a counter-clockwise polygon is convex (no reflex vertex).
pub fn is_convex(p: &[[f64; 2]]) -> bool {
    let n = p.len();
    (0..n).all(|i| {
        let (a, b, c) = (p[i], p[(i + 1) % n], p[(i + 2) % n]);
        (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]) >= -1e-12
    })
}

fn extent(pts: &[Vector]) -> (f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pts {
        (x0, x1, y0, y1) = (x0.min(p.x), x1.max(p.x), y0.min(p.y), y1.max(p.y));
    }
    ((x1 - x0).max(1e-3), (y1 - y0).max(1e-3))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_rocked_onto_its_other_vertex_lifts_a_by_the_width_times_the_sine() {
        // R1's box (6 cm wide, A at its bottom-left corner, the body's
        // origin) turned by −10° about its bottom-right corner (0.06, 0):
        // A rises 0.06 sin 10° = 10.42 mm and moves 0.06 (1 − cos 10°) =
        // 0.91 mm along the table.
        let sc = Scenario::r1().unwrap();
        let sim = Sim::new(&sc, SimConfig::default(), Start::default());
        let th = -10f64.to_radians();
        let a = add([0.06, 0.0], rot_c(th, [-0.06, 0.0]));
        let moved = sim.pivot_moved(a, th);
        assert!(
            (moved[1] - 0.06 * 10f64.to_radians().sin()).abs() < 1e-9,
            "{moved:?}"
        );
        assert!((moved[0] - 0.06 * (1.0 - 10f64.to_radians().cos())).abs() < 1e-9);
        // At rest nothing moved.
        let rest = sim.pivot_moved([0.0, 0.0], 0.0);
        assert!(rest[0].abs() < 1e-12 && rest[1].abs() < 1e-12, "{rest:?}");
    }
}
