"""The MuJoCo plant at rest against MODEL.md's statics (E1-E6).

R1's box is set on its vertex A at θ_O = 10°, the tool on B at θ_T = 135°,
and the gripper commanded where MODEL.md's statics put it: p_S + F_G / K
with F_G from E4, E5, its angle such that the pads do not twist. After the
scene settles, the contact forces MuJoCo reports at A and B must be the
statics' at the pose it settled in: E3 and E6 (a 2x2 linear system) give
F_TO, E1, E2 give F_E. The tolerance, 3 % of the object's weight, is the
pads' residual torque (E6 has none) and the soft contacts' settling.
"""
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import plant  # noqa: E402
import spec  # noqa: E402


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def rot(th, v):
    c, s = math.cos(th), math.sin(th)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def statics(sc, th_o, th_t, p_a):
    """MODEL.md's forces at a pose: F_TO (E3, E6), F_E (E1, E2), F_G (E4, E5)."""
    g_o = np.array([0.0, -sc.mass * sc.g])
    g_t = np.array([0.0, -sc.tool_mass * sc.g])
    p_b = p_a + rot(th_o, sc.r_b_o)
    p_o = p_a + rot(th_o, sc.r_o_o)
    p_s = p_b - rot(th_t, sc.tool_tip)
    p_t = p_s + rot(th_t, sc.tool_com)
    # E3: (p_B - p_A) × F + (p_O - p_A) × G_O = 0
    # E6: (p_B - p_S) × (-F) + (p_T - p_S) × G_T = 0
    r_ab, r_sb = p_b - p_a, p_b - p_s
    m = np.array([[-r_ab[1], r_ab[0]], [r_sb[1], -r_sb[0]]])
    rhs = np.array([-cross(p_o - p_a, g_o), -cross(p_t - p_s, g_t)])
    f_to = np.linalg.solve(m, rhs)
    return f_to, -f_to - g_o, f_to - g_t, p_s


def test_contact_forces_at_rest_are_model_md_statics():
    sc = spec.load()
    th_o, th_t = math.radians(10.0), sc.start[1]
    p_a = np.array(sc.p_a)
    f_to, f_e, f_g, p_s = statics(sc, th_o, th_t, p_a)
    # The pose is one the statics hold: A and B inside their friction cones.
    assert abs(f_e[0]) < sc.mu_a * f_e[1] and f_e[1] > 0
    p = plant.Plant(sc, plant.Disturbances(object_tilt=th_o))
    # Place the tool on B at θ_T and command the gripper the statics' force.
    q = p.data.qpos
    q[p.qt[0]], q[p.qt[1]], q[p.qt[2]] = p_s[0], p_s[1], th_t
    p.rest = th_t - sc.start[2]
    p.grip = "pivot"
    p.p_g = tuple(p_s + f_g / plant.GRASP_STIFFNESS)
    for _ in range(3000):
        p.step()
    t = p.truth()
    # It stayed where it was put (the statics hold it there).
    assert abs(t["theta_o"] - th_o) < math.radians(0.5), math.degrees(t["theta_o"])
    assert t["slide_a"] < 5e-4 and t["contact_b"]
    a_now = np.array(p.p_a0) + np.array([q[p.qo[0]], q[p.qo[1]]])
    f_to, f_e, _, _ = statics(sc, t["theta_o"], t["theta_t"], a_now)
    got = p.contact_forces()
    tol = 0.03 * sc.mass * sc.g
    assert np.all(np.abs(got["b"] - f_to) < tol), (got["b"], f_to)
    assert np.all(np.abs(got["a"] - f_e) < tol), (got["a"], f_e)
    # And E1, E2 between MuJoCo's own forces: nothing else holds the object.
    g_o = np.array([0.0, -sc.mass * sc.g])
    assert np.all(np.abs(got["a"] + got["b"] + g_o) < tol)


def test_the_pads_slip_at_the_grips_torsional_friction():
    # Firm: (2/3) μ_C N a over two pads holds the tool's weight (0.039 N m
    # on R1); pivot does not.
    sc = spec.load()
    weight = sc.tool_mass * sc.g * math.hypot(*sc.tool_com)
    assert plant.slip_torque(sc.mu_c, "firm") > weight > plant.slip_torque(sc.mu_c, "pivot")
