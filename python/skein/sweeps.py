"""Parameter sweeps (docs/sweeps.md): every configuration of a sweep file × its trials, on this
machine's threads or on a Dask distributed cluster.

A trial is the unit of work: ``run_trial_record(scenario_yaml, source, trial)`` is a pure
function of its arguments (the trial's generator is seeded by the configuration's
simulation.seed and the trial), and the records are reduced in trial order per configuration, so
a sweep's result is bit-identical however many workers ran it, and a task lost with its worker is
simply run again.

``python3 -m skein sweep-runner --scheduler ADDR`` (skein/__main__.py) is the runner behind
``skein sweep --scheduler``: it reads the configurations as JSON on stdin and writes each record
to stdout as it completes (``record CONFIGURATION NBYTES`` then the bytes; ``done`` at the end).
"""
import argparse
import json
import sys
import time
import uuid

from ._skein import (SweepReducer, load_sweep, run_sweep_local, run_trial_record, sweep_scenarios,
                     sweep_tables)


class SweepResult:
    """A sweep's result: the plan, one SimulationResult per configuration, the two tables."""

    def __init__(self, plan, results, seconds, workers):
        self.plan = plan
        self.results = results
        self.seconds = seconds
        self.workers = workers
        self.steps_csv, self.summary_csv = sweep_tables(plan, results)

    def __repr__(self):
        return (f"SweepResult({self.plan.name!r}: {len(self.results)} configurations, "
                f"{self.workers} workers, {self.seconds:.2f} s)")


def _run_trial(scenario_yaml, source, trial, convergence_m):
    """One trial's record (bytes): the task a Dask worker runs (importable by name)."""
    return run_trial_record(scenario_yaml, source, trial, convergence_m)


def cluster_records(client, configurations, convergence_m):
    """Yields (configuration, record bytes) as the cluster finishes the trials.

    `configurations`: (index, scenario_yaml, source, trials) tuples. One task per trial, keyed by
    (configuration, trial); a task whose worker died is re-run by the scheduler, and a result
    that arrives twice is yielded once.
    """
    from distributed import as_completed

    # The scenario text goes with each task (a few kB): data scattered to a worker would die
    # with it, a task's arguments are re-sent by the scheduler.
    token = uuid.uuid4().hex
    futures = {}
    for index, yaml_text, source, trials in configurations:
        for trial in range(trials):
            f = client.submit(_run_trial, yaml_text, source, trial, convergence_m, pure=False,
                              key=f"skein-trial-{token}-{index}-{trial}")
            futures[f.key] = (index, f)
    seen = set()
    for f in as_completed(list(f for _, f in futures.values())):
        index, _ = futures[f.key]
        if f.key in seen:
            continue
        record = f.result()  # waits while a lost result is recomputed
        seen.add(f.key)
        yield index, record


def _progress_bar(label):
    if not sys.stderr.isatty():
        return None

    def draw(done, total):
        width = 30
        filled = done * width // total if total else width
        sys.stderr.write(f"\r{label} [{'#' * filled}{' ' * (width - filled)}] {done}/{total} trials")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return draw


def sweep(file, *, scheduler=None, trials=None, threads=0, convergence_m=5.0, progress=True):
    """Runs the sweep file `file` and returns a SweepResult.

    scheduler: a Dask scheduler address (``tcp://HOST:PORT``) or a ``distributed.Client``; None
    runs on this machine's `threads` (0: all cores). trials: every configuration's trial count
    (default: the file's). progress: True draws a bar on a terminal, a callable(done, total) is
    called instead, False draws none. Ctrl-C raises KeyboardInterrupt and returns nothing.
    """
    plan = load_sweep(str(file))
    scenarios = sweep_scenarios(plan, trials)
    report = _progress_bar(plan.name) if progress is True else (progress or None)
    t0 = time.monotonic()
    if scheduler is None:
        results, workers = run_sweep_local(scenarios, threads, convergence_m, report)
        return SweepResult(plan, results, time.monotonic() - t0, workers)
    from distributed import Client

    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        reducer = SweepReducer(scenarios)
        configurations = [(c.index, c.scenario_yaml, c.source, s.simulation["trials"])
                          for c, s in zip(plan.configurations, scenarios)]
        for index, record in cluster_records(client, configurations, convergence_m):
            reducer.add(index, record)
            if report:
                report(reducer.merged, reducer.total)
        workers = len(client.scheduler_info()["workers"])
        return SweepResult(plan, reducer.finish(scenarios), time.monotonic() - t0, workers)
    finally:
        if client is not scheduler:
            client.close()


def _stream(scheduler):
    """The runner of `skein sweep --scheduler`: configurations in (stdin), records out (stdout)."""
    import logging

    from distributed import Client

    logging.getLogger("distributed").setLevel(logging.WARNING)  # stderr is the user's terminal
    request = json.load(sys.stdin)
    configurations = [(c["configuration"], c["scenario"], c["source"], c["trials"])
                      for c in request["configurations"]]
    out = sys.stdout.buffer
    with Client(scheduler) as client:
        for index, record in cluster_records(client, configurations, request["convergence_m"]):
            out.write(f"record {index} {len(record)}\n".encode())
            out.write(record)
            out.flush()
    out.write(b"done\n")
    out.flush()


def runner_main(argv=None):
    """`python3 -m skein sweep-runner --scheduler ADDR`: the runner of `skein sweep --scheduler`."""
    p = argparse.ArgumentParser(prog="python3 -m skein sweep-runner",
                                description="The runner of `skein sweep --scheduler`: the configurations as "
                                            "JSON on stdin, the trials' records on stdout (docs/sweeps.md).")
    p.add_argument("--scheduler", required=True, help="the Dask scheduler's address, tcp://HOST:PORT")
    args = p.parse_args(argv)
    try:
        _stream(args.scheduler)
    except KeyboardInterrupt:
        return 130
    except Exception as e:  # noqa: BLE001  (one line for the CLI, not a traceback)
        print(f"skein sweep runner: error: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    return 0

