"""The snapshot ML flying the closed loop, range-only, against the paper's estimation model:
paper-formation-los (guarded policy), the shadowing σ_sh swept, the same seeds for both
estimators — the table of docs/validation.md ("The snapshot ML in the loop"). Run from the
repository with the bindings built:

    PYTHONPATH=build/python python3 python/bench/ml_in_the_loop.py [--trials 20]

Per σ_sh: the formation RMSE at k = K and the trials not converged (ml), the estimation RMSE
at k = K (ml), the formation RMSE at k = K (paper).
"""
import argparse
import pathlib

import skein

SCENARIO = pathlib.Path(__file__).resolve().parents[2] / "scenarios" / "paper-formation-los.yaml"
SIGMA_SH_DB = (1.13, 1.7, 2.5, 3.4)


def scenario_with(estimator, sigma_sh_db):
    """The scenario with `estimator` and shadowing σ_sh [dB]."""
    text = SCENARIO.read_text()
    text = text.replace("estimator: paper", f"estimator: {estimator}").replace("sigma_sh_db: 3.4", f"sigma_sh_db: {sigma_sh_db}")
    assert f"estimator: {estimator}" in text and f"sigma_sh_db: {sigma_sh_db}" in text
    return skein.parse_scenario(text, f"paper-formation-los ({estimator}, σ_sh = {sigma_sh_db} dB)")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=20)
    a = p.parse_args()
    print("| σ_sh [dB] (σ0) | `ml`: formation RMSE, trials not converged | `ml`: estimation RMSE | `paper`: formation RMSE |")
    print("|---|---|---|---|")
    for s in SIGMA_SH_DB:
        scenario = scenario_with("ml", s)
        ml = skein.simulate(scenario, trials=a.trials, record_trajectory=False)
        paper = skein.simulate(scenario_with("paper", s), trials=a.trials, record_trajectory=False)
        sigma0 = scenario.sensor_model.sigma0_los
        print(f"| {s} ({sigma0:.2f}) | {ml.final_rmse_m:.2f} m, {ml.not_converged_trials} of {ml.trials} | "
              f"{ml.estimation_rmse_m[-1]:.2f} m | {paper.final_rmse_m:.2f} m |")


if __name__ == "__main__":
    main()
