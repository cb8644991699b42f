"""The cost of the Python bindings at N = 9: one CRLB call and one closed-loop step from Python
against the same C++ calls (Google Benchmarks BM_Crlb/ranging/9 and BM_ClosedLoopStep/ranging/9 of
bench/, run in the same session), docs/benchmarks.md.

Not a pass/fail test. Run from the source tree after building (Release, with benchmarks):
    PYTHONPATH=build/python /usr/bin/python3 -m pytest python/bench/bench_bindings.py -p no:cacheprovider -q -s \
        --benchmark-timer=time.process_time
SKEIN_BENCH names the C++ benchmark binary (default build/bench/skein_bench).
"""
import json
import math
import os
import pathlib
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
    """The C++ side, µs per call (median of 5, wall-clock and CPU time), run now: the same machine state
    as the Python side."""
    run = subprocess.run([str(BENCH), "--benchmark_filter=^(BM_Crlb/ranging/9|BM_ClosedLoopStep/ranging/9)$",
                          "--benchmark_format=json", "--benchmark_repetitions=5",
                          "--benchmark_report_aggregates_only=true"], capture_output=True, text=True, check=True)
    scale = {"ns": 1e-3, "us": 1.0, "ms": 1e3, "s": 1e6}
    out = {}
    for b in json.loads(run.stdout)["benchmarks"]:
        if b.get("aggregate_name") == "median":
            out[b["run_name"]] = {"real": b["real_time"] * scale[b["time_unit"]],
                                  "cpu": b["cpu_time"] * scale[b["time_unit"]]}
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
    """Python's median against the C++ median of the same clock: CPU time under
    --benchmark-timer=time.process_time (the documented command), wall-clock otherwise."""
    cpu = getattr(benchmark, "_timer", None) is time.process_time
    ref = cpp_us["cpu" if cpu else "real"]
    py_us = benchmark.stats.stats.median * 1e6
    benchmark.extra_info.update(cpp_us=ref, overhead_us=py_us - ref)
    print(f"\n{name} ({'CPU' if cpu else 'wall'}): C++ {ref:.2f} µs, Python {py_us:.2f} µs, "
          f"overhead {py_us - ref:+.2f} µs (C++ wall {cpp_us['real']:.2f}, CPU {cpp_us['cpu']:.2f})")


def test_crlb(benchmark, cpp):
    nodes = circle_nodes(N)
    links, los = skein.all_links(nodes)
    model = skein.load_scenario(ROOT / "scenarios" / "paper-localization.yaml").sensor_model
    r = benchmark(skein.crlb, nodes, links, model, los=los)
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
