"""examples/ranges_to_log.py: a generic per-pair range CSV becomes a log that skein localize reads."""
import csv
import math
import random
import subprocess
import sys

from conftest import SOURCE_DIR

CONVERTER = SOURCE_DIR / "examples" / "ranges_to_log.py"

# A user at the origin, UAV 1 on +x and three more UAVs, standing still (metres).
TRUTH = {0: (0.0, 0.0), 1: (4.0, 0.0), 2: (2.0, 3.0), 3: (-1.5, 2.5), 4: (1.0, -2.5)}
SCENARIO = """version: 1
name: converted-ranges
dimension: 2
uavs: {count: 4}
sensing:
  model: ranging
  ranging: {law: additive, sigma_m: 0.1, noise: gaussian}
"""


def convert(tmp_path, rows, *args):
    tmp_path.mkdir(parents=True, exist_ok=True)
    source = tmp_path / "ranges.csv"
    with open(source, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    out = tmp_path / "measurements.csv"
    run = subprocess.run([sys.executable, CONVERTER, source, out, *args], capture_output=True, text=True)
    return run, out


def two_way_readings(seed, seconds, rate_hz, sigma):
    """Every pair ranged in turn at rate_hz, each reading once per direction, with its σ."""
    rng = random.Random(seed)
    pairs = [(a, b) for a in TRUTH for b in TRUTH if a < b]
    rows, t = [["t", "a", "b", "range", "sigma"]], 0.0
    while t < seconds:
        for a, b in pairs:
            d = math.dist(TRUTH[a], TRUTH[b])
            for x, y in ((a, b), (b, a)):
                rows.append([f"{t:.4f}", x, y, repr(d + rng.gauss(0.0, sigma)), sigma])
            t += 1.0 / rate_hz
    return rows


def test_both_directions_become_one_reading_and_localize_reads_the_log(tmp_path, cli):
    run, log = convert(tmp_path, two_way_readings(1, 2.0, 50.0, 0.1), "--window", "0.5")
    assert run.returncode == 0, run.stderr
    lines = [l for l in log.read_text().splitlines() if not l.startswith("#")]
    assert lines[0] == "k,t_s,i,j,kind,value,los,sigma"
    rows = [l.split(",") for l in lines[1:]]
    assert {int(r[0]) for r in rows} == {0, 1, 2, 3}  # 2 s in windows of 0.5 s
    per_epoch = {}
    for r in rows:
        per_epoch.setdefault(r[0], []).append((int(r[2]), int(r[3])))
        assert int(r[2]) > int(r[3]) and r[4] == "range_m"
        assert float(r[7]) < 0.1  # the readings of a pair combined: σ/√n
    for pairs in per_epoch.values():
        assert len(pairs) == len(set(pairs)) == 10  # each pair once
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO)
    out = tmp_path / "localized"
    loc = subprocess.run([cli, "localize", log, "--scenario", scenario, "--out", out, "--no-plots"],
                         capture_output=True, text=True)
    assert loc.returncode == 0, loc.stdout + loc.stderr
    with open(out / "estimates.csv") as f:
        last = [r for r in csv.DictReader(f) if r["k"] == "3"]
    assert len(last) == 4
    for r in last:
        x, y = TRUTH[int(r["uav"])]
        # Up to the mirror image (range-only, no launch formation): UAV 2 at y ≥ 0 as here.
        assert math.hypot(float(r["x_m"]) - x, float(r["y_m"]) - y) < 0.25, r


def test_a_bad_line_is_named_and_nothing_is_written(tmp_path):
    rows = [["t", "a", "b", "range"], ["0.0", "1", "2", "3.5"], ["0.1", "1", "2", "far"]]
    run, out = convert(tmp_path, rows, "--window", "0.1")
    assert run.returncode == 2
    assert "ranges.csv:3: column 'range': expected a number, got 'far'" in run.stderr
    assert not out.exists()
    run, out = convert(tmp_path, [["time", "a", "b", "range"]], "--window", "0.1")
    assert run.returncode == 2 and "no column 't'" in run.stderr


def test_names_map_to_ids_and_readings_without_sigma_are_averaged(tmp_path):
    rows = [["t", "a", "b", "range"], ["10.0", "tag1", "tag2", "3.0"], ["10.02", "tag2", "tag1", "3.2"],
            ["10.3", "tag1", "base", "4.0"]]
    run, log = convert(tmp_path, rows, "--window", "0.25", "--nodes", "base=0,tag1=1,tag2=2")
    assert run.returncode == 0, run.stderr
    data = [l for l in log.read_text().splitlines() if not l.startswith("#")][1:]
    assert data == ["0,10.0,2,1,range_m,3.1,,", "1,10.25,1,0,range_m,4.0,,"]
    run, _ = convert(tmp_path, rows, "--window", "0.25", "--nodes", "tag1=1,tag2=2")
    assert run.returncode == 2 and "node 'base' is not in --nodes" in run.stderr


def test_the_default_is_an_asynchronous_log_that_track_follows_and_localize_bins_as_the_converter(tmp_path, cli):
    readings = two_way_readings(2, 2.0, 50.0, 0.1)
    run, log = convert(tmp_path, readings)
    assert run.returncode == 0, run.stderr
    assert "into an asynchronous log" in run.stdout
    lines = [l for l in log.read_text().splitlines() if not l.startswith("#")]
    assert lines[0] == "t_s,i,j,kind,value,los,sigma"
    assert len(lines) - 1 == len(readings) - 1  # every reading, both directions
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO)
    track = subprocess.run([cli, "track", log, "--scenario", scenario, "--rate", "2", "--process-noise", "0.05",
                            "--out", tmp_path / "tracked", "--no-plots"], capture_output=True, text=True)
    assert track.returncode == 0, track.stdout + track.stderr
    with open(tmp_path / "tracked" / "estimates.csv") as f:
        last = [r for r in csv.DictReader(f) if r["k"] == "3"]
    assert len(last) == 4
    for r in last:
        x, y = TRUTH[int(r["uav"])]
        assert math.hypot(float(r["x_m"]) - x, float(r["y_m"]) - y) < 0.25, r
        assert r["ambiguous"] == "0" and float(r["mirror_margin"]) > 3.0
    # The Python binding tracks it the same way.
    import skein
    ticks = skein.track_log(skein.load_scenario(scenario, replay=True), log, rate_hz=2, process_noise=0.05)
    assert [e.k for e in ticks] == [0, 1, 2, 3]
    for r in last:
        assert math.dist(ticks[3].estimate[:, int(r["uav"])], (float(r["x_m"]), float(r["y_m"]))) < 1e-12
    # localize --window bins it as the converter's --window does: the same estimates.
    estimates = []
    for name, source, extra in (("binned", convert(tmp_path / "b", readings, "--window", "0.5")[1], []),
                                ("windowed", log, ["--window", "0.5"])):
        out = tmp_path / name
        loc = subprocess.run([cli, "localize", source, "--scenario", scenario, "--out", out, "--no-plots", *extra],
                             capture_output=True, text=True)
        assert loc.returncode == 0, loc.stdout + loc.stderr
        with open(out / "estimates.csv") as f:
            estimates.append([(float(r["x_m"]), float(r["y_m"])) for r in csv.DictReader(f)])
    assert len(estimates[0]) == len(estimates[1]) == 16
    for a, b in zip(*estimates):
        assert math.dist(a, b) < 1e-9
