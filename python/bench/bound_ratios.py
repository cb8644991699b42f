"""The trackers' estimation RMSE against their posterior CRLB on the paper's four formation
cases (ranging/bearing × LOS/NLOS), with and without actuation error: the table of
docs/model.md ("Estimation"). Run from the repository with the bindings built:

    PYTHONPATH=build/python python3 python/bench/bound_ratios.py [--estimators ekf,smoother] [--trials 100]
        [--ekf-launch-epochs N]   (the EKF's launch; 0: the plain filter from the snapshot)
        [--ekf-solver sparse]     (the EKF's storage: automatic, dense or sparse)
        [--worst-from K]          (the largest ratio over k ≥ K only)

Per case: the ratio at k = K, the largest ratio over every k, and where it is.
"""
import argparse
import pathlib

import numpy as np

import skein

SCENARIOS = pathlib.Path(__file__).resolve().parents[2] / "scenarios"


def case_scenario(estimator, model, base, sigma_a):
    text = (SCENARIOS / f"paper-formation-{base}.yaml").read_text()
    text = text.replace("estimator: paper", f"estimator: {estimator}").replace("model: ranging ", f"model: {model} ")
    text = text.replace("policy: guarded}", f"policy: guarded, actuation_noise_m: {sigma_a}}}")
    assert f"estimator: {estimator}" in text and f"actuation_noise_m: {sigma_a}" in text
    return skein.parse_scenario(text, f"paper-formation-{base} ({model}, σ_a = {sigma_a})")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--estimators", default="ekf,smoother")
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--ekf-launch-epochs", type=int, default=None)
    p.add_argument("--ekf-solver", choices=("automatic", "dense", "sparse"), default="automatic")
    p.add_argument("--worst-from", type=int, default=0)
    a = p.parse_args()
    print("| σ_a [m] | case | estimator | RMSE / PCRLB at k = K [m] | ratio at K | worst ratio (k) |")
    print("|---|---|---|---|---|---|")
    for sigma_a in (0.0, 0.05):
        for base in ("los", "nlos"):
            for model in ("ranging", "bearing"):
                for est in a.estimators.split(","):
                    factory = None
                    if est == "ekf" and (a.ekf_launch_epochs is not None or a.ekf_solver != "automatic"):
                        options = {"solver": a.ekf_solver}
                        if a.ekf_launch_epochs is not None:
                            options["launch_epochs"] = a.ekf_launch_epochs

                        def factory(s, o=options, sa=sigma_a):
                            return skein.EkfEstimator(s.sensor_model, s.obstacles, actuation_noise_m=sa, **o)
                    r = skein.simulate(case_scenario(est, model, base, sigma_a), trials=a.trials,
                                       record_trajectory=False, estimator=factory)
                    e, b = np.asarray(r.estimation_rmse_m), np.asarray(r.bound_rmse_m)
                    ratio = e / b
                    k = a.worst_from + int(ratio[a.worst_from:].argmax())
                    print(f"| {sigma_a:g} | {model}, {base.upper()} | {est} | {e[-1]:.3f} / {b[-1]:.3f} | "
                          f"{ratio[-1]:.2f} | {ratio[k]:.2f} ({k}) |", flush=True)


if __name__ == "__main__":
    main()
