"""The frame's heading in a tracker's error: per step, the estimation RMSE, the RMSE once the
best turn of UAVs 2…N about the user is taken out, that turn, the RMS σ the tracker claims
(its own node covariances) and its posterior CRLB — over a few trials of one scenario
(docs/model.md, "Large swarms"). Run from the repository with the bindings built:

    PYTHONPATH=build/python python3 python/bench/heading.py scenarios/swarm-1000.yaml
        [--estimator ekf|smoother] [--trials 4] [--steps 120] [--every 10] [--launch-epochs N]
        [--reference-uav K|auto]   (UAV K of the lists numbered 1, so that it defines the frame's +x
                                    axis, or auto's choice; default: the scenario's uavs.reference)

Each column is the root mean square over the trials; the turn ψ is the least-squares rotation
about the user's z axis that carries the estimate onto the truth.
"""
import argparse
import pathlib

import numpy as np
import yaml  # python3-yaml, which python3-distributed (scripts/setup.sh) brings

import skein


def turn_deg(estimate, truth):
    """ψ [°] that best turns UAVs 2…N of `estimate` onto `truth` about the user, and the RMSE
    left after turning by it."""
    a, b = estimate[:2, 2:], truth[:2, 2:]
    psi = np.arctan2((a[0] * b[1] - a[1] * b[0]).sum(), (a * b).sum())
    c, s = np.cos(psi), np.sin(psi)
    turned = estimate[:, 1:].copy()
    turned[0, 1:], turned[1, 1:] = c * a[0] - s * a[1], s * a[0] + c * a[1]
    left = np.sqrt(((turned - truth[:, 1:]) ** 2).sum(axis=0).mean())
    return np.degrees(psi), left


def reference(value):
    """--reference-uav: an integer K or auto."""
    return value if value == "auto" else int(value)


def scenario_with(path, estimator, reference_uav=None):
    """The scenario with `estimator`, and `reference_uav` (K or "auto") as its uavs.reference
    (docs/scenario-format.md); None keeps the file's."""
    data = yaml.safe_load(pathlib.Path(path).read_text())
    data.setdefault("simulation", {})["estimator"] = estimator
    if reference_uav is not None:
        data["uavs"]["reference"] = reference_uav
    return skein.scenario_from_dict(data, str(path))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario")
    p.add_argument("--estimator", choices=("ekf", "smoother"), default="ekf")
    p.add_argument("--trials", type=int, default=4)
    p.add_argument("--steps", type=int, default=120)
    p.add_argument("--every", type=int, default=10, help="print every this many steps (and k = 1)")
    p.add_argument("--launch-epochs", type=int, default=None, help="ekf: its launch window (default: the scenario's)")
    p.add_argument("--reference-uav", type=reference, default=None,
                   help="the UAV of the lists numbered 1 (the frame's +x axis), or auto (default: the scenario's)")
    a = p.parse_args()
    try:
        s = scenario_with(a.scenario, a.estimator, a.reference_uav)
    except skein.InputError as e:
        raise SystemExit(f"heading.py: --reference-uav {a.reference_uav}: {e}")
    rows = np.zeros((a.steps + 1, 5))  # Σ over trials of rmse², turned², ψ², claimed², bound²
    for trial in range(a.trials):
        estimator = None
        if a.estimator == "ekf" and a.launch_epochs is not None:
            estimator = skein.EkfEstimator(s.sensor_model, s.obstacles,
                                           actuation_noise_m=s.control["actuation_noise_m"],
                                           launch_epochs=a.launch_epochs)
        loop = skein.ClosedLoop(s, trial, estimator)
        n = loop.truth.shape[1] - 1  # UAVs
        for k in range(a.steps + 1):
            if k > 0:
                loop.step()
            e, t = loop.estimate, loop.truth
            rmse2 = ((e[:, 1:] - t[:, 1:]) ** 2).sum(axis=0).mean()
            psi, left = turn_deg(e, t)
            claimed2 = sum(np.trace(loop.node_covariance(i)) for i in range(1, n + 1)) / n
            rows[k] += (rmse2, left ** 2, psi ** 2, claimed2, max(loop.bound_trace, 0.0) / n)
    rms = np.sqrt(rows / a.trials)
    print(f"{s.name}, {a.estimator}, {a.trials} trials, UAV 1 starting {np.linalg.norm(s.start[:, 0] - s.user):.0f} m "
          f"from the user (UAV {s.reference} of the lists): RMS over the trials [m, °]")
    print("| k | RMSE | RMSE, turn taken out | turn ψ | claimed σ | PCRLB | RMSE / PCRLB |")
    print("|---|---|---|---|---|---|---|")
    for k in range(a.steps + 1):
        if k == 1 or k % a.every == 0:
            r = rms[k]
            print(f"| {k} | {r[0]:.2f} | {r[1]:.2f} | {r[2]:.1f} | {r[3]:.2f} | {r[4]:.2f} | {r[0] / r[4]:.2f} |")
    if a.steps >= 20:
        worst = int(np.argmax(rms[20:, 0] / rms[20:, 4])) + 20
        print(f"largest RMSE / PCRLB from k = 20 on: {rms[worst, 0] / rms[worst, 4]:.2f} (k = {worst})")


if __name__ == "__main__":
    main()
