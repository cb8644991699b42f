"""The snapshot localizer, the EKF step by step, estimation over logs."""
import subprocess

import numpy as np
import pytest

import skein
from conftest import CLI, SCENARIOS


def ekf_scenario(steps=40, name="paper-formation-los.yaml", estimator="ekf"):
    text = (SCENARIOS / name).read_text().replace("estimator: paper", f"estimator: {estimator}")
    text = text.replace("steps: 1200", f"steps: {steps}")
    assert f"estimator: {estimator}" in text and f"steps: {steps}" in text
    return skein.parse_scenario(text, str(SCENARIOS / name))


def test_noiseless_ranges_give_the_true_positions():
    # The lognormal law's likelihood peaks at z = d (the gaussian law's, with its distance-dependent
    # variance, at a shorter distance).
    text = (SCENARIOS / "paper-localization.yaml").read_text()
    assert "noise: gaussian" in text
    s = skein.parse_scenario(text.replace("noise: gaussian", "noise: lognormal"), "lognormal")
    world = s.with_user(s.start)
    nodes = skein.relative_frame(world).to_relative(world)
    links, los = skein.all_links(nodes)
    ranges = np.linalg.norm(nodes[:, links[:, 0]] - nodes[:, links[:, 1]], axis=0)
    r = skein.localize_ml(links, s.sensor_model, 2, nodes.shape[1], nodes[:, 1], range=ranges, los=los)
    assert r.converged and r.unobservable == [] and r.skipped_measurements == 0
    np.testing.assert_allclose(r.positions, nodes, atol=1e-6)
    n = 2 * (nodes.shape[1] - 2)
    assert r.covariance.shape == (n, n)


def test_invalid_ranges_are_skipped_and_counted():
    s = skein.load_scenario(SCENARIOS / "paper-localization.yaml")
    world = s.with_user(s.start)
    nodes = skein.relative_frame(world).to_relative(world)
    links, _ = skein.all_links(nodes)
    ranges = np.linalg.norm(nodes[:, links[:, 0]] - nodes[:, links[:, 1]], axis=0)
    ranges[3] = np.nan
    r = skein.localize_ml(links, s.sensor_model, 2, nodes.shape[1], nodes[:, 1], range=ranges)
    assert r.skipped_measurements == 1 and np.isfinite(r.positions).all()


def test_the_ekf_step_by_step_is_the_loops():
    s = ekf_scenario(steps=30)
    loop = skein.ClosedLoop(s, 0)
    ekf = skein.EkfEstimator(s.sensor_model, s.obstacles, actuation_noise_m=s.control["actuation_noise_m"])
    ekf.reset(loop.truth)  # θ⁽⁰⁾: the launch formation in the launch frame
    while True:
        estimate, unobservable = ekf.estimate(loop.epoch, return_info=True)
        np.testing.assert_array_equal(estimate, loop.estimate)
        assert unobservable == loop.unobservable
        for n in range(2, s.uav_count + 1):
            np.testing.assert_array_equal(ekf.node_covariance(n), loop.node_covariance(n))
        if loop.done:
            break
        loop.step()
    assert loop.k == 30
    assert ekf.covariance.shape == (16, 16) and not ekf.sparse


def test_the_smoother_step_by_step_is_the_loops():
    s = ekf_scenario(steps=30, estimator="smoother")
    loop = skein.ClosedLoop(s, 0)
    smoother = skein.SmootherEstimator(s.sensor_model, s.obstacles, actuation_noise_m=s.control["actuation_noise_m"])
    assert isinstance(skein.make_estimator(s), skein.SmootherEstimator)
    smoother.reset(loop.truth)
    while True:
        np.testing.assert_array_equal(smoother.estimate(loop.epoch), loop.estimate)
        np.testing.assert_array_equal(smoother.node_covariance(3), loop.node_covariance(3))
        if loop.done:
            break
        loop.step()
    assert 1 <= smoother.window <= 20 and smoother.covariance.shape == (16, 16)


def test_the_smoothers_sparse_path_on_request():
    s = ekf_scenario(steps=10, estimator="smoother")
    sparse = skein.SmootherEstimator(s.sensor_model, s.obstacles, actuation_noise_m=s.control["actuation_noise_m"],
                                     solver="sparse", sparse_lag=3)
    loop = skein.ClosedLoop(s, 0, sparse)
    for _ in range(10):
        loop.step()
    assert sparse.sparse and sparse.window == 3 and sparse.covariance.size == 0
    assert np.all(np.isfinite(loop.estimate)) and np.trace(sparse.node_covariance(3)) > 0
    with pytest.raises(ValueError, match="solver"):
        skein.SmootherEstimator(s.sensor_model, s.obstacles, solver="banded")


def test_the_ekfs_launch_is_the_smoothers_window():
    s = ekf_scenario(steps=12)
    sigma_a = s.control["actuation_noise_m"]
    ekf = skein.EkfEstimator(s.sensor_model, s.obstacles, actuation_noise_m=sigma_a, launch_epochs=8)
    plain = skein.EkfEstimator(s.sensor_model, s.obstacles, actuation_noise_m=sigma_a, launch_epochs=0)
    smoother = skein.SmootherEstimator(s.sensor_model, s.obstacles, actuation_noise_m=sigma_a, lag=8, iterations=3)
    loop = skein.ClosedLoop(s, 0, ekf)
    for e in (plain, smoother):
        e.reset(loop.truth)
    for k in range(8):
        epoch = loop.epoch
        np.testing.assert_array_equal(smoother.estimate(epoch), loop.estimate)
        # The first epoch alone is the same problem to both filters; the plain one then
        # marginalizes it.
        assert (k == 0) == np.array_equal(plain.estimate(epoch), loop.estimate)
        loop.step()
    with pytest.raises(ValueError, match="launch_epochs"):
        skein.EkfEstimator(s.sensor_model, s.obstacles, launch_epochs=-1)


def test_track_log_replays_the_loops_ekf(tmp_path):
    s = ekf_scenario(steps=25)
    path = tmp_path / "s.yaml"
    path.write_text((SCENARIOS / "paper-formation-los.yaml").read_text()
                    .replace("estimator: paper", "estimator: ekf").replace("steps: 1200", "steps: 25"))
    subprocess.run([str(CLI), "simulate", str(path), "--trials", "1", "--no-plots", "--out", str(tmp_path / "out"),
                    "--log", str(tmp_path / "log")], check=True, capture_output=True)
    trial = tmp_path / "log" / "trial-0000"
    epochs = skein.read_log(s, trial / "measurements.csv")
    tracked = skein.track_log(s, trial / "measurements.csv", trial / "commands.csv")
    assert len(epochs) == len(tracked) == 26
    loop = skein.ClosedLoop(s, 0)
    for k, e in enumerate(tracked):
        assert e.k == k and epochs[k].k == k
        np.testing.assert_array_equal(e.estimate, loop.estimate)
        assert e.covariance.shape == (9, 2, 2)
        np.testing.assert_array_equal(epochs[k].z.range, loop.received.range)
        if not loop.done:
            loop.step()
    localized = skein.localize_log(s, trial / "measurements.csv", trial / "commands.csv")
    assert len(localized) == 26 and all(e.crlb_rmse_m > 0 for e in localized)


def test_a_bad_log_is_an_input_error(tmp_path):
    s = ekf_scenario()
    bad = tmp_path / "m.csv"
    bad.write_text("not a log\n")
    with pytest.raises(skein.InputError, match="m.csv"):
        skein.read_log(s, bad)
