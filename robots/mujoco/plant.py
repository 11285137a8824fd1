"""The scene in MuJoCo: table, object, tool, a stiffness-controlled gripper
and compliant pads, in the plane (x along the table, y up, gravity -y).

Each body moves on two slide joints and a hinge, so its generalised
coordinates are the paper's: the object's hinge sits at the pivot vertex A
(its angle is θ_O, its slides A's drift), the tool's at the grasp centre S
(its angle is θ_T, its slides S's motion). Contacts are explicit pairs with
the scenario's friction: A (object-table, μ_A) and B (tool-object, μ_B).

The gripper is not a body: like a Cartesian impedance controller it
applies F = K (p_G - p_S) - c v_S to the tool at S, and the pads apply a
torque. The pads' numbers come from a GelSlim-class gel, not from a result
(each is derived where it is set).
"""
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

# The gripper's translational stiffness K (N/m), the interface's
# `grasp_stiffness`: a Franka's Cartesian impedance runs at 200-2000 N/m;
# 500 N/m turns R1's 0.2 N push into a 0.4 mm offset. Damped at ζ = 0.7
# on the tool's mass.
GRASP_STIFFNESS = 500.0
GRASP_ZETA = 0.7

# The pads: two silicone gels (shear modulus G ≈ 0.1 MPa, Shore 00-30 to
# A-10), 3 mm thick, each gripping the tool over a patch of radius 8 mm.
# Torsion of the patch: k = G (π a⁴/2) / h per pad, 0.214 N m/rad; two pads.
GEL_SHEAR_MODULUS = 1.0e5
GEL_THICKNESS = 3.0e-3
PATCH_RADIUS = 8.0e-3
PAD_STIFFNESS = 2 * GEL_SHEAR_MODULUS * (math.pi * PATCH_RADIUS**4 / 2) / GEL_THICKNESS
# The gel's loss (tan δ ≈ 0.2 near 10 Hz): c = tan δ k / ω.
PAD_DAMPING = 0.2 * PAD_STIFFNESS / (2 * math.pi * 10.0)
# The torque at which the tool slips in the pads: Coulomb friction μ_C over
# a patch under uniform pressure, (2/3) μ_C N a per pad. A force-controlled
# gripper squeezes with N = 10 N (FIRM: holds the tool's weight, 0.039 N m
# on R1) or 2.5 N (PIVOT: it does not, so the tool pivots when B bears it).
GRIP_FORCE = {"firm": 10.0, "pivot": 2.5}


def slip_torque(mu_c, grip):
    """Two pads' torsional friction limit (N m)."""
    return 2 * (2.0 / 3.0) * mu_c * GRIP_FORCE[grip] * PATCH_RADIUS


# Physics step (s), the driver's tick (s) and the truth's sampling.
STEP = 1e-3
TICK = 0.01
SUBSTEPS = round(TICK / STEP)
# The half-depth of the planar scene's bodies along z (m).
DEPTH = 0.02
# The tool's bar: 24 mm wide, from S to its end face at ^T r_B.
TOOL_HALF_WIDTH = 0.012


@dataclass
class Push:
    """An external force on the object (an unexpected contact)."""

    at: float
    duration: float
    force: tuple  # N, W
    point: tuple = None  # object frame from A; None: the centre of mass


@dataclass
class Disturbances:
    slip: float = 0.0  # θ_S at t = 0 (rad)
    slip_at_contact: bool = False  # the slipped tool's face on B (Table I)
    object_shift: float = 0.0  # m along +x from where the planner believes A
    object_tilt: float = 0.0  # rad about A (≥ 0)
    pushes: list = field(default_factory=list)
    plant_mass: float = None  # kg, when it differs from the scenario's
    friction_scale: tuple = (1.0, 1.0)  # μ_A, μ_B as multiples


def _rot(th, v):
    c, s = math.cos(th), math.sin(th)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def _triangles(poly):
    """Ear-clipping triangulation of a simple counter-clockwise polygon
    (one convex hull per piece: MuJoCo collides meshes as convex)."""
    if _convex(poly):
        return [list(range(len(poly)))]
    idx = list(range(len(poly)))
    out = []

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    while len(idx) > 3:
        for k in range(len(idx)):
            i, j, l = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = poly[i], poly[j], poly[l]
            if cross(a, b, c) <= 1e-12:
                continue
            inside = any(
                cross(a, b, poly[m]) >= 0 and cross(b, c, poly[m]) >= 0 and cross(c, a, poly[m]) >= 0
                for m in idx if m not in (i, j, l)
            )
            if not inside:
                out.append([i, j, l])
                idx.pop(k)
                break
        else:
            raise ValueError("object.polygon: not a simple counter-clockwise polygon")
    out.append(idx)
    return out


def _convex(p):
    n = len(p)
    return all(
        (p[(i + 1) % n][0] - p[i][0]) * (p[(i + 2) % n][1] - p[(i + 1) % n][1])
        - (p[(i + 1) % n][1] - p[i][1]) * (p[(i + 2) % n][0] - p[(i + 1) % n][0]) >= -1e-12
        for i in range(n)
    )


def mjcf(spec, d):
    """The scene as MJCF; the object's body origin at A, the tool's at S."""
    mass = d.plant_mass if d.plant_mass is not None else spec.mass
    mu_a = spec.mu_a * d.friction_scale[0]
    mu_b = spec.mu_b * d.friction_scale[1]
    a = spec.polygon[spec.pivot]
    pts = [(p[0] - a[0], p[1] - a[1]) for p in spec.polygon]
    w = max(p[0] for p in pts) - min(p[0] for p in pts)
    h = max(p[1] for p in pts) - min(p[1] for p in pts)
    meshes, geoms = [], []
    for k, tri in enumerate(_triangles(pts)):
        verts = " ".join(f"{pts[i][0]} {pts[i][1]} {z}" for i in tri for z in (-DEPTH, DEPTH))
        meshes.append(f'<mesh name="object{k}" vertex="{verts}"/>')
        geoms.append(f'<geom name="object{k}" type="mesh" mesh="object{k}"/>')
    tip = spec.tool_tip
    length = max(abs(tip[1]), 1e-3)
    m_t = spec.tool_mass
    # The bodies turn about z only: I_zz is what acts (the others are set
    # equal to keep MuJoCo's inertia valid).
    i_o = mass * (w * w + h * h) / 12.0
    i_t = m_t * length * length / 12.0
    def friction(mu):
        return f'friction="{mu} {mu} 0.001 0.0001 0.0001"'

    pairs = [("table", f"object{k}", mu_a) for k in range(len(meshes))]
    pairs += [("tool", f"object{k}", mu_b) for k in range(len(meshes))]
    pairs.append(("tool", "table", mu_a))
    pair_xml = "\n    ".join(
        f'<pair geom1="{g1}" geom2="{g2}" condim="3" {friction(mu)} solref="0.004 1" solimp="0.95 0.99 0.0005"/>'
        for g1, g2, mu in pairs
    )
    p_a = (spec.p_a[0] + d.object_shift, spec.p_a[1])
    return f"""
<mujoco model="tactool-{spec.name}">
  <compiler angle="radian"/>
  <option timestep="{STEP}" gravity="0 {-spec.g} 0" cone="elliptic" impratio="10" integrator="implicitfast"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <asset>
    {"".join(meshes)}
  </asset>
  <worldbody>
    <geom name="table" type="box" pos="{p_a[0]} {p_a[1] - 0.05} 0" size="2 0.05 {DEPTH * 2}"/>
    <body name="object" pos="{p_a[0]} {p_a[1]} 0">
      <joint name="object_x" type="slide" axis="1 0 0"/>
      <joint name="object_y" type="slide" axis="0 1 0"/>
      <joint name="object_th" type="hinge" axis="0 0 1"/>
      <inertial pos="{spec.r_o_o[0]} {spec.r_o_o[1]} 0" mass="{mass}" diaginertia="{i_o} {i_o} {i_o}"/>
      {"".join(geoms)}
    </body>
    <body name="tool" pos="0 0 0">
      <joint name="tool_x" type="slide" axis="1 0 0"/>
      <joint name="tool_y" type="slide" axis="0 1 0"/>
      <joint name="tool_th" type="hinge" axis="0 0 1"/>
      <inertial pos="{spec.tool_com[0]} {spec.tool_com[1]} 0" mass="{m_t}" diaginertia="{i_t} {i_t} {i_t}"/>
      <geom name="tool" type="box" pos="{tip[0]} {tip[1] - length / 2} 0" size="{TOOL_HALF_WIDTH} {length / 2} {DEPTH}"/>
    </body>
  </worldbody>
  <contact>
    {pair_xml}
  </contact>
</mujoco>
"""


class Plant:
    """The scene, stepped a physics step at a time under the gripper's
    command (p_G, θ_G) and grip."""

    def __init__(self, spec, d=None):
        d = d or Disturbances()
        self.spec, self.d = spec, d
        self.model = mujoco.MjModel.from_xml_string(mjcf(spec, d))
        self.data = mujoco.MjData(self.model)
        j = lambda n: self.model.joint(n).qposadr[0]  # noqa: E731
        self.qo = [j("object_x"), j("object_y"), j("object_th")]
        self.qt = [j("tool_x"), j("tool_y"), j("tool_th")]
        self.vo = [self.model.joint(n).dofadr[0] for n in ("object_x", "object_y", "object_th")]
        self.vt = [self.model.joint(n).dofadr[0] for n in ("tool_x", "tool_y", "tool_th")]
        self.tool_geom = self.model.geom("tool").id
        self.object_geoms = {g for g in range(self.model.ngeom) if self.model.geom(g).name.startswith("object")}
        self.table_geom = self.model.geom("table").id
        th_o0, th_t0, th_g0 = spec.start
        tilt = max(d.object_tilt, 0.0)
        self.p_a0 = (spec.p_a[0] + d.object_shift, spec.p_a[1])
        self.data.qpos[self.qo[2]] = th_o0 + tilt
        # The tool: its end face 0.2 mm into B, at the plan's angle or the
        # slipped one (a slip before contact turns it about S, its tip off B).
        theta_t = th_t0 + d.slip
        touching = theta_t if d.slip_at_contact else th_t0
        rb = _rot(th_o0 + tilt, spec.r_b_o)
        p_b = (self.p_a0[0] + rb[0], self.p_a0[1] + rb[1])
        tip = _rot(touching, spec.tool_tip)
        into = _rot(touching, (0.0, -2e-4))
        p_s = (p_b[0] - tip[0] - into[0], p_b[1] - tip[1] - into[1])
        self.data.qpos[self.qt[0]], self.data.qpos[self.qt[1]] = p_s
        self.data.qpos[self.qt[2]] = theta_t
        mujoco.mj_forward(self.model, self.data)
        self.p_g = p_s
        self.theta_g = th_g0
        self.grip = "firm"
        # The pads' rest angle θ_T - θ_G (moves when the tool slips), and
        # δ = θ_T - θ_G of the plan's start (θ_S = 0).
        self.rest = theta_t - th_g0
        self.delta0 = th_t0 - th_g0
        self.k = GRASP_STIFFNESS
        self.c = 2 * GRASP_ZETA * math.sqrt(GRASP_STIFFNESS * spec.tool_mass)
        self.last_force = (0.0, 0.0)

    @property
    def t(self):
        return self.data.time

    def step(self):
        """One physics step; the gripper's force on the tool in it."""
        q, v = self.data.qpos, self.data.qvel
        p_s = (q[self.qt[0]], q[self.qt[1]])
        v_s = (v[self.vt[0]], v[self.vt[1]])
        theta_t, w_t = q[self.qt[2]], v[self.vt[2]]
        f = (self.k * (self.p_g[0] - p_s[0]) - self.c * v_s[0],
             self.k * (self.p_g[1] - p_s[1]) - self.c * v_s[1])
        # The pads: elastic twist up to the grip's torsional friction, then
        # slip (the rest angle follows).
        limit = slip_torque(self.spec.mu_c, self.grip) / PAD_STIFFNESS
        twist = self.theta_g + self.rest - theta_t
        if abs(twist) > limit:
            self.rest -= twist - math.copysign(limit, twist)
        torque = PAD_STIFFNESS * (self.theta_g + self.rest - theta_t) - PAD_DAMPING * w_t
        qf = self.data.qfrc_applied
        qf[:] = 0.0
        # Slides then hinge at S: a force at S is the slides' generalised force.
        qf[self.vt[0]], qf[self.vt[1]], qf[self.vt[2]] = f[0], f[1], torque
        t = self.data.time
        for p in self.d.pushes:
            if p.at <= t < p.at + p.duration:
                r = p.point if p.point is not None else self.spec.r_o_o
                rw = _rot(q[self.qo[2]], r)
                qf[self.vo[0]] += p.force[0]
                qf[self.vo[1]] += p.force[1]
                qf[self.vo[2]] += rw[0] * p.force[1] - rw[1] * p.force[0]
        mujoco.mj_step(self.model, self.data)
        return f

    def contact_b(self):
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            pair = {c.geom1, c.geom2}
            if self.tool_geom in pair and pair & self.object_geoms and c.dist <= 1e-4:
                return True
        return False

    def contact_forces(self):
        """Total contact force on the object at A (from the table) and at B
        (from the tool), W (N): MuJoCo's own, for the statics check."""
        out = {"a": np.zeros(2), "b": np.zeros(2)}
        f6 = np.zeros(6)
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            pair = {c.geom1, c.geom2}
            if not pair & self.object_geoms:
                continue
            mujoco.mj_contactForce(self.model, self.data, i, f6)
            # The contact frame's rows are the normal (from geom1 to geom2)
            # and the tangents, in W; the force is geom1's on geom2.
            fw = c.frame.reshape(3, 3).T @ f6[:3]
            on_object = fw if c.geom2 in self.object_geoms else -fw
            key = "a" if self.table_geom in pair else "b"
            out[key] += on_object[:2]
        return out

    def truth(self):
        q = self.data.qpos
        th_o, th_t = q[self.qo[2]], q[self.qt[2]]
        a = (self.p_a0[0] + q[self.qo[0]], self.p_a0[1] + q[self.qo[1]])
        p_s = (q[self.qt[0]], q[self.qt[1]])
        rb = _rot(th_o, self.spec.r_b_o)
        tip = _rot(th_t, self.spec.tool_tip)
        return {
            "t": self.data.time,
            "theta_o": th_o,
            "theta_t": th_t,
            "theta_g": self.theta_g,
            "theta_s": th_t - self.theta_g - self.delta0,
            "p_g": self.p_g,
            "p_s": p_s,
            "contact_b": self.contact_b(),
            "slide_a": math.hypot(a[0] - self.p_a0[0], a[1] - self.p_a0[1]),
            "lift_a": a[1] - self.p_a0[1],
            "slide_b": math.hypot(a[0] + rb[0] - p_s[0] - tip[0], a[1] + rb[1] - p_s[1] - tip[1]),
        }
