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
