"""Scenarios from files and dicts, errors with the CLI's messages, the package version."""
import pathlib
import re
import subprocess

import numpy as np
import pytest

import skein
from conftest import CLI, SCENARIOS, SOURCE_DIR


def paper_dict():
    return {
        "version": 1,
        "name": "paper-formation-los",
        "dimension": 2,
        "user": [0, 0],
        "uavs": {
            "start": np.array([[2, 0], [2, -2], [2, 2], [4, 0], [4, -2], [4, 2], [6, 0], [6, -2], [6, 2]]),
            "target": {"shape": "circle", "radius": 45},
        },
        "obstacles": [],
        "sensing": {
            "model": "ranging",
            "ranging": {"sigma_sh_db": 3.4, "path_loss_exponent": 2, "nlos_bias_db": 3, "noise": "gaussian"},
            "bearing": {"sigma_deg": 10},
            "xi": 1,
        },
        "control": {"speed": 1.0, "dt": 0.1, "safety_distance": 0.5, "obstacle_distance": 5.0, "policy": "guarded"},
        "simulation": {"steps": 1200, "trials": 100, "seed": 1, "estimator": "paper"},
    }


def test_version_is_the_cmake_project_version():
    text = (SOURCE_DIR / "CMakeLists.txt").read_text()
    assert skein.__version__ == re.search(r"project\(skein VERSION ([0-9.]+)", text).group(1)


def test_load_scenario_reads_the_paper_scenario():
    s = skein.load_scenario(SCENARIOS / "paper-formation-los.yaml")
    assert (s.name, s.dimension, s.uav_count) == ("paper-formation-los", 2, 9)
    assert s.start.shape == (2, 9) and s.target.shape == (2, 9)
    np.testing.assert_array_equal(s.start[:, 0], [2, 0])
    assert np.allclose(np.hypot(*s.target), 45.0)
    assert s.sensing["ranging"]["sigma_sh_db"] == 3.4 and s.sensing["max_range_m"] is None
    assert s.control["policy"] == "guarded" and s.simulation["estimator"] == "paper"
    assert s.obstacles == [] and s.user_path is None
    assert s.sensor_model.model == "ranging"


def test_a_replay_scenario_needs_only_the_swarm_size():
    s = skein.parse_scenario("uavs: {count: 3}\nsensing: {ranging: {law: additive, sigma_m: 0.1}}\n", replay=True)
    assert s.uav_count == 3 and not s.launch_known
    assert s.sensing["ranging"]["law"] == "additive"
    with pytest.raises(skein.InputError, match="uavs.count"):
        skein.parse_scenario("uavs: {count: 3}\n")


def test_a_dict_gives_the_scenario_of_the_file():
    f = skein.load_scenario(SCENARIOS / "paper-formation-los.yaml")
    d = skein.scenario_from_dict(paper_dict())
    for key in ("start", "target", "user"):
        np.testing.assert_array_equal(getattr(d, key), getattr(f, key))
    assert (d.sensing, d.control, d.simulation) == (f.sensing, f.control, f.simulation)


def test_a_dict_with_an_automatic_reference_numbers_auto_s_uav_one():
    # The paper's formation: auto numbers UAV 7 (at (6, 0), 3 times UAV 1's distance) 1.
    d = paper_dict()
    d["uavs"]["reference"] = "auto"
    s = skein.scenario_from_dict(d)
    assert s.reference == 7
    np.testing.assert_array_equal(s.start[:, 0], [6, 0])
    np.testing.assert_array_equal(s.start[:, 6], [2, 0])
    assert skein.scenario_from_dict(paper_dict()).reference == 1
    assert skein.load_scenario(SCENARIOS / "swarm-1000.yaml").reference == 727


def test_obstacles_are_min_max_pairs():
    s = skein.load_scenario(SCENARIOS / "paper-formation-nlos.yaml")
    assert len(s.obstacles) >= 1
    for lo, hi in s.obstacles:
        assert lo.shape == (2,) and np.all(lo <= hi)


def test_a_bad_dict_raises_input_error_naming_the_key():
    d = paper_dict()
    d["sensing"]["ranging"]["sigma_sh_db"] = -1
    with pytest.raises(skein.InputError) as e:
        skein.scenario_from_dict(d, source="my-dict")
    assert isinstance(e.value, ValueError)
    assert str(e.value).startswith("my-dict: sensing.ranging.sigma_sh_db: ")
    assert e.value.file == "my-dict" and e.value.key == "sensing.ranging.sigma_sh_db"
    d = paper_dict()
    d["sensing"]["ranging"]["sigma_sh"] = 1.0  # misspelt key
    with pytest.raises(skein.InputError, match="sensing.ranging"):
        skein.scenario_from_dict(d)


@pytest.mark.parametrize("name", ["misspelt-sigma-sh.yaml", "dt-negative.yaml", "coincident-starts.yaml"])
def test_a_bad_file_raises_the_message_the_cli_prints(name):
    bad = SOURCE_DIR / "tests" / "data" / "bad" / name
    with pytest.raises(skein.InputError) as e:
        skein.load_scenario(bad)
    run = subprocess.run([str(CLI), "simulate", str(bad), "--no-plots"], capture_output=True, text=True)
    assert run.returncode == 2
    assert run.stderr.strip() == f"skein: error: {e.value}"
    assert str(bad) in str(e.value) and e.value.key


def test_a_missing_file_is_an_input_error():
    with pytest.raises(skein.InputError, match="no-such.yaml"):
        skein.load_scenario(pathlib.Path("no-such.yaml"))


def test_other_errors_map_to_value_and_runtime_errors():
    s = skein.load_scenario(SCENARIOS / "paper-localization.yaml")
    with pytest.raises(ValueError):
        skein.crlb(np.zeros((2, 3)), np.array([[0, 1]]), s.sensor_model, solver="fastest")
    with pytest.raises(skein.MeasurementError):  # a link naming a node that does not exist
        skein.localize_ml(np.array([[0, 7]]), s.sensor_model, 2, 3, np.array([1.0, 0.0]), range=np.array([1.0]))
