#!/usr/bin/env python3
"""tactool's robot interface (tactool.robot.v1.Robot) over a MuJoCo plant.

The worked example of docs/ROBOT.md: a robot server written against the
proto alone, as a lab connects its own arm. The plant is plant.py (MuJoCo),
the pads gel.py; the driver moves the commanded pose linearly over each
command's duration, 10 ms a tick, like `tactool mock-robot`.

    pip install -r robots/mujoco/requirements.txt
    python3 robots/mujoco/server.py --listen 127.0.0.1:50062 &
    tactool daemon --robot 127.0.0.1:50062 --tactile-model mujoco-model.json

`calibrate` writes the pads' calibration run for `tactool calibrate --data`.
"""
import argparse
import collections
import itertools
import json
import math
import os
import signal
import sys
import tempfile
import threading
import time
from concurrent import futures
from pathlib import Path

import grpc
import numpy as np
from grpc_tools import protoc

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import gel  # noqa: E402
import plant as plant_mod  # noqa: E402
import spec as spec_mod  # noqa: E402

PROTO_ROOT = HERE.parents[1] / "proto"

# The command limits of `tactool mock-robot` (core/src/robot/sim_robot.rs):
# the same requests are refused with the same codes.
WORKSPACE = 1.0
MAX_DURATION = 60.0
MAX_SPEED = 1.0
MAX_TURN = 2 * math.pi
MAX_ADVANCE = 60.0
TRUTH_PAGE = 10_000
MAX_TRUTH = 360_000
# The reported wrench's noise (N, each axis), as the mock robot's.
WRENCH_NOISE = 0.02


def load_stubs():
    """robot_pb2 / robot_pb2_grpc generated from proto/ into a temporary
    directory, so that they always match the interface."""
    out = tempfile.mkdtemp(prefix="tactool-mujoco-stubs-")
    include = os.path.join(os.path.dirname(protoc.__file__), "_proto")
    rc = protoc.main(["grpc_tools.protoc", f"-I{PROTO_ROOT}", f"-I{include}",
                      f"--python_out={out}", f"--grpc_python_out={out}",
                      str(PROTO_ROOT / "tactool" / "robot" / "v1" / "robot.proto")])
    if rc != 0:
        sys.exit(f"protoc failed ({rc}) on {PROTO_ROOT}")
    sys.path.insert(0, out)
    from tactool.robot.v1 import robot_pb2, robot_pb2_grpc  # noqa: E402
    return robot_pb2, robot_pb2_grpc


pb, pb_grpc = load_stubs()


class Refused(Exception):
    """A request the robot refuses: INVALID_ARGUMENT with this message."""


class Robot:
    """The plant with its driver, pads and logs; every method under `lock`."""

    def __init__(self, spec, d, seed, tactile_hz):
        self.plant = plant_mod.Plant(spec, d)
        self.rng = np.random.default_rng(seed)
        self.wrench_rng = np.random.default_rng(seed ^ 0x5752454E4348)
        self.reference = gel.frame(0.0, self.rng)
        now = self.plant.truth()
        self.frame = gel.frame(now["theta_s"], self.rng)
        self.frame_t = 0.0
        self.period = 1.0 / tactile_hz
        self.next_frame = self.period
        pose = (self.plant.p_g, self.plant.theta_g)
        self.segment = (pose, pose, 0.0, 0.0)
        # The newest hour; `recorded` counts every sample since the start.
        self.truth = collections.deque([now], maxlen=MAX_TRUTH)
        self.recorded = 1
        self.mean_force = (0.0, 0.0)
        self.lock = threading.Lock()
        self.new_frame = threading.Condition(self.lock)

    def tick(self):
        """One driver tick: the commanded pose along the segment, physics,
        a tactile frame when one is due, a truth sample."""
        p = self.plant
        t = self.truth[-1]["t"] + plant_mod.TICK
        (p0, a0), (p1, a1), t0, dur = self.segment
        s = min(max((t - t0) / dur, 0.0), 1.0) if dur > 0 else 1.0
        p.p_g = (p0[0] + s * (p1[0] - p0[0]), p0[1] + s * (p1[1] - p0[1]))
        p.theta_g = a0 + s * (a1 - a0)
        fx = fy = 0.0
        for _ in range(plant_mod.SUBSTEPS):
            f = p.step()
            fx, fy = fx + f[0], fy + f[1]
        # The arm low-passes its wrench estimate: the mean over the tick.
        self.mean_force = (fx / plant_mod.SUBSTEPS, fy / plant_mod.SUBSTEPS)
        now = p.truth()
        now["t"] = t  # the driver's clock, free of the steps' rounding
        if t + 1e-9 >= self.next_frame:
            self.frame = gel.frame(now["theta_s"], self.rng)
            self.frame_t = t
            self.next_frame += self.period
            self.new_frame.notify_all()
        self.truth.append(now)
        self.recorded += 1

    def wait(self, seconds):
        for _ in range(max(0, round(seconds / plant_mod.TICK))):
            self.tick()

    def command(self, p_g, theta_g, grip, duration):
        if not all(math.isfinite(v) for v in p_g) or math.hypot(*p_g) > WORKSPACE:
            raise Refused(f"command: p_g = [{p_g[0]}, {p_g[1]}]: outside the workspace "
                          f"(within {WORKSPACE} m of the origin)")
        if not (math.isfinite(theta_g) and abs(theta_g) <= 2 * math.pi):
            raise Refused(f"command: theta_g = {theta_g}: must be within ±2π rad")
        if not (math.isfinite(duration) and 0.0 <= duration <= MAX_DURATION):
            raise Refused(f"command: duration = {duration}: must be within [0, {MAX_DURATION}] s")
        (fp, fa) = (self.plant.p_g, self.plant.theta_g)
        over = max(duration, plant_mod.TICK)
        if (math.hypot(p_g[0] - fp[0], p_g[1] - fp[1]) / over > MAX_SPEED
                or abs(theta_g - fa) / over > MAX_TURN):
            raise Refused(f"command: from p_g = [{fp[0]}, {fp[1]}], θ_G = {fa} to "
                          f"[{p_g[0]}, {p_g[1]}], {theta_g} in {duration} s: faster than "
                          f"{MAX_SPEED} m/s or {MAX_TURN} rad/s")
        self.plant.grip = grip
        self.segment = ((fp, fa), (p_g, theta_g), self.truth[-1]["t"], duration)

    def wrench(self):
        n = self.wrench_rng.standard_normal(2) * WRENCH_NOISE
        return (self.mean_force[0] + n[0], self.mean_force[1] + n[1])


def vec2(v):
    return pb.Vec2(x=float(v[0]), y=float(v[1]))


def truth_msg(s):
    return pb.Truth(t=s["t"], theta_o=s["theta_o"], theta_t=s["theta_t"], theta_g=s["theta_g"],
                    theta_s=s["theta_s"], p_g=vec2(s["p_g"]), p_s=vec2(s["p_s"]),
                    contact_b=bool(s["contact_b"]), slide_a=s["slide_a"], slide_b=s["slide_b"],
                    lift_a=s["lift_a"])


def frame_msg(t, f):
    return pb.TactileFrame(t=t, displacement=[vec2(u) for u in f])


class Service(pb_grpc.RobotServicer):
    def __init__(self, robot, lockstep, stop):
        self.r, self.lockstep, self.stop = robot, lockstep, stop

    def _state(self):
        r = self.r
        now = r.truth[-1]
        return pb.RobotState(t=now["t"], p_s=vec2(now["p_s"]), theta_g=now["theta_g"],
                             commanded_p_g=vec2(r.plant.p_g), commanded_theta_g=r.plant.theta_g,
                             truth=truth_msg(now), tactile_t=r.frame_t, wrench=vec2(r.wrench()))

    def GetInfo(self, request, context):
        with self.r.lock:
            return pb.Info(clock=pb.LOCKSTEP if self.lockstep else pb.REAL_TIME,
                           tactile_hz=1.0 / self.r.period,
                           marker_rest=[vec2(p) for p in gel.REST],
                           reference=frame_msg(0.0, self.r.reference),
                           grasp_stiffness=plant_mod.GRASP_STIFFNESS, has_truth=True,
                           max_speed=MAX_SPEED, max_turn=MAX_TURN)

    def GetState(self, request, context):
        with self.r.lock:
            return self._state()

    def StreamTactile(self, request, context):
        last = None
        while context.is_active() and not self.stop.is_set():
            with self.r.new_frame:
                if self.r.frame_t == last:
                    self.r.new_frame.wait(timeout=0.1)
                if self.r.frame_t == last:
                    continue
                last = self.r.frame_t
                msg = frame_msg(last, self.r.frame)
            yield msg

    def Command(self, request, context):
        grips = {pb.FIRM: "firm", pb.PIVOT: "pivot"}
        if request.grip not in grips:
            context.abort(grpc.StatusCode.INVALID_ARGUMENT,
                          f"grip = {request.grip}: must be FIRM or PIVOT")
        if not request.HasField("p_g"):
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, "p_g is required")
        with self.r.lock:
            try:
                self.r.command((request.p_g.x, request.p_g.y), request.theta_g,
                               grips[request.grip], request.duration)
            except Refused as e:
                context.abort(grpc.StatusCode.INVALID_ARGUMENT, str(e))
        return pb.CommandReply()

    def Advance(self, request, context):
        if not self.lockstep:
            context.abort(grpc.StatusCode.FAILED_PRECONDITION,
                          "this robot runs in real time; Advance needs --clock lockstep")
        s = request.seconds
        if not (math.isfinite(s) and 0.0 <= s <= MAX_ADVANCE):
            context.abort(grpc.StatusCode.INVALID_ARGUMENT,
                          f"seconds = {s}: must be within [0, {MAX_ADVANCE}]")
        with self.r.lock:
            self.r.wait(s)
            return self._state()

    def GetTruthLog(self, request, context):
        limit = TRUTH_PAGE if request.limit == 0 else min(request.limit, TRUTH_PAGE)
        with self.r.lock:
            total = self.r.recorded
            dropped = total - len(self.r.truth)
            first = max(request.offset, dropped)
            skip = first - dropped
            page = list(itertools.islice(self.r.truth, skip, skip + limit))
            return pb.TruthLog(samples=[truth_msg(s) for s in page], total=total, offset=first)


def run_realtime(robot, stop):
    """Steps the plant with the wall clock until `stop`."""
    nxt = time.monotonic()
    while not stop.is_set():
        nxt += plant_mod.TICK
        with robot.lock:
            robot.tick()
        now = time.monotonic()
        if nxt > now:
            time.sleep(nxt - now)
        elif now - nxt > 1.0:
            nxt = now  # far behind (a suspended process): do not race


def disturbances(a):
    pushes = [plant_mod.Push(at=t, duration=a.push_duration, force=(a.push_force, 0.0),
                             point=a.push_point) for t in a.push_at]
    return plant_mod.Disturbances(
        slip=math.radians(a.slip_deg), slip_at_contact=a.slip_at == "contact",
        object_shift=a.object_shift_m, object_tilt=math.radians(a.object_tilt_deg),
        pushes=pushes, plant_mass=a.plant_mass_kg, friction_scale=tuple(a.friction_scale))


def within(lo, hi, kind=float):
    def parse(v):
        try:
            x = kind(v)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{v!r} is not a number") from None
        if not (math.isfinite(x) and lo <= x <= hi):
            raise argparse.ArgumentTypeError(f"{v} is outside [{lo}, {hi}]")
        return x
    return parse


def pair(v):
    try:
        x, y = (float(s) for s in v.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{v!r}: expected X,Y") from None
    return (x, y)


def times(v):
    return [within(0.0, 3600.0)(s) for s in v.split(",") if s]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd")
    cal = sub.add_parser("calibrate", help="write the pads' calibration run (JSON) for `tactool calibrate --data`")
    cal.add_argument("--out", default="mujoco-calibration.json")
    cal.add_argument("--seed", type=int, default=1)
    cal.add_argument("--samples", type=within(10, 100000, int), default=300)
    cal.add_argument("--range-deg", type=within(1.0, 90.0), default=15.0)
    ap.add_argument("--listen", default="127.0.0.1:50062",
                    help="address (port 0: any free port; the first line on stdout says which)")
    ap.add_argument("--clock", choices=["lockstep", "realtime"], default="lockstep")
    ap.add_argument("--scenario", help="scenario TOML (default: R1) or a resolved spec (.json)")
    ap.add_argument("--slip-deg", type=within(-30.0, 30.0), default=0.0)
    ap.add_argument("--slip-at", choices=["before", "contact"], default="before")
    ap.add_argument("--push-at", type=times, default=[], help="push the object at these times (s), comma-separated")
    ap.add_argument("--push-duration", type=within(0.001, 60.0), default=0.2)
    ap.add_argument("--push-force", type=within(-20.0, 20.0), default=-0.5, help="N, world x")
    ap.add_argument("--push-point", type=pair, default=None, help="X,Y in the object's frame from A")
    ap.add_argument("--plant-mass-kg", type=within(1e-3, 100.0), default=None)
    ap.add_argument("--friction-scale", type=within(0.1, 10.0), nargs=2, default=[1.0, 1.0],
                    metavar=("MU_A", "MU_B"))
    ap.add_argument("--object-shift-m", type=within(-0.05, 0.05), default=0.0)
    ap.add_argument("--object-tilt-deg", type=within(0.0, 10.0), default=0.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tactile-hz", type=within(1.0, 1000.0), default=30.0)
    a = ap.parse_args(argv)
    if a.cmd == "calibrate":
        data = gel.calibration(a.seed, a.samples, math.radians(a.range_deg))
        Path(a.out).write_text(json.dumps(data))
        print(f"wrote {len(data['samples'])} samples to {a.out}")
        return 0
    try:
        sc = spec_mod.load(a.scenario)
        robot = Robot(sc, disturbances(a), a.seed, a.tactile_hz)
    except (spec_mod.SpecError, ValueError) as e:
        print(f"mujoco robot: {e}", file=sys.stderr)
        return 2
    stop = threading.Event()
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=8))
    pb_grpc.add_RobotServicer_to_server(Service(robot, a.clock == "lockstep", stop), server)
    port = server.add_insecure_port(a.listen)
    if port == 0:
        print(f"mujoco robot: cannot listen on {a.listen}", file=sys.stderr)
        return 1
    server.start()
    host = a.listen.rsplit(":", 1)[0]
    print(f"listening on {host}:{port}", flush=True)
    driver = None
    if a.clock == "realtime":
        driver = threading.Thread(target=run_realtime, args=(robot, stop), daemon=True)
        driver.start()
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda *_: stop.set())
    stop.wait()
    server.stop(grace=1.0).wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
