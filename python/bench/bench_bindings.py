"""The cost of the Python bindings at N = 9: one CRLB call and one closed-loop step from Python
against the same C++ calls (Google Benchmarks BM_Crlb/ranging/9 and BM_ClosedLoopStep/ranging/9 of
bench/, run in the same session; each Python round times 100 calls).

Not a pass/fail test. Run from the source tree after building (Release, with benchmarks):
    PYTHONPATH=build/python /usr/bin/python3 -m pytest python/bench/bench_bindings.py -p no:cacheprovider -q -s \
        --benchmark-timer=time.process_time
SKEIN_BENCH names the C++ benchmark binary (default build/bench/skein_bench).
"""
import json
import math
import os
import pathlib
import statistics
import subprocess
import time

import numpy as np
import pytest

import skein

ROOT = pathlib.Path(__file__).resolve().parents[2]
BENCH = pathlib.Path(os.environ.get("SKEIN_BENCH", ROOT / "build" / "bench" / "skein_bench"))
N = 9


@pytest.fixture(scope="module")
def cpp():
    """The C++ side, µs per call over 10 repetitions (min and median, wall-clock and CPU time), run
    now: the same machine state as the Python side."""
    run = subprocess.run([str(BENCH), "--benchmark_filter=^(BM_Crlb/ranging/9|BM_ClosedLoopStep/ranging/9)$",
                          "--benchmark_format=json", "--benchmark_repetitions=10"],
                         capture_output=True, text=True, check=True)
    scale = {"ns": 1e-3, "us": 1.0, "ms": 1e3, "s": 1e6}
    runs = {}
    for b in json.loads(run.stdout)["benchmarks"]:
        if b.get("run_type") == "iteration":
            for clock in ("real", "cpu"):
                runs.setdefault((b["run_name"], clock), []).append(b[f"{clock}_time"] * scale[b["time_unit"]])
    out = {}
    for (name, clock), times in runs.items():
        out.setdefault(name, {})[clock] = {"min": min(times), "median": statistics.median(times)}
    return out


def circle_nodes(n):
    """bench/crlb_bench.cpp's nodes: the user at the origin, N UAVs on the 45 m circle."""
    a = 2 * math.pi * np.arange(n) / n
    nodes = np.zeros((2, n + 1), order="F")
    nodes[:, 1:] = 45.0 * np.vstack([np.cos(a), np.sin(a)])
    return nodes


def loop_scenario(n):
    """bench/loop_bench.cpp's swarm(n): a circle of radius 2N/π m out to one of 45 + 2N/π m."""
    r0 = max(3.0, 2.0 * n / 3.14159)
    return skein.scenario_from_dict({
        "name": "bench", "dimension": 2, "user": [0, 0],
        "uavs": {"start": {"shape": "circle", "radius": r0, "count": n}, "target": {"shape": "circle", "radius": r0 + 45}},
        "sensing": {"model": "ranging"}, "simulation": {"steps": 2**30}})


def report(name, benchmark, cpp_us):
    """Python against C++ on the same clock — CPU time under --benchmark-timer=time.process_time (the
    documented command), wall-clock otherwise — as min against min (the least disturbed by the load)
    and median against median."""
    clock = "cpu" if getattr(benchmark, "_timer", None) is time.process_time else "real"
    ref = cpp_us[clock]
    py = {"min": benchmark.stats.stats.min * 1e6, "median": benchmark.stats.stats.median * 1e6}
    benchmark.extra_info.update(cpp_us=ref, overhead_us={k: py[k] - ref[k] for k in py})
    print(f"\n{name} ({clock}): " + ", ".join(
        f"{k} C++ {ref[k]:.2f} µs, Python {py[k]:.2f} µs, overhead {py[k] - ref[k]:+.2f} µs" for k in ("min", "median")))


def test_crlb(benchmark, cpp):
    nodes = circle_nodes(N)
    links, los = skein.all_links(nodes)
    model = skein.load_scenario(ROOT / "scenarios" / "paper-localization.yaml").sensor_model
    r = benchmark.pedantic(skein.crlb, (nodes, links, model), {"los": los}, rounds=300, iterations=100, warmup_rounds=5)
    assert np.isfinite(r.rmse_m)
    report("crlb N=9", benchmark, cpp["BM_Crlb/ranging/9"])


def test_closed_loop_step(benchmark, cpp):
    s = loop_scenario(N)
    state = {"loop": skein.ClosedLoop(s, 0), "k": 0}

    def step():
        state["loop"].step()
        state["k"] += 1
        if state["k"] == 1000:  # as the C++ benchmark: restart before the swarm settles
            state["loop"], state["k"] = skein.ClosedLoop(s, 0), 0

    benchmark.pedantic(step, rounds=300, iterations=100, warmup_rounds=5)
    report("ClosedLoop.step N=9", benchmark, cpp["BM_ClosedLoopStep/ranging/9"])
