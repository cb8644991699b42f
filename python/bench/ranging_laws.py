"""The trackers under the ranging laws of real radios (docs/model.md, "Measurement models"):
time-of-flight ranging (σ(d) = 0.25 m + 0.5 % of d) on the paper's LOS formation task, plain,
with each radio's known offset (±0.15 m), with heavy tails (Student-t, ν = 4) and with a
positive excess (10 % of the readings 0.5 m long on average, σ = 0.25 m flat), against the
posterior CRLB of the same law, and the NEES per coordinate of the covariance each claims;
then the shipped scenarios/uwb-indoor.yaml as it stands (its own steps, --trials trials).
Run from the repository with the bindings built:

    PYTHONPATH=build/python python3 python/bench/ranging_laws.py [--trials 100] [--steps 600]

Per case: RMSE / PCRLB at k = K, the worst and the RMS ratio over k ≥ 20, and the NEES per
coordinate at K and its mean over k ≥ 20 (1 where the claimed covariance is the error's; its
χ² 95 % band at K beside it).
"""
import argparse
import math
import pathlib

import numpy as np

import skein

SCENARIOS = pathlib.Path(__file__).resolve().parents[2] / "scenarios"
CASES = {
    "time of flight": "{law: additive, sigma_m: 0.25, sigma_per_m: 0.005}",
    "with offsets": "{law: additive, sigma_m: 0.25, sigma_per_m: 0.005, offsets_m: {0: -0.15, 1: 0.15, 2: -0.15, "
                    "3: 0.15, 4: -0.15, 5: 0.15, 6: -0.15, 7: 0.15, 8: -0.15, 9: 0.15}}",
    "heavy tails": "{law: additive, sigma_m: 0.25, sigma_per_m: 0.005, noise: student_t, dof: 4}",
    "positive excess": "{law: additive, sigma_m: 0.25, sigma_per_m: 0, noise: excess, excess_probability: 0.1, "
                       "excess_mean_m: 0.5}",
}


def case_scenario(estimator, ranging):
    text = (SCENARIOS / "paper-formation-los.yaml").read_text()
    old = "ranging: {sigma_sh_db: 3.4, path_loss_exponent: 2, nlos_bias_db: 3, noise: gaussian}"
    assert old in text
    text = text.replace(old, f"ranging: {ranging}").replace("estimator: paper", f"estimator: {estimator}")
    return skein.parse_scenario(text, f"paper-formation-los ({ranging})")


def row(name, est, r):
    """One table row of a simulation."""
    e, b = np.asarray(r.estimation_rmse_m), np.asarray(r.bound_rmse_m)
    nees, dof = np.asarray(r.nees), np.asarray(r.nees_dof)
    ratio = (e / b)[20:]
    half = 1.96 * math.sqrt(2.0 / dof[-1])
    return (f"| {name} | {est} | {e[-1]:.3f} / {b[-1]:.3f} | {ratio.max():.2f} | {math.sqrt((ratio ** 2).mean()):.2f} | "
            f"{nees[-1]:.3f} ({1 - half:.3f}–{1 + half:.3f}) | {nees[20:].mean():.3f} |")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--steps", type=int, default=600)
    a = p.parse_args()
    print("| case | estimator | RMSE / PCRLB at K [m] | worst ratio (k ≥ 20) | RMS ratio | NEES at K (95 % band) | mean NEES (k ≥ 20) |")
    print("|---|---|---|---|---|---|---|")
    for name, ranging in CASES.items():
        for est in ("ekf", "smoother"):
            r = skein.simulate(case_scenario(est, ranging), trials=a.trials, steps=a.steps, record_trajectory=False)
            print(row(name, est, r), flush=True)
    for est in ("ekf", "smoother"):
        text = (SCENARIOS / "uwb-indoor.yaml").read_text().replace("estimator: ekf", f"estimator: {est}")
        r = skein.simulate(skein.parse_scenario(text, "uwb-indoor"), trials=a.trials, record_trajectory=False)
        print(row("uwb-indoor (as shipped)", est, r), flush=True)


if __name__ == "__main__":
    main()
