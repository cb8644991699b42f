"""The measurement scripts of python/bench that docs/ quote run as documented (a short run)."""
import os
import re
import subprocess
import sys

from conftest import SCENARIOS, SOURCE_DIR


def run(script, *args):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    return subprocess.run([sys.executable, str(SOURCE_DIR / "python" / "bench" / script), *args], env=env,
                          capture_output=True, text=True, check=True).stdout


def test_heading_splits_the_error_into_the_turn_and_the_rest():
    out = run("heading.py", str(SCENARIOS / "paper-formation-los.yaml"), "--trials", "1", "--steps", "20",
              "--every", "10")
    rows = [line.split("|")[1:-1] for line in out.splitlines() if re.match(r"\| \d+ \|", line)]
    assert [int(r[0]) for r in rows] == [0, 1, 10, 20]
    for k, rmse, turned, psi, claimed, bound, ratio in ([float(x) for x in r] for r in rows):
        assert 0.0 < turned <= rmse + 1e-9  # taking out the best turn never adds error
        assert bound > 0.0 and claimed > 0.0 and psi >= 0.0
        assert abs(ratio - rmse / bound) < 0.01 + 0.01 * ratio
    assert re.search(r"largest RMSE / PCRLB from k = 20 on: [\d.]+ \(k = 20\)", out)


def test_heading_names_a_reference_uav_out_of_range():
    r = subprocess.run([sys.executable, str(SOURCE_DIR / "python" / "bench" / "heading.py"),
                        str(SCENARIOS / "paper-formation-los.yaml"), "--reference-uav", "10"],
                       capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert r.returncode != 0 and "uavs.reference: expected a UAV of the lists, an integer 1…9, or auto (the one numbered 1), got 10" in r.stderr


def test_heading_renumbers_the_reference_uav():
    out = run("heading.py", str(SCENARIOS / "paper-formation-los.yaml"), "--reference-uav", "7", "--trials", "1",
              "--steps", "1")
    assert "UAV 1 starting 6 m from the user" in out  # UAV 7 starts at (6, 0), UAV 1 at (2, 0)
    assert "(UAV 7 of the lists)" in out
    auto = run("heading.py", str(SCENARIOS / "paper-formation-los.yaml"), "--reference-uav", "auto", "--trials", "1",
               "--steps", "1")
    assert "UAV 1 starting 6 m from the user (UAV 7 of the lists)" in auto  # auto's choice there


def numpy_loop():
    """python/bench/numpy_loop.py as a module."""
    sys.path.insert(0, str(SOURCE_DIR / "python" / "bench"))
    try:
        import numpy_loop as module
    finally:
        sys.path.pop(0)
    return module


def test_numpy_loop_bound_is_skeins_crlb():
    import numpy as np
    import skein
    nl = numpy_loop()
    s = nl.read_scenario(SCENARIOS / "paper-formation-los.yaml")
    model = skein.load_scenario(SCENARIOS / "paper-formation-los.yaml").sensor_model
    nodes = np.vstack([[0.0, 0.0], [10.0, 0.0], np.random.default_rng(3).uniform(-30.0, 30.0, (8, 2))])
    links, _ = skein.all_links(nodes.T)
    kappa = np.linalg.inv(nl.fisher_information(nodes[None], s["sigma0"], s["xi"], 1e-9)[0])
    blocks = np.array([kappa[2 * i:2 * i + 2, 2 * i:2 * i + 2] for i in range(8)])
    expected = skein.crlb(nodes.T, links, model).covariance[-8:]  # UAVs 2…9
    assert np.allclose(blocks, expected, rtol=1e-10, atol=0.0)


def test_numpy_loop_steps_are_skeins_paper_law():
    import numpy as np
    import skein
    nl = numpy_loop()
    o = skein.ControllerOptions()
    o.policy, o.step_m, o.safety_distance_m = "paper", 0.1, 0.5
    world = np.array([[0, 0], [0.3, 0.1], [0.6, 0.2], [0.5, -0.1], [3, 3], [3.2, 3.1]], dtype=float)
    nominal = np.array([[0.1, 0], [-0.1, 0], [0, 0.1], [0.07, 0.07], [0, -0.1]])
    steps, activated = nl.paper_steps(nominal[None], world[None], 0.5)
    assert activated == 9  # UAVs 1–3 near the user and each other, UAVs 4 and 5
    assert np.allclose(steps[0], skein.Controller(o, 5).steps(nominal.T, world.T).T, rtol=0.0, atol=1e-14)


def test_numpy_loop_flies_the_curve_skein_flies(tmp_path, cli):
    scenario = str(SCENARIOS / "paper-formation-los.yaml")
    common = ["--trials", "20", "--steps", "150"]
    subprocess.run([str(cli), "simulate", scenario, "--model", "ranging", "--policy", "paper", *common, "--threads", "1",
                    "--no-plots", "--out", str(tmp_path)], check=True, capture_output=True)
    out = run("numpy_loop.py", scenario, *common, "--check", str(tmp_path))
    assert "check against skein: PASS" in out  # every row within 3 Monte Carlo SE of skein's
    diff = {m[1]: float(m[2]) for m in re.finditer(r"^(final formation RMSE|formation RMSE, mean over k) .*? "
                                                  r"([+-][\d.]+)%", out, re.M)}
    # The formation RMSE early on is the flight toward the targets, nearly deterministic; the
    # estimation error's tails (a floored J draws up to σ_max) leave its rows to the SE test.
    assert len(diff) == 2 and all(abs(d) < 1.0 for d in diff.values()), diff


def test_ml_in_the_loop_prints_a_row_per_shadowing():
    out = run("ml_in_the_loop.py", "--trials", "1")
    rows = [line.split("|")[1:-1] for line in out.splitlines() if re.match(r"\| \d", line)]
    assert [r[0].split()[0] for r in rows] == ["1.13", "1.7", "2.5", "3.4"]
    for r in rows:
        formation, not_converged = re.match(r" ([\d.]+) m, (\d) of 1 ", r[1]).groups()
        assert float(formation) > 0.0 and int(not_converged) in (0, 1)
        assert float(r[2].split()[0]) > 0.0 and float(r[3].split()[0]) > 0.0
