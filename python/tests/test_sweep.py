"""Sweeps from Python and on Dask (python/skein/sweeps.py): the same tables as `skein sweep`, bit
for bit, with 1 or 2 worker processes, when a worker is killed mid-sweep, and through
`skein sweep --scheduler`."""
import os
import signal
import subprocess

import pytest

import skein
from skein import sweep

distributed = pytest.importorskip("distributed")


@pytest.fixture
def sweep_file(tmp_path, scenarios):
    """Two configurations of the paper's NLOS scenario with the EKF, 8 trials of 250 steps each."""
    f = tmp_path / "small.yaml"
    f.write_text(f"scenario: {scenarios / 'paper-formation-nlos.yaml'}\n"
                 "trials: 8\n"
                 "set: {simulation.steps: 250, simulation.estimator: ekf, sensing.model: ranging}\n"
                 "grid: {sensing.ranging.sigma_sh_db: [2, 3]}\n")
    return f


def cli_tables(cli, args, tmp_path, name):
    out = tmp_path / name
    r = subprocess.run([str(cli), "sweep", *args, "--no-plots", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return (out / "steps.csv").read_text(), (out / "summary.csv").read_text()


def local_cluster(workers):
    return distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                    dashboard_address=None, silence_logs=50)


def test_local_sweep_gives_the_cli_tables(sweep_file, cli, tmp_path):
    r = sweep(sweep_file, threads=1, progress=False)
    assert len(r.results) == 2
    assert r.results[0].trials == 8 and r.results[0].steps == 250
    assert len(r.results[1].bound_rmse_m) == 251  # the EKF's posterior CRLB ran
    assert (r.steps_csv, r.summary_csv) == cli_tables(cli, [str(sweep_file), "--threads", "2"], tmp_path, "cli")
    # Each configuration is simulate() of its scenario.
    s = r.plan.configurations[1].scenario()
    direct = skein.simulate(s, threads=2, record_trajectory=False)
    assert list(direct.rmse_m) == list(r.results[1].rmse_m)
    assert direct.summary["final_rmse_m"] == r.results[1].summary["final_rmse_m"]


def test_bad_sweep_file_raises_the_cli_message(tmp_path, scenarios, cli):
    f = tmp_path / "bad.yaml"
    f.write_text(f"scenario: {scenarios / 'paper-formation-los.yaml'}\ngrid: {{control.speed: [1, -1]}}\n")
    with pytest.raises(skein.InputError) as e:
        sweep(f)
    r = subprocess.run([str(cli), "sweep", str(f), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr == f"skein: error: {e.value}\n"
    assert "configuration 1 (control.speed=-1)" in str(e.value)


def test_one_worker_and_two_processes_give_the_same_tables(sweep_file):
    local = sweep(sweep_file, threads=2, progress=False)
    with local_cluster(1) as one, distributed.Client(one) as c1:
        a = sweep(sweep_file, scheduler=c1, progress=False)
    with local_cluster(2) as two, distributed.Client(two) as c2:
        b = sweep(sweep_file, scheduler=c2, progress=False)
    assert (a.workers, b.workers) == (1, 2)
    assert a.steps_csv == b.steps_csv == local.steps_csv
    assert a.summary_csv == b.summary_csv == local.summary_csv


def test_a_worker_killed_mid_sweep_loses_nothing(sweep_file):
    local = sweep(sweep_file, threads=2, progress=False)
    with local_cluster(2) as cluster, distributed.Client(cluster) as client:
        before = set(client.scheduler_info()["workers"])
        pids = client.run(os.getpid)
        killed = []

        def kill_one(done, total):
            if done >= 3 and not killed:  # most of the 16 trials still to come
                address, pid = sorted(pids.items())[0]
                os.kill(pid, signal.SIGKILL)
                killed.append((address, done, total))

        r = sweep(sweep_file, scheduler=client, progress=kill_one)
        client.wait_for_workers(2, timeout=60)
        after = set(client.scheduler_info()["workers"])
    assert killed, "no worker was killed"
    address, done, total = killed[0]
    assert done < total  # mid-sweep: trials were still to come
    assert address not in after and before != after  # the nanny started a new worker
    assert r.steps_csv == local.steps_csv
    assert r.summary_csv == local.summary_csv


def test_cli_on_a_cluster_gives_the_local_tables(sweep_file, cli, tmp_path):
    here = cli_tables(cli, [str(sweep_file)], tmp_path, "local")
    with local_cluster(2) as cluster:
        there = cli_tables(cli, [str(sweep_file), "--scheduler", cluster.scheduler_address], tmp_path, "cluster")
    assert here == there


def test_cli_refuses_an_unreachable_scheduler(sweep_file, cli, tmp_path):
    r = subprocess.run([str(cli), "sweep", str(sweep_file), "--scheduler", "tcp://127.0.0.1:9", "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"})
    assert r.returncode == 1, r.stdout + r.stderr
    assert "sweep runner" in r.stderr
    assert not (tmp_path / "o").exists()
