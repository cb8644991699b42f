#!/usr/bin/env python3
"""A simulated swarm flown against `skein serve` (docs/protocol.md).

The client is the world side: it keeps the true positions, measures ranges and/or bearings with
the scenario's noise (hello's `noise`: the range law and σ0, the bearing σ, the actuation σ_a;
every link LOS, no obstacle blocks a link here) between the pairs within the sensing range, sends
each epoch with the user's baseline, the frame's pose and the true positions as proximity
sensing, and moves the UAVs by the server's world steps plus actuation noise. It prints the
formation error (the mean distance of the UAVs to their targets, relative frame) as it flies.
Its noise is its own (numpy), so it agrees with `skein simulate` statistically, not bit for bit.

    skein serve --scenario scenarios/paper-formation-los.yaml &
    python3 examples/swarm_client.py --epochs 300

Needs python3-zmq and python3-numpy (Debian).
"""
import argparse
import json
import math
import sys

import numpy as np
import zmq


def frame_of(world):
    """The relative frame of the true positions: origin the user, x toward UAV 1 (2-D/3-D)."""
    origin = world[:, 0]
    x = world[:, 1] - origin
    x = x / np.linalg.norm(x)
    if world.shape[0] == 2:
        rotation = np.array([[x[0], x[1]], [-x[1], x[0]]])
    else:
        y = world[:, 2] - origin
        y = y - y.dot(x) * x
        y = y / np.linalg.norm(y)
        rotation = np.vstack([x, y, np.cross(x, y)])
    return origin, rotation


def epoch_message(k, dt, world, hello, noise, rng):
    dim = hello["dimension"]
    origin, rotation = frame_of(world)
    rel = rotation @ (world - origin[:, None])
    max_range = hello["max_range_m"] or math.inf
    sensing = hello["sensing"]
    readings = []
    n = world.shape[1]
    for a in range(n):
        for b in range(a + 1, n):
            delta = rel[:, a] - rel[:, b]
            d = float(np.linalg.norm(delta))
            if d > max_range or d == 0.0:
                continue
            # Row (b, a): the direction from b toward a is Δ = p_a − p_b.
            if sensing in ("ranging", "hybrid"):
                n01 = rng.standard_normal()
                if noise["range_law"] == "lognormal":
                    z = d * math.exp(noise["range_sigma0"] * n01)
                else:  # σ(d) = σ_m + σ0 d (RSS: σ_m = 0)
                    z = d + (noise.get("range_sigma_m", 0.0) + noise["range_sigma0"] * d) * n01
                if z > 0.0:
                    readings.append([b, a, "range_m", z, None])
            if sensing in ("bearing", "hybrid"):
                az = math.atan2(delta[1], delta[0]) + noise["bearing_sigma_rad"] * rng.standard_normal()
                readings.append([b, a, "azimuth_rad", math.atan2(math.sin(az), math.cos(az)), None])
                if dim == 3:
                    el = math.atan2(delta[2], math.hypot(delta[0], delta[1]))
                    el = min(max(el + noise["bearing_sigma_rad"] * rng.standard_normal(), -math.pi / 2), math.pi / 2)
                    readings.append([b, a, "elevation_rad", el, None])
    readings.append([0, 1, "baseline_m", float(rel[0, 1]), None])
    pose = {"origin": origin.tolist(), "axis_x": rotation[0].tolist()}
    if dim == 3:
        pose["axis_y"] = rotation[1].tolist()
    proximity = [[c] + world[:, c].tolist() for c in range(n)]
    message = {"skein": 1, "type": "epoch", "k": k, "t_s": k * dt, "readings": readings, "pose": pose,
               "proximity": proximity}
    return message, rel


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", default="tcp://127.0.0.1:5555", help="the server's endpoint")
    p.add_argument("--epochs", type=int, default=300, help="epochs to fly")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--range-sigma0", type=float, help="σ0 of a range (default: the scenario's LOS σ0)")
    p.add_argument("--bearing-sigma-rad", type=float, help="σ of a bearing (default: the scenario's)")
    p.add_argument("--actuation-sigma", type=float, help="σ_a per step and axis [m] (default: the scenario's)")
    p.add_argument("--timeout-s", type=float, default=10.0, help="give up on a reply after this long")
    p.add_argument("--every", type=int, default=50, help="print the formation error every this many epochs")
    p.add_argument("--require-progress", action="store_true",
                   help="exit 1 unless the formation error ends below where it started (for tests)")
    args = p.parse_args()

    rng = np.random.default_rng(args.seed)
    socket = zmq.Context.instance().socket(zmq.REQ)
    socket.setsockopt(zmq.LINGER, 0)
    socket.setsockopt(zmq.RCVTIMEO, int(args.timeout_s * 1000))
    socket.connect(args.connect)

    def ask(message):
        socket.send_string(json.dumps(message))
        reply = json.loads(socket.recv_string())
        if reply["type"] == "error":
            sys.exit(f"swarm_client: the server refused: {reply['error']}")
        return reply

    hello = ask({"skein": 1, "type": "hello"})
    world = np.array(hello["launch"], dtype=float).T  # D × (N+1), column 0 the user
    targets = np.array(hello["targets"], dtype=float).T
    dt = hello["dt_s"]
    noise = dict(hello["noise"])
    if args.range_sigma0 is not None:
        noise["range_sigma0"] = args.range_sigma0
    if args.bearing_sigma_rad is not None:
        noise["bearing_sigma_rad"] = args.bearing_sigma_rad
    if args.actuation_sigma is not None:
        noise["actuation_m"] = args.actuation_sigma
    print(f"swarm_client: {hello['scenario']}: {hello['uavs']} UAVs, {hello['sensing']}, "
          f"{hello['estimator']} estimator, {hello['policy']} policy")
    error = first = math.nan
    for k in range(args.epochs):
        message, rel = epoch_message(k, dt, world, hello, noise, rng)
        reply = ask(message)
        error = float(np.mean(np.linalg.norm(rel[:, 1:] - targets, axis=0)))
        if k == 0:
            first = error
        estimate = np.array([u["position"] for u in reply["uavs"]]).T
        estimation = float(np.sqrt(np.mean(np.sum((estimate[:, 1:] - rel[:, 2:]) ** 2, axis=0))))
        if k % args.every == 0 or k == args.epochs - 1:
            silent = ", silent " + str(reply["silent"]) if reply["silent"] else ""
            ambiguous = ", ambiguous (mirror image within 3σ)" if reply.get("ambiguous") else ""
            print(f"k={k:5d}  formation error {error:8.3f} m  estimation RMSE {estimation:7.3f} m{silent}{ambiguous}")
        steps = np.array([u["step_world"] for u in reply["uavs"]]).T
        world[:, 1:] += steps + noise["actuation_m"] * rng.standard_normal(steps.shape)
    bye = ask({"skein": 1, "type": "bye"})
    print(f"swarm_client: final formation error {error:.3f} m after {bye['epochs']} epochs "
          f"({bye['errors']} errors, {bye['dropped_readings']} readings dropped)")
    if args.require_progress and not error < first:
        sys.exit(f"swarm_client: the formation error went from {first:.3f} m to {error:.3f} m")


if __name__ == "__main__":
    main()
