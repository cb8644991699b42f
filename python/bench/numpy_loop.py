"""The closed loop of `skein simulate SCENARIO --model ranging --policy paper` written in NumPy,
without skein: the paper's estimation model and the paper's control law over Monte Carlo trials
(docs/model.md), and the formation RMSE per step averaged over the trials, eq. (22). Run from the
repository (Debian's python3, with python3-numpy and python3-yaml):

    python3 python/bench/numpy_loop.py scenarios/paper-formation-los.yaml
        [--trials 20] [--steps K] [--seed S] [--batch B]
        [--check DIR]          (compare with a `skein simulate` output directory: rmse.csv, summary.json)
        [--compare build/skein] [--runs 5] [--numpy-runs 3]
                               (run the CLI on the same trials, --threads 1, compare the curves, then
                                time both as whole processes and print the ratio)

Per trial, for k = 0..K (src/sim/simulator.cpp, swarm.cpp): the relative frame of the true
positions (origin the user, +x toward UAV 1); the estimate θ̂ = θ + ω, ω ~ N(0, κ), κ = J⁻¹ the
anchor-free bound of the ranging law (user and UAV 1 known, A = (1 + 2ξσ0²)/(σ0 d)² per link)
evaluated at the previous estimate θ̂⁽ᵏ⁻¹⁾ (θ⁽⁰⁾ at k = 0), links shorter than d_S/2 left out, J's
eigenvalues floored at 1/σ_max² where it is not positive definite (src/estimation/paper_model.cpp,
src/bounds/crlb.cpp); then, while k < K, the nominal steps s = −min(γ, ‖e‖) e/‖e‖ toward the targets
(e = θ̂_i − θ*_i, γ = v Δt) turned into the world, made safe by eq. (21) against the true positions
(u = P s − N (NᵀN)⁺ g over the pairs closer than d_S; src/control/controller.cpp), executed as
u + N(0, σ_a² I), σ_a = control.actuation_noise_m (0.05 m by default).

The trials are independent: --batch B flies B of them at once along a leading array axis (default:
all); --batch 1 flies one after the other. The generator is NumPy's, seeded by (seed, first trial of
the batch): the draws differ from skein's, the distributions do not, so the comparison with skein is
within Monte Carlo error (bootstrap over the trials). --compare runs every process with
OPENBLAS_NUM_THREADS=1 and OMP_NUM_THREADS=1 (single-threaded BLAS on both sides).

Supported: the scenarios this loop covers — 2-D, no obstacles, unlimited sensing range, a static
user, uavs.reference 1, simulation.estimator paper; anything else is refused.
"""
import argparse
import csv
import json
import math
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml  # python3-yaml

SIGMA_MAX_M = 100.0  # CrlbOptions::sigma_max_m: J's eigenvalue floor 1/σ_max²
FRAME_TOLERANCE_M = 1e-9  # relative_frame: UAV 1 closer to the user keeps the last frame


# ---- The scenario -------------------------------------------------------------------------------

def refuse(condition, what):
    """Stops on a scenario feature this loop does not cover."""
    if condition:
        raise SystemExit(f"numpy_loop.py: {what} is not covered by this loop")


def formation(spec, count):
    """A formation as a count × 2 array: a list of points, or {shape: circle, radius: r} about the
    origin, UAV i at the angle 2π(i − 1)/count (io/scenario.cpp's circle_formation)."""
    if isinstance(spec, dict):
        refuse(spec.get("shape") != "circle", f"the generator {spec}")
        angle = 2.0 * np.pi * np.arange(count) / count
        return spec["radius"] * np.column_stack([np.cos(angle), np.sin(angle)])
    return np.asarray(spec, dtype=float).reshape(-1, 2)


def read_scenario(path, trials=None, steps=None, seed=None):
    """The loop's numbers from the scenario file, with the command line's overrides (sensing.model
    ranging and control.policy paper, as the skein command sets them)."""
    data = yaml.safe_load(pathlib.Path(path).read_text())
    sensing, control = data.get("sensing", {}), data.get("control", {})
    ranging, simulation = sensing.get("ranging", {}), data.get("simulation", {})
    refuse(data.get("dimension", 2) != 2, "dimension 3")
    refuse(bool(data.get("obstacles")), "an obstacle")
    refuse("max_range_m" in sensing, "a sensing range")
    refuse(isinstance(data.get("user"), dict), "a walking user")
    refuse(data["uavs"].get("reference", 1) != 1, "uavs.reference other than 1")
    refuse(simulation.get("estimator", "paper") not in ("paper", "crlb"), "an estimator of the measurements")
    refuse(isinstance(data["uavs"]["start"], dict), "a generated start")
    start = formation(data["uavs"]["start"], None)
    n = len(start)
    user = np.asarray(data.get("user", [0.0, 0.0]), dtype=float)
    target = formation(data["uavs"].get("target", {"shape": "circle", "radius": 45.0}), n)
    alpha = ranging.get("path_loss_exponent", 2.0)
    return {
        "launch": np.vstack([user, start]),  # (N + 1) × 2 world positions, row 0 the user
        "target": target,                     # N × 2, relative frame
        "sigma0": math.log(10.0) / (10.0 * alpha) * ranging.get("sigma_sh_db", 3.4),  # LOS, eq. (11)
        "xi": sensing.get("xi", 1),
        "step_m": control.get("speed", 1.0) * control.get("dt", 0.1),
        "safety_m": control.get("safety_distance", 0.5),
        "actuation_m": control.get("actuation_noise_m", 0.05),
        "steps": steps or simulation.get("steps", 1200),
        "trials": trials or simulation.get("trials", 100),
        "seed": simulation.get("seed", 1) if seed is None else seed,
    }


# ---- The world side: frame and motion -----------------------------------------------------------

def frame_rotation(world, previous):
    """R (B × 2 × 2, rows the frame's axes) of each trial's relative frame: +x toward UAV 1, +y that
    turned by +π/2; `previous` kept where UAV 1 is on the user."""
    baseline = world[:, 1] - world[:, 0]
    d1 = np.linalg.norm(baseline, axis=1)
    ok = d1 >= FRAME_TOLERANCE_M
    c, s = baseline[:, 0] / np.where(ok, d1, 1.0), baseline[:, 1] / np.where(ok, d1, 1.0)
    rotation = np.stack([np.stack([c, s], axis=1), np.stack([-s, c], axis=1)], axis=1)
    return np.where(ok[:, None, None], rotation, previous)


def to_relative(world, rotation):
    """θ = R (p − p_user) of every node, B × (N + 1) × 2."""
    return np.einsum("bij,bnj->bni", rotation, world - world[:, :1])


def move(world, steps, actuation_m, rng):
    """The UAVs execute the world steps as u + N(0, σ_a² I); the user stays."""
    world = world.copy()
    world[:, 1:] += steps + actuation_m * rng.standard_normal(steps.shape)
    return world


# ---- The paper's estimation model ---------------------------------------------------------------

def fisher_information(nodes, sigma0, xi, min_link_m):
    """J (B × 2(N−1) × 2(N−1)) of the ranging law on the unknowns θ = (x_2, y_2, …, x_N, y_N) at the
    B × (N + 1) × 2 `nodes`: every pair closer than `min_link_m` left out, each other link adding
    (A/d²) ΔΔᵀ, A = (1 + 2ξσ0²)/(σ0² d²), as [M −M; −M M] on its two nodes."""
    delta = nodes[:, :, None, :] - nodes[:, None, :, :]
    d2 = (delta ** 2).sum(axis=-1)
    index = np.arange(nodes.shape[1])
    linked = (d2 >= min_link_m ** 2) & (index[:, None] != index[None, :])
    weight = np.where(linked, (1.0 + 2.0 * xi * sigma0 ** 2) / (sigma0 ** 2 * np.where(linked, d2, 1.0) ** 2), 0.0)
    m = weight[..., None, None] * delta[..., :, None] * delta[..., None, :]  # B × M × M × 2 × 2
    blocks = -m
    blocks[:, index, index] = m.sum(axis=2)
    free = blocks[:, 2:, 2:].transpose(0, 1, 3, 2, 4)  # the unknowns: UAVs 2…N
    size = 2 * free.shape[1]
    return free.reshape(len(nodes), size, size)


def cholesky_or_none(fisher):
    """Each J's lower Cholesky factor where it passes skein's pivot test (every pivot L_kk² at least
    max(1/σ_max², 1e-12 max J_kk)), else None."""
    try:
        factors = list(np.linalg.cholesky(fisher))
    except np.linalg.LinAlgError:  # some J of the batch is not positive definite: one by one
        factors = []
        for j in fisher:
            try:
                factors.append(np.linalg.cholesky(j))
            except np.linalg.LinAlgError:
                factors.append(None)
    floor = 1.0 / SIGMA_MAX_M ** 2
    return [l if l is not None and np.diagonal(l).min() ** 2 >= max(floor, 1e-12 * np.diagonal(j).max()) else None
            for l, j in zip(factors, fisher)]


def floored_sample(fisher, noise):
    """ω = V Λ^{-1/2} n with J's eigenvalues below 1/σ_max² raised to it."""
    lam, v = np.linalg.eigh(fisher)
    return v @ (noise / np.sqrt(np.maximum(lam, 1.0 / SIGMA_MAX_M ** 2)))


def draw_error(fisher, rng):
    """ω ~ N(0, J⁻¹) for each J of the batch: Lᵀ ω = n through the Cholesky factor, or the
    eigenvalue floor where J is not positive definite; with the count of floored J."""
    noise = rng.standard_normal(fisher.shape[:2])
    factors = cholesky_or_none(fisher)
    if all(l is not None for l in factors):
        return np.linalg.solve(np.stack(factors).transpose(0, 2, 1), noise[..., None])[..., 0], 0
    omega = np.empty_like(noise)
    for b, l in enumerate(factors):
        omega[b] = np.linalg.solve(l.T, noise[b]) if l is not None else floored_sample(fisher[b], noise[b])
    return omega, sum(l is None for l in factors)


def paper_estimate(truth, previous, s, rng):
    """θ̂ = θ + ω, ω ~ N(0, κ(previous)); the user and UAV 1 exactly; with the floored count."""
    omega, floored = draw_error(fisher_information(previous, s["sigma0"], s["xi"], 0.5 * s["safety_m"]), rng)
    estimate = truth.copy()
    estimate[:, 2:] += omega.reshape(len(truth), -1, 2)
    return estimate, floored


# ---- The paper's control law --------------------------------------------------------------------

def nominal_steps(estimate, target, step_m):
    """s_i = −min(γ, ‖e‖) e/‖e‖, e = θ̂_i − θ*_i (zero at the target); B × N × 2."""
    e = estimate[:, 1:] - target
    d = np.linalg.norm(e, axis=-1, keepdims=True)
    return np.where(d > 0.0, -np.minimum(step_m, d) * e / np.where(d > 0.0, d, 1.0), 0.0)


def pinv_sym(g):
    """Moore–Penrose pseudo-inverse of a small symmetric PSD matrix (eigenvalues above 1e-10 max(1, |λ|))."""
    lam, v = np.linalg.eigh(g)
    cut = 1e-10 * max(1.0, np.abs(lam).max())
    inv = np.divide(1.0, lam, out=np.zeros_like(lam), where=lam > cut)
    return (v * inv) @ v.T


def projected_step(s, p, others, indices, i, safety_m):
    """Eq. (21) for one UAV at p with nominal step s against the nodes `others` (their `indices`)
    closer than d_S: u = s − N (NᵀN)⁺ (Nᵀ s + g), n = (p − p_j)/d, g = d − d_S."""
    delta = p - others
    d = np.linalg.norm(delta, axis=1)
    fixed = np.where(indices < i, 1.0, -1.0)[:, None] * np.array([1.0, 0.0])  # coincident nodes
    n = np.where(d[:, None] > 1e-12, delta / np.where(d > 1e-12, d, 1.0)[:, None], fixed).T
    gp = pinv_sym(n.T @ n)
    u = s - n @ (gp @ (n.T @ s)) - n @ (gp @ (d - safety_m))
    return u if np.isfinite(u).all() else np.zeros_like(u)


def paper_steps(nominal, world, safety_m):
    """The safe world steps (B × N × 2): the nominal step where no other node is closer than d_S,
    eq. (21) over the closer ones otherwise; with the count of activated constraints."""
    d = np.linalg.norm(world[:, 1:, None, :] - world[:, None, :, :], axis=-1)  # B × N × (N + 1)
    nodes = np.arange(world.shape[1])
    close = (d < safety_m) & (nodes[None, None, :] != nodes[None, 1:, None])
    steps = nominal.copy()
    for b, i in zip(*np.nonzero(close.any(axis=2))):
        j = np.flatnonzero(close[b, i])
        steps[b, i] = projected_step(nominal[b, i], world[b, i + 1], world[b, j], j, i + 1, safety_m)
    return steps, int(close.sum())


# ---- The loop -----------------------------------------------------------------------------------

def fly(s, trials, rng):
    """`trials` trials at once: per step k = 0..K the squared target errors ‖θ_i − θ*_i‖² ((K+1) ×
    B × N) and the estimation errors (1/(N−1)) Σ_{i≥2} ‖θ̂_i − θ_i‖² ((K+1) × B), with the counts
    of activated constraints and of floored J."""
    world = np.repeat(s["launch"][None], trials, axis=0)
    rotation = frame_rotation(world, np.repeat(np.eye(2)[None], trials, axis=0))
    truth = to_relative(world, rotation)
    estimate, floored = paper_estimate(truth, truth, s, rng)
    err2 = np.empty((s["steps"] + 1, trials, len(s["target"])))
    est2 = np.empty((s["steps"] + 1, trials))
    activated = 0
    for k in range(s["steps"] + 1):
        err2[k] = ((truth[:, 1:] - s["target"]) ** 2).sum(axis=-1)
        est2[k] = ((estimate[:, 2:] - truth[:, 2:]) ** 2).sum(axis=(1, 2)) / (truth.shape[1] - 2)
        if k == s["steps"]:
            break
        nominal_world = np.einsum("bji,bnj->bni", rotation, nominal_steps(estimate, s["target"], s["step_m"]))
        steps, active = paper_steps(nominal_world, world, s["safety_m"])
        world = move(world, steps, s["actuation_m"], rng)
        rotation = frame_rotation(world, rotation)
        truth = to_relative(world, rotation)
        estimate, f = paper_estimate(truth, estimate, s, rng)
        activated += active
        floored += f
    return err2, est2, activated, floored


def simulate(s, batch):
    """Every trial, `batch` at a time: err2 ((K+1) × trials × N), est2 ((K+1) × trials) and the counts."""
    parts, activated, floored = [], 0, 0
    for first in range(0, s["trials"], batch):
        rng = np.random.default_rng([s["seed"], first])
        err2, est2, a, f = fly(s, min(batch, s["trials"] - first), rng)
        parts.append((err2, est2))
        activated += a
        floored += f
    err2, est2 = (np.concatenate([p[n] for p in parts], axis=1) for n in (0, 1))
    return err2, est2, activated, floored


def formation_rmse(err2):
    """RMSE⁽ᵏ⁾ = (1/N) Σ_i √((1/N_MC) Σ_m ‖θ_im − θ*_i‖²), eq. (22), per step."""
    return np.sqrt(err2.mean(axis=1)).mean(axis=1)


def estimation_rmse(est2):
    """√((1/N_MC) Σ_m (1/(N−1)) Σ_{i≥2} ‖θ̂_im − θ_im‖²) per step."""
    return np.sqrt(est2.mean(axis=1))


# ---- Against skein ------------------------------------------------------------------------------

def read_skein(directory):
    """skein simulate's formation RMSE curve (rmse.csv) and its summary.json."""
    with open(pathlib.Path(directory) / "rmse.csv") as f:
        rmse = np.array([float(row["rmse_m"]) for row in csv.DictReader(f)])
    return rmse, json.loads((pathlib.Path(directory) / "summary.json").read_text())


def bootstrap_se(err2, est2, draws=400, seed=0):
    """Standard errors over the trials (bootstrap) of the final formation RMSE, of the step mean
    of the formation and the estimation RMSE, and of the step median of the estimation RMSE."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, err2.shape[1], size=(draws, err2.shape[1]))
    final = [formation_rmse(err2[-1:, p])[0] for p in picks]
    mean = [formation_rmse(err2[:, p]).mean() for p in picks]
    est = [estimation_rmse(est2[:, p]).mean() for p in picks]
    median = [np.median(estimation_rmse(est2[:, p])) for p in picks]
    return np.std(final), np.std(mean), np.std(est), np.std(median)


def comparison(err2, est2, activated, floored, skein_dir):
    """Lines comparing this loop's curves with skein's output directory, and whether each
    difference is within 3 Monte Carlo standard errors of the difference of two independent runs
    (√2 × this run's bootstrap SE)."""
    rmse, summary = read_skein(skein_dir)
    ours, est = formation_rmse(err2), estimation_rmse(est2)
    if len(rmse) != len(ours):
        raise SystemExit(f"numpy_loop.py: skein's rmse.csv has {len(rmse) - 1} steps, this run {len(ours) - 1}")
    skein_est = np.array(summary["estimation_rmse_m"])
    se_final, se_mean, se_est, se_median = (math.sqrt(2.0) * x for x in bootstrap_se(err2, est2))
    rows = [("final formation RMSE [m]", ours[-1], rmse[-1], se_final),
            ("formation RMSE, mean over k [m]", ours.mean(), rmse.mean(), se_mean),
            ("estimation RMSE, mean over k [m]", est.mean(), skein_est.mean(), se_est),
            ("estimation RMSE, median over k [m]", np.median(est), np.median(skein_est), se_median)]
    lines = [f"{'':34s} {'numpy':>10s} {'skein':>10s} {'diff':>8s} {'SE(diff)':>9s}"]
    ok = True
    for name, a, b, se in rows:
        within = abs(a - b) <= 3.0 * se
        ok = ok and within
        lines.append(f"{name:34s} {a:10.4f} {b:10.4f} {100.0 * (a - b) / b:+7.2f}% {se:9.4f}"
                     f"  {'within' if within else 'BEYOND'} 3 SE")
    rel = np.abs(ours - rmse) / rmse
    lines.append(f"formation RMSE curve: largest |numpy − skein| / skein {100.0 * rel.max():.2f} % "
                 f"(k = {rel.argmax()}), mean {100.0 * rel.mean():.2f} %")
    lines.append(f"activated constraints: numpy {activated}, skein {summary['control']['activated']}; "
                 f"floored J (unobservable steps): numpy {floored}, skein {summary['unobservable_steps']}")
    lines.append(f"check against skein: {'PASS' if ok else 'FAIL'}")
    return lines, ok


# ---- Timing the two as whole processes ----------------------------------------------------------

def single_threaded_env():
    """The environment of every timed process: single-threaded BLAS (OpenBLAS, OpenMP)."""
    return dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")


def wall_times(command, runs):
    """Wall-clock seconds of `runs` runs of `command` as a process, start-up included."""
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(command, env=single_threaded_env(), check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return times


def skein_command(cli, a, out):
    """The skein simulate command of this comparison."""
    command = [str(cli), "simulate", a.scenario, "--model", "ranging", "--policy", "paper", "--trials", str(a.trials),
               "--threads", "1", "--no-plots", "--out", str(out)]
    if a.steps:
        command += ["--steps", str(a.steps)]
    if a.seed is not None:
        command += ["--seed", str(a.seed)]
    return command


def numpy_command(a, batch):
    """This script as a process on the same trials, printing its curve only."""
    command = [sys.executable, __file__, a.scenario, "--trials", str(a.trials), "--batch", str(batch), "--quiet"]
    if a.steps:
        command += ["--steps", str(a.steps)]
    if a.seed is not None:
        command += ["--seed", str(a.seed)]
    return command


def compare(a, s, err2, est2, activated, floored):
    """Runs skein on the same trials, checks the curves, then times both as processes; the lines to
    print and whether the check passed."""
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "out"
        command = skein_command(a.compare, a, out)
        subprocess.run(command, env=single_threaded_env(), check=True, stdout=subprocess.DEVNULL)
        lines, ok = comparison(err2, est2, activated, floored, out)
        skein_times = wall_times(command, a.runs)
    lines += ["", f"whole processes, wall clock, OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1, {s['trials']} trials × "
                  f"{s['steps']} steps:"]
    cli = statistics.median(skein_times)
    lines.append(f"  skein ({' '.join(command[1:-2])}): median {1e3 * cli:.1f} ms of {a.runs} "
                 f"(min {1e3 * min(skein_times):.1f}, max {1e3 * max(skein_times):.1f})")
    for batch in sorted({a.batch or s["trials"], 1}, reverse=True):
        t = wall_times(numpy_command(a, batch), a.numpy_runs)
        label = "all trials at once" if batch >= s["trials"] else f"--batch {batch}"
        median = statistics.median(t)
        lines.append(f"  numpy ({label}): median {1e3 * median:.1f} ms of {a.numpy_runs} "
                     f"(min {1e3 * min(t):.1f}, max {1e3 * max(t):.1f}); numpy / skein = {median / cli:.1f}×")
    return lines, ok


# ---- The command --------------------------------------------------------------------------------

def report(s, err2, est2, activated, floored, seconds):
    """The run's summary lines."""
    rmse, est = formation_rmse(err2), estimation_rmse(est2)
    every = max(1, s["steps"] // 10)
    lines = [f"{s['trials']} trials × {s['steps']} steps in {seconds:.3f} s (the loop, in this process)",
             f"final formation RMSE {rmse[-1]:.4f} m; final estimation RMSE {est[-1]:.4f} m; "
             f"{activated} activated constraints; {floored} floored J",
             "| k | formation RMSE [m] | estimation RMSE [m] |", "|---|---|---|"]
    lines += [f"| {k} | {rmse[k]:.4f} | {est[k]:.4f} |" for k in range(0, s["steps"] + 1, every)]
    return lines


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario")
    p.add_argument("--trials", type=int, default=None, help="override simulation.trials")
    p.add_argument("--steps", type=int, default=None, help="override simulation.steps")
    p.add_argument("--seed", type=int, default=None, help="override simulation.seed")
    p.add_argument("--batch", type=int, default=None, help="trials flown at once (default: all)")
    p.add_argument("--check", metavar="DIR", help="compare with a skein simulate output directory")
    p.add_argument("--compare", metavar="SKEIN", help="the skein CLI: check against it, then time both")
    p.add_argument("--runs", type=int, default=5, help="--compare: timed runs of skein (median)")
    p.add_argument("--numpy-runs", type=int, default=3, help="--compare: timed runs of this loop (median)")
    p.add_argument("--quiet", action="store_true", help="print the final formation RMSE only")
    a = p.parse_args()
    s = read_scenario(a.scenario, a.trials, a.steps, a.seed)
    a.trials = s["trials"]
    t0 = time.perf_counter()
    err2, est2, activated, floored = simulate(s, a.batch or s["trials"])
    seconds = time.perf_counter() - t0
    if a.quiet:
        print(f"{formation_rmse(err2)[-1]:.6f}")
        return
    print("\n".join(report(s, err2, est2, activated, floored, seconds)))
    ok = True
    if a.check:
        lines, ok = comparison(err2, est2, activated, floored, a.check)
        print("\n".join([""] + lines))
    if a.compare:
        lines, ok = compare(a, s, err2, est2, activated, floored)
        print("\n".join([""] + lines))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
