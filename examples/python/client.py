#!/usr/bin/env python3
"""A Python client for tactool's Planner service.

Plans R1, then runs a few receding-horizon MPC steps on a perfect plant,
carrying each response's primal-dual solution into the next request as the
warm start. Stubs are generated from ../../proto at start-up (grpcio-tools),
so they always match the server.

    pip install -r examples/python/requirements.txt
    tactool serve &                      # 127.0.0.1:50051
    python3 examples/python/client.py --steps 5
"""
import argparse
import json
import math
import os
import sys
import tempfile

import grpc
from grpc_tools import protoc

HERE = os.path.dirname(os.path.abspath(__file__))
PROTO_ROOT = os.path.join(HERE, "..", "..", "proto")


def load_stubs():
    """Generates planner_pb2 / planner_pb2_grpc into a temporary directory."""
    out = tempfile.mkdtemp(prefix="tactool-stubs-")
    include = os.path.join(os.path.dirname(protoc.__file__), "_proto")
    rc = protoc.main([
        "grpc_tools.protoc",
        f"-I{PROTO_ROOT}",
        f"-I{include}",
        f"--python_out={out}",
        f"--grpc_python_out={out}",
        os.path.join(PROTO_ROOT, "tactool", "v1", "planner.proto"),
    ])
    if rc != 0:
        sys.exit(f"protoc failed ({rc}) on {PROTO_ROOT}")
    sys.path.insert(0, out)
    from tactool.v1 import planner_pb2, planner_pb2_grpc  # noqa: E402
    return planner_pb2, planner_pb2_grpc


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--server", default="127.0.0.1:50051", help="host:port of tactool serve")
    ap.add_argument("--steps", type=int, default=5, help="MPC steps after the plan")
    ap.add_argument("--slip-deg", type=float, default=10.0, help="tool slip added at the first step")
    ap.add_argument("--knot", type=int, default=20, help="plan knot the MPC starts at")
    ap.add_argument("--timeout", type=float, default=30.0, help="deadline per call (s)")
    args = ap.parse_args()

    pb, rpc = load_stubs()
    stub = rpc.PlannerStub(grpc.insecure_channel(args.server))
    r1 = pb.ScenarioRef(name="box_stick")
    try:
        plan = stub.PlanTrajectory(pb.PlanRequest(scenario=r1), timeout=args.timeout)
    except grpc.RpcError as e:
        sys.exit(f"PlanTrajectory: {e.code().name}: {e.details()}")
    theta = [k.theta_o for k in plan.knots]
    k0 = plan.knots[args.knot]
    x_hat = pb.State(theta_o=k0.theta_o, theta_t=k0.theta_t + math.radians(args.slip_deg), theta_g=k0.theta_g)
    # The plan's multipliers belong to another problem (terminal constraint,
    # other cost): warm-start the first step from the plan's primal only.
    solution = pb.Solution(horizon=plan.solution.horizon, x=plan.solution.x)
    shift = args.knot
    steps = []
    for j in range(args.steps + 1):
        req = pb.MpcRequest(
            scenario=r1,
            x_hat=x_hat,
            plan=pb.PlanReference(plan_theta_o=theta, knot=args.knot + j),
            warm_start=solution,
            warm_start_shift=shift,
        )
        try:
            step = stub.SolveMpcStep(req, timeout=args.timeout)
        except grpc.RpcError as e:
            sys.exit(f"SolveMpcStep {j}: {e.code().name}: {e.details()}")
        s = step.summary
        steps.append({"iterations": s.iterations, "objective": s.objective, "solve_ms": s.solve_ms,
                      "command_theta_g": step.command.theta_g})
        x_hat = step.command.x_1          # a perfect plant: the robot reaches x_1
        solution, shift = step.solution, 1
    print(json.dumps({
        "plan": {"status": pb.SolveStatus.Name(plan.summary.status), "objective": plan.summary.objective,
                 "iterations": plan.summary.iterations, "knots": len(plan.knots)},
        "mpc": steps,
    }))


if __name__ == "__main__":
    main()
