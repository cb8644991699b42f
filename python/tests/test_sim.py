"""The closed loop with estimators and controllers written in Python; simulate()."""
import json
import subprocess
import threading

import numpy as np
import pytest

import skein
from conftest import CLI, SCENARIOS
from test_estimation import ekf_scenario


class DelegatingEstimator(skein.Estimator):
    """A Python estimator that runs the scenario's C++ estimator through Python."""

    def __init__(self, scenario):
        super().__init__()
        self.inner = skein.make_estimator(scenario)
        self.calls = 0
        self.threads = set()

    def reset(self, initial):
        self.inner.reset(initial)

    def estimate(self, epoch):
        self.calls += 1
        self.threads.add(threading.get_ident())
        return self.inner.estimate(epoch, return_info=True)

    def node_covariance(self, n):
        return self.inner.node_covariance(n)


class DeadReckoning(skein.Estimator):
    """A Python estimator of its own: the launch formation moved by the commands it sent, turned into
    the frame of the known nodes (no measurements used)."""

    def reset(self, initial):
        self.previous = np.array(initial)

    def estimate(self, epoch):
        if epoch.commands is not None:
            self.previous[:, 1:] += epoch.commands
        self.previous[:, :2] = epoch.known
        return self.previous.copy()


class HalfSpeed(skein.Controller):
    """A Python control law: the C++ law's steps, halved."""

    def steps(self, nominal, positions, obstacles):
        return 0.5 * super().steps(nominal, positions, obstacles)


class SameLaw(skein.Controller):
    def steps(self, nominal, positions, obstacles):
        return super().steps(nominal, positions, obstacles)


def fly(loop):
    """Every step's truth, estimate, unobservable flag and posterior-CRLB trace."""
    frames = [(loop.truth, loop.estimate, loop.unobservable, loop.bound_trace)]
    while not loop.done:
        loop.step()
        frames.append((loop.truth, loop.estimate, loop.unobservable, loop.bound_trace))
    return frames


def test_a_python_estimator_that_delegates_flies_the_paper_scenario_bit_for_bit():
    s = ekf_scenario(steps=150)
    python = DelegatingEstimator(s)
    ours, theirs = skein.ClosedLoop(s, 3, estimator=python), skein.ClosedLoop(s, 3)
    a, b = fly(ours), fly(theirs)
    assert len(a) == 151 and python.calls == 151
    for (ta, ea, ua, ba), (tb, eb, ub, bb) in zip(a, b):
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(ea, eb)
        assert (ua, ba) == (ub, bb)
    assert a[-1][3] > 0  # the posterior CRLB ran beside the Python estimator
    np.testing.assert_array_equal(ours.node_covariance(4), theirs.node_covariance(4))
    assert ours.control_stats == theirs.control_stats


def test_a_python_estimator_of_its_own_steers_the_loop():
    s = ekf_scenario(steps=100)
    loop = skein.ClosedLoop(s, 0, estimator=DeadReckoning())
    start = np.linalg.norm(loop.truth[:, 1:] - s.target, axis=0).mean()
    fly(loop)
    # Dead reckoning drifts with the actuation noise but steers the formation toward its targets.
    assert np.linalg.norm(loop.truth[:, 1:] - s.target, axis=0).mean() < start - 5.0
    assert loop.node_covariance(3).size == 0


def test_a_python_controller_flies_the_paper_scenario():
    s = skein.load_scenario(SCENARIOS / "paper-formation-los.yaml")
    opts = skein.ControllerOptions.from_scenario(s)
    same = skein.ClosedLoop(s, 0, controller=SameLaw(opts, s.uav_count))
    reference = skein.ClosedLoop(s, 0)
    half = skein.ClosedLoop(s, 0, controller=HalfSpeed(opts, s.uav_count))
    longest_half, longest_ref = 0.0, 0.0
    for _ in range(200):
        same.step(), reference.step(), half.step()
        np.testing.assert_array_equal(same.world, reference.world)
        np.testing.assert_array_equal(same.commands, reference.commands)
        longest_half = max(longest_half, np.linalg.norm(half.commands, axis=0).max())
        longest_ref = max(longest_ref, np.linalg.norm(reference.commands, axis=0).max())
    gamma = opts.step_m  # the commands sent, before the actuation error
    assert longest_half <= 0.5 * gamma + 1e-12 and longest_ref == pytest.approx(gamma)
    err = lambda l: np.linalg.norm(l.truth[:, 1:] - s.target, axis=0).mean()
    assert err(half) > err(reference) + 5.0


def test_a_controller_returning_a_bad_shape_is_a_value_error():
    class Bad(skein.Controller):
        def steps(self, nominal, positions, obstacles):
            return np.zeros((3, 3))

    s = skein.load_scenario(SCENARIOS / "paper-formation-los.yaml")
    loop = skein.ClosedLoop(s, 0, controller=Bad(skein.ControllerOptions.from_scenario(s), s.uav_count))
    with pytest.raises(ValueError, match="Controller.steps"):
        loop.step()


def test_an_exception_in_a_python_estimator_reaches_the_caller():
    class Failing(DelegatingEstimator):
        def estimate(self, epoch):
            raise KeyError("from python")

    s = ekf_scenario(steps=5)
    with pytest.raises(KeyError, match="from python"):
        skein.ClosedLoop(s, 0, estimator=Failing(s))
    with pytest.raises(KeyError, match="from python"):
        skein.simulate(s, trials=4, threads=2, estimator=Failing)


@pytest.mark.statistical
def test_simulate_gives_the_clis_summary(tmp_path):
    path = SCENARIOS / "paper-formation-nlos.yaml"
    s = skein.load_scenario(path)
    r = skein.simulate(s, trials=3, threads=2, steps=60)
    subprocess.run([str(CLI), "simulate", str(path), "--trials", "3", "--steps", "60", "--threads", "1",
                    "--no-plots", "--out", str(tmp_path)], check=True, capture_output=True)
    cli = json.loads((tmp_path / "summary.json").read_text())
    assert r.summary.keys() == cli.keys()
    for key in cli.keys() - {"seconds", "threads"}:
        assert r.summary[key] == cli[key], key
    np.testing.assert_array_equal(r.rmse_m, cli["rmse_m"])
    np.testing.assert_array_equal(r.estimation_rmse_m, cli["estimation_rmse_m"])
    assert r.final_rmse_m == cli["final_rmse_m"] and r.trials == 3 and r.steps == 60 and r.threads == 2
    assert r.trajectory_truth.shape == (61, 2, 9) and r.targets_world.shape == (2, 9)


def test_result_curves_are_read_only_views():
    s = skein.load_scenario(SCENARIOS / "paper-formation-los.yaml")
    r = skein.simulate(s, trials=1, steps=10, threads=1, record_trajectory=False)
    a, b = r.rmse_m, r.rmse_m
    assert np.shares_memory(a, b) and not a.flags.writeable
    del r
    assert a.shape == (11,) and np.isfinite(a).all()  # the view keeps the result alive
    with pytest.raises(ValueError):
        a[0] = 1.0


@pytest.mark.statistical
def test_a_python_estimator_under_threads_is_the_cpp_one():
    s = ekf_scenario(steps=80)
    made = []

    def factory(scenario):
        made.append(DelegatingEstimator(scenario))
        return made[-1]

    progress = []
    ours = skein.simulate(s, trials=6, threads=2, estimator=factory, progress=lambda d, t: progress.append((d, t)))
    theirs = skein.simulate(s, trials=6, threads=1)
    assert len(made) == 6 and all(e.calls == 81 for e in made)
    assert sorted(progress) == [(d, 6) for d in range(1, 7)]
    np.testing.assert_array_equal(ours.rmse_m, theirs.rmse_m)
    np.testing.assert_array_equal(ours.estimation_rmse_m, theirs.estimation_rmse_m)
    np.testing.assert_array_equal(ours.bound_rmse_m, theirs.bound_rmse_m)
    assert ours.threads == 2 and ours.summary["pcrlb_rmse_m"] == theirs.summary["pcrlb_rmse_m"]
    # A C++ estimator made in Python runs in the worker threads without the GIL.
    cpp = skein.simulate(s, trials=6, threads=2, estimator=skein.make_estimator)
    np.testing.assert_array_equal(cpp.estimation_rmse_m, theirs.estimation_rmse_m)


def test_simulate_releases_the_gil():
    s = skein.load_scenario(SCENARIOS / "paper-formation-los.yaml")
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(1)
            stop.wait(0.001)

    t = threading.Thread(target=tick)
    t.start()
    before = len(ticks)
    skein.simulate(s, trials=6, threads=1, record_trajectory=False)
    during = len(ticks) - before
    stop.set()
    t.join()
    assert during > 5
