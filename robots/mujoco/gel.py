"""The pads' marker frames, from the tool's rotation in the grasp.

Markers printed on each gel (a 7 x 9 grid, 1.6 mm apart) are tracked by the
pad's camera. Where the gel sticks to the tool, a marker turns with the
tool's surface about the patch's centre; toward the rim of the contact
patch the gel slips first (partial slip in torsion: the shear stress is
highest at the rim), so a marker at radius r follows only a fraction
1 / (1 + (r / PATCH_RADIUS)²) of the turn. The second pad faces the first,
so it sees the turn mirrored. Each coordinate carries the tracking's noise.

This is not the Rust plant's gel (which stiffens with the angle, tanh):
the daemon's θ_S regression must be fitted on these frames
(`python3 robots/mujoco/server.py calibrate`, then `tactool calibrate
--data FILE`).
"""
import math

import numpy as np

GRID = (7, 9)
PITCH = 1.6e-3
PATCH_RADIUS = 8.0e-3
# Sub-pixel marker tracking: 0.5 px at 40 µm a pixel.
NOISE = 2.0e-5


def rest():
    nx, ny = GRID
    cx, cy = (nx - 1) / 2, (ny - 1) / 2
    return np.array([[(i - cx) * PITCH, (j - cy) * PITCH] for j in range(ny) for i in range(nx)])


REST = rest()
_FOLLOW = 1.0 / (1.0 + (np.hypot(REST[:, 0], REST[:, 1]) / PATCH_RADIUS) ** 2)


def frame(theta_s, rng):
    """Displacements of pad 1's markers then pad 2's (m), shape (2n, 2)."""
    out = []
    for mirror in (1.0, -1.0):
        a = mirror * theta_s * _FOLLOW
        c, s = np.cos(a), np.sin(a)
        u = np.stack([c * REST[:, 0] - s * REST[:, 1] - REST[:, 0],
                      s * REST[:, 0] + c * REST[:, 1] - REST[:, 1]], axis=1)
        out.append(u + NOISE * rng.standard_normal(u.shape))
    return np.concatenate(out)


def flow_norm(f, reference):
    """The mean marker flow from `reference` (what the daemon's regression reads)."""
    return float(np.mean(np.hypot(*(f - reference).T)))


def run(seed, samples, range_rad, rest_frames=20):
    """A calibration run: the pads held still for `rest_frames`, then
    `samples` frames over ±range with θ_S known (the simulator's truth, as
    the paper's AprilTags gave)."""
    rng = np.random.default_rng(seed)
    reference = frame(0.0, rng)
    floor = float(np.mean([flow_norm(frame(0.0, rng), reference) for _ in range(rest_frames)]))
    out = []
    for i in range(samples):
        base = -range_rad + 2 * range_rad * (i + 0.5) / samples
        th = base + 0.5 * range_rad / samples * rng.standard_normal()
        out.append([flow_norm(frame(th, rng), reference), float(th)])
    return out, floor


def calibration(seed, samples=300, range_rad=math.radians(15)):
    """`tactool calibrate --data`'s input: a run to fit, and a second
    (another seed) to check the fit on."""
    fit, floor = run(seed, samples, range_rad)
    check, _ = run(seed + 1000, samples, range_rad)
    return {"samples": fit, "noise_floor": floor, "check": check}
