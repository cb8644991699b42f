#!/usr/bin/env python3
"""Figures of `skein reproduce` (matplotlib). Reads the CSVs that skein wrote; computes nothing.

usage: skein_plot.py fig4 ELLIPSES.csv OUT.png --known "x0,y0;x1,y1"
       skein_plot.py fig5 RMSE_VS_N.csv OUT.png
       skein_plot.py trajectories TRAJ.csv OUT.png --user X,Y [--obstacles "x0,y0,x1,y1;..."]
                     [--targets "x,y;x,y;..."] [--title T] [--every 100]
       skein_plot.py fig6 OUT.png --user X,Y --panel TITLE TRAJ.csv OBSTACLES (4 times: ranging LOS,
                     bearing LOS, ranging NLOS, bearing NLOS) [--targets "x,y;..."] [--every 100]
       skein_plot.py fig7 RMSE_VS_K.csv OUT.png
       skein_plot.py fig8 RANGING.csv BEARING.csv OUT.png
       skein_plot.py localize ESTIMATES.csv OUT.png [--title T] [--every 100]
       skein_plot.py sweep SUMMARY.csv KEY OUT.png [--title T]
       skein_plot.py flight FLIGHT.csv OUT.gif [--mp4 OUT.mp4] [--obstacles ...] [--title T] [--fps 15]

Trajectory CSVs have columns k,uav,x,y,x_est,y_est[,x_target,y_target] (world frame, metres; the
targets where step k's frame puts them: `trajectories` draws the last step's, and --targets faint
as the start frame's). OBSTACLES is
"x0,y0,x1,y1;..." (min and max corner of each rectangle) or "-" for none. Values that begin
with a minus sign ("-26,4,-20,12") are accepted as option arguments.
Errors in an input file end the script with exit status 1 and a one-line message naming the file.
"""
import argparse
import csv
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Ellipse, Patch, Rectangle  # noqa: E402

LABELS = {
    "ranging_xi0": r"Ranging-only, $\xi=0$",
    "ranging_xi1": r"Ranging-only, $\xi=1$",
    "bearing": "Bearing-only",
}
COLORS = {"ranging_xi0": "tab:red", "ranging_xi1": "black", "bearing": "tab:blue"}
RMSE_K_LABEL = r"$\mathsf{RMSE}^{(k)}$ [m]"
TIME_LABEL = r"Discrete time instant, $k$"


class InputError(Exception):
    """A problem with an input file or argument; reported as one line, without a traceback."""


def read_rows(path, required=()):
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            header = reader.fieldnames or []
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror or e}") from None
    except csv.Error as e:
        raise InputError(f"{path}: malformed CSV: {e}") from None
    if not header:
        raise InputError(f"{path}: empty CSV (no header)")
    if not rows:
        raise InputError(f"{path}: empty CSV (header but no data rows)")
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} (has {', '.join(header)})")
    return rows


def column(rows, col, path, kind=float):
    """The values of one column, converted with kind; a bad cell names the file, line and column."""
    out = []
    for i, r in enumerate(rows):
        v = r.get(col)
        try:
            out.append(kind(v))
        except (TypeError, ValueError):
            raise InputError(f"{path}: line {i + 2}: column {col}: not a number: {v!r}") from None
    return out


def parse_points(text, what, width=2):
    """'a,b;c,d' -> [(a, b), (c, d)] with `width` numbers per item; '' or '-' -> []."""
    text = (text or "").strip()
    if text in ("", "-"):
        return []
    out = []
    for item in text.split(";"):
        if not item.strip():
            continue
        try:
            vals = tuple(float(v) for v in item.split(","))
        except ValueError:
            vals = ()
        if len(vals) != width:
            raise InputError(f"{what}: expected {width} comma-separated numbers per item, got {item!r}")
        out.append(vals)
    return out


def fig4(args):
    rows = read_rows(args.csv, ("model", "uav", "x", "y", "semi_major_m", "semi_minor_m", "angle_deg"))
    known = [tuple(float(v) for v in p.split(",")) for p in args.known.split(";")] if args.known else []
    fig, ax = plt.subplots(figsize=(6.4, 6.6))
    seen = set()
    for r in rows:
        m = r["model"]
        e = Ellipse((float(r["x"]), float(r["y"])), 2 * float(r["semi_major_m"]), 2 * float(r["semi_minor_m"]),
                    angle=float(r["angle_deg"]), fill=False, color=COLORS.get(m, "grey"), lw=1.4,
                    label=LABELS.get(m, m) if m not in seen else None)
        seen.add(m)
        ax.add_patch(e)
    uav = {}
    for r in rows:
        uav[r["uav"]] = (float(r["x"]), float(r["y"]))
    ax.plot([p[0] for p in uav.values()], [p[1] for p in uav.values()], "o", mfc="none", mec="k", ms=6,
            label="unknown UAVs")
    if known:
        ax.plot([p[0] for p in known], [p[1] for p in known], "x", color="k", ms=9, mew=2,
                label="known nodes (user, UAV 1)")
    for k, (x, y) in uav.items():
        ax.annotate(k, (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.12)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Localization error ellipses (1-σ, anchor-free CRLB)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(args.png, dpi=150)


def fig5(args):
    rows = read_rows(args.csv, ("N", "ranging_xi0", "ranging_xi1", "bearing"))
    n = [int(r["N"]) for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for col, marker in (("ranging_xi0", "s"), ("ranging_xi1", "o"), ("bearing", "^")):
        ax.plot(n, [float(r[col]) for r in rows], marker=marker, color=COLORS[col], label=LABELS[col])
    ax.set_xlabel("Number of UAVs, $N$")
    ax.set_ylabel("RMSE [m]")
    ax.set_ylim(bottom=0)
    ax.set_xticks(n)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title("RMSE of the anchor-free CRLB vs number of UAVs")
    fig.tight_layout()
    fig.savefig(args.png, dpi=150)


# ---------------------------------------------------------------- trajectories (Fig. 6)

def read_trajectories(path):
    """{uav: (k[], x[], y[])} sorted by k, from a k,uav,x,y,... trajectory CSV."""
    rows = read_rows(path, ("k", "uav", "x", "y"))
    ks = column(rows, "k", path, int)
    xs = column(rows, "x", path)
    ys = column(rows, "y", path)
    by_uav = {}
    for r, k, x, y in zip(rows, ks, xs, ys):
        by_uav.setdefault(r["uav"].strip(), []).append((k, x, y))
    out = {}
    for u, pts in by_uav.items():
        pts.sort()
        out[u] = tuple(np.array(v) for v in zip(*pts))

    def order(u):
        try:
            return (0, int(u), u)
        except ValueError:
            return (1, 0, u)
    return {u: out[u] for u in sorted(out, key=order)}


def scene_extent(trajs, user, obstacles, targets):
    """(xmin, xmax, ymin, ymax) of everything drawn, with a margin."""
    xs = [user[0]] + [v for o in obstacles for v in (o[0], o[2])] + [t[0] for t in targets]
    ys = [user[1]] + [v for o in obstacles for v in (o[1], o[3])] + [t[1] for t in targets]
    for _, x, y in trajs.values():
        xs.extend(x[np.isfinite(x)])
        ys.extend(y[np.isfinite(y)])
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    pad = 0.06 * max(x1 - x0, y1 - y0, 1.0)
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def draw_trajectories(ax, trajs, user, obstacles, targets, every, title=None, extent=None, start_targets=(),
                      target_label="target"):
    """One navigation scene as in the paper's Fig. 6; returns (handles, labels) for a legend.
    `start_targets` (faint): the targets where the start frame put them, beside `targets`."""
    cmap = plt.get_cmap("tab10" if len(trajs) <= 10 else "tab20")
    for x0, y0, x1, y1 in obstacles:
        ax.add_patch(Rectangle((min(x0, x1), min(y0, y1)), abs(x1 - x0), abs(y1 - y0), facecolor="0.6",
                               edgecolor="0.35", lw=0.8, zorder=1))
    for i, (k, x, y) in enumerate(trajs.values()):
        c = cmap(i % cmap.N)
        ax.plot(x, y, "--", color=c, lw=1.0, zorder=2)
        if every > 0:
            mid = (k % every == 0) & (k != k[0]) & (k != k[-1])
            ax.plot(x[mid], y[mid], "o", color=c, ms=2.8, mec="none", zorder=3)
    starts = np.array([(x[0], y[0]) for _, x, y in trajs.values()])
    finals = np.array([(x[-1], y[-1]) for _, x, y in trajs.values()])
    ax.plot(starts[:, 0], starts[:, 1], "s", mfc="white", mec="black", mew=0.9, ms=6, zorder=4)
    ax.plot(finals[:, 0], finals[:, 1], "s", mfc="cyan", mec="0.2", mew=0.6, ms=6, zorder=4)
    if start_targets:
        ax.plot([t[0] for t in start_targets], [t[1] for t in start_targets], "+", color="0.6", ms=6, mew=0.8,
                zorder=5)
    if targets:
        ax.plot([t[0] for t in targets], [t[1] for t in targets], "+", color="black", ms=6, mew=1.0, zorder=5)
    ax.plot([user[0]], [user[1]], "^", mfc="red", mec="darkred", ms=9, zorder=6)
    x0, x1, y0, y1 = extent or scene_extent(trajs, user, obstacles, targets)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)

    entries = [("user", Line2D([], [], ls="none", marker="^", mfc="red", mec="darkred", ms=8))]
    if obstacles:
        entries.append(("obstacle", Patch(facecolor="0.6", edgecolor="0.35")))
    entries += [("UAV trajectories", Line2D([], [], ls="--", color="0.3", lw=1.0)),
                ("start (k = 0)", Line2D([], [], ls="none", marker="s", mfc="white", mec="black", ms=6)),
                ("final (k = K)", Line2D([], [], ls="none", marker="s", mfc="cyan", mec="0.2", ms=6))]
    if every > 0:
        entries.append((f"every {every} steps", Line2D([], [], ls="none", marker="o", color="0.3", ms=3)))
    if targets:
        entries.append((target_label, Line2D([], [], ls="none", marker="+", color="black", ms=6)))
    if start_targets:
        entries.append(("target (start frame)", Line2D([], [], ls="none", marker="+", color="0.6", ms=6)))
    labels = [e[0] for e in entries]
    handles = [e[1] for e in entries]
    return handles, labels


def parse_user(text):
    pts = parse_points(text, "--user")
    if len(pts) != 1:
        raise InputError(f"--user: expected one point X,Y, got {text!r}")
    return pts[0]


def read_trajectories_3d(path):
    """{uav: (k[], x[], y[], z[])} sorted by k, from a k,uav,x,y,z,... CSV (3-D scenarios)."""
    rows = read_rows(path, ("k", "uav", "x", "y", "z"))
    by_uav = {}
    for r, k, x, y, z in zip(rows, column(rows, "k", path, int), column(rows, "x", path), column(rows, "y", path),
                             column(rows, "z", path)):
        by_uav.setdefault(r["uav"].strip(), []).append((k, x, y, z))
    out = {u: tuple(np.array(v) for v in zip(*sorted(pts))) for u, pts in by_uav.items()}
    return {u: out[u] for u in sorted(out, key=lambda u: (0, int(u)) if u.isdigit() else (1, 0))}


def box_edges(b):
    """The 12 edges of the box (x0, y0, z0, x1, y1, z1) as pairs of 3-D points."""
    x0, y0, z0, x1, y1, z1 = b
    c = [(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)]
    return [(c[i], c[j]) for i in range(8) for j in range(i + 1, 8)
            if sum(a != b for a, b in zip(c[i], c[j])) == 1]


def final_targets(path, width):
    """The targets of a trajectory CSV's last step (x_target, y_target[, z_target]: where the final
    step's frame puts them), or [] without those columns."""
    cols = ("x_target", "y_target", "z_target")[:width]
    rows = read_rows(path, ("k", "uav"))
    if any(c not in rows[0] for c in cols):
        return []
    ks = column(rows, "k", path, int)
    last = [r for r, k in zip(rows, ks) if k == max(ks)]
    return list(zip(*(column(last, c, path) for c in cols)))


def trajectories_3d(args):
    """A 3-D scene: perspective view and top view side by side."""
    user = parse_points(args.user, "--user", 3)
    if len(user) != 1:
        raise InputError(f"--user: expected one point X,Y,Z, got {args.user!r}")
    user = user[0]
    obstacles = parse_points(args.obstacles, "--obstacles", 6)
    start_targets = parse_points(args.targets, "--targets", 3)
    targets = final_targets(args.csv, 3)
    if not targets:
        targets, start_targets = start_targets, []
    trajs = read_trajectories_3d(args.csv)
    fig = plt.figure(figsize=(12.8, 6.6))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    cmap = plt.get_cmap("tab10" if len(trajs) <= 10 else "tab20")
    for b in obstacles:
        for p, q in box_edges(b):
            ax3.plot(*zip(p, q), color="0.45", lw=0.8)
    for i, (k, x, y, z) in enumerate(trajs.values()):
        ax3.plot(x, y, z, "--", color=cmap(i % cmap.N), lw=1.0)
    ax3.scatter([t[1][0] for t in trajs.values()], [t[2][0] for t in trajs.values()],
                [t[3][0] for t in trajs.values()], marker="s", facecolors="white", edgecolors="black", s=25)
    ax3.scatter([t[1][-1] for t in trajs.values()], [t[2][-1] for t in trajs.values()],
                [t[3][-1] for t in trajs.values()], marker="s", color="cyan", edgecolors="0.2", s=25)
    if start_targets:
        ax3.scatter(*zip(*start_targets), marker="+", color="0.6", s=40)
    if targets:
        ax3.scatter(*zip(*targets), marker="+", color="black", s=40)
    ax3.scatter([user[0]], [user[1]], [user[2]], marker="^", color="red", edgecolors="darkred", s=70)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.set_title("3-D view")
    # Top view: the xy-projection, obstacles as their footprints.
    ax2 = fig.add_subplot(1, 2, 2)
    flat = {u: (k, x, y) for u, (k, x, y, z) in trajs.items()}
    handles, labels = draw_trajectories(ax2, flat, user[:2], [(b[0], b[1], b[3], b[4]) for b in obstacles],
                                        [t[:2] for t in targets], args.every, "top view",
                                        start_targets=[t[:2] for t in start_targets],
                                        target_label="target (final frame)" if start_targets else "target")
    if args.title:
        fig.suptitle(args.title)
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 0.97))
    fig.savefig(args.png, dpi=150)


def trajectories(args):
    with open(args.csv, newline="") as f:
        header = f.readline().strip().split(",")
    if "z" in header:
        return trajectories_3d(args)
    user = parse_user(args.user)
    obstacles = parse_points(args.obstacles, "--obstacles", 4)
    start_targets = parse_points(args.targets, "--targets")
    targets = final_targets(args.csv, 2)
    if not targets:
        targets, start_targets = start_targets, []
    trajs = read_trajectories(args.csv)
    fig, ax = plt.subplots(figsize=(6.4, 6.8))
    handles, labels = draw_trajectories(ax, trajs, user, obstacles, targets, args.every, args.title,
                                        start_targets=start_targets,
                                        target_label="target (final frame)" if start_targets else "target")
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(args.png, dpi=150)


def fig6(args):
    if not args.panel or len(args.panel) != 4:
        raise InputError(f"expected --panel 4 times (ranging LOS, bearing LOS, ranging NLOS, bearing NLOS), "
                         f"got {len(args.panel or [])}")
    user = parse_user(args.user)
    targets = parse_points(args.targets, "--targets")
    panels = []
    for title, path, obs in args.panel:
        panels.append((title, read_trajectories(path), parse_points(obs, f"--panel {title!r} OBSTACLES", 4)))
    ext = [scene_extent(t, user, o, targets) for _, t, o in panels]
    extent = (min(e[0] for e in ext), max(e[1] for e in ext), min(e[2] for e in ext), max(e[3] for e in ext))
    fig, axes = plt.subplots(2, 2, figsize=(10, 10.4))
    entries = {}
    for ax, (title, trajs, obstacles) in zip(axes.flat, panels):
        h, lab = draw_trajectories(ax, trajs, user, obstacles, targets, args.every, title, extent)
        if len(lab) > len(entries):  # the panel with the most entries (obstacles) gives the order
            entries = dict(zip(lab, h))
    labels, handles = list(entries), list(entries.values())
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=9, frameon=False,
               handletextpad=0.4, columnspacing=1.2)
    fig.tight_layout(rect=(0, 0.035, 1, 1))
    fig.savefig(args.png, dpi=150)


# ---------------------------------------------------------------- RMSE vs time (Figs. 7, 8)

def fig7(args):
    cols = ("ranging_los", "bearing_los", "ranging_nlos", "bearing_nlos")
    rows = read_rows(args.csv, ("k",) + cols)
    k = column(rows, "k", args.csv)
    style = {
        "ranging_los": ("tab:red", "-", "Ranging-only, LOS"),
        "bearing_los": ("black", "-", "Bearing-only, LOS"),
        "ranging_nlos": ("tab:red", "--", "Ranging-only, NLOS"),
        "bearing_nlos": ("black", "--", "Bearing-only, NLOS"),
    }
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for col in cols:
        c, ls, lab = style[col]
        ax.plot(k, column(rows, col, args.csv), ls=ls, color=c, lw=1.4, label=lab)
    ax.axhline(2.0, color="0.5", ls=":", lw=1.0, label="2 m (paper: final error below 2 m)")
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel(RMSE_K_LABEL)
    if args.logy:
        ax.set_yscale("log")
    else:
        ax.set_ylim(bottom=0)
    ax.set_xlim(min(k), max(k))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("RMSE of the formation vs time")
    fig.tight_layout()
    fig.savefig(args.png, dpi=150)


SIGMA_COL = re.compile(r"^(los|nlos)_(.+)$")


def sigma_columns(rows, path):
    """{sigma text: {'los': col, 'nlos': col}} ordered by the numeric sigma value."""
    found = {}
    for col in rows[0].keys():
        if col is None or col.strip() == "k":
            continue
        m = SIGMA_COL.match(col.strip())
        if not m:
            raise InputError(f"{path}: unexpected column {col!r} (expected k, los_<sigma>, nlos_<sigma>)")
        try:
            value = float(m.group(2))
        except ValueError:
            raise InputError(f"{path}: column {col!r}: sigma {m.group(2)!r} is not a number") from None
        found.setdefault(m.group(2), (value, {}))[1][m.group(1)] = col
    if not found:
        raise InputError(f"{path}: no los_<sigma>/nlos_<sigma> columns")
    return {s: cols for s, (_, cols) in sorted(found.items(), key=lambda kv: kv[1][0])}


def draw_sigma_panel(ax, path, label_fmt, title, logy=False):
    rows = read_rows(path, ("k",))
    k = column(rows, "k", path)
    sigmas = sigma_columns(rows, path)
    colors = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(sigmas)))
    color_handles = []
    for c, (s, cols) in zip(colors, sigmas.items()):
        for env, ls in (("los", "-"), ("nlos", "--")):
            if env in cols:
                ax.plot(k, column(rows, cols[env], path), ls=ls, color=c, lw=1.3)
        color_handles.append(Line2D([], [], color=c, lw=2.0, label=label_fmt(s)))
    style_handles = [Line2D([], [], color="black", ls="-", lw=1.3, label="LOS"),
                     Line2D([], [], color="black", ls="--", lw=1.3, label="NLOS")]
    leg = ax.legend(handles=color_handles, loc="upper right", fontsize=8, ncol=2 if len(sigmas) > 4 else 1)
    ax.add_artist(leg)
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel(RMSE_K_LABEL)
    ax.set_xlim(min(k), max(k))
    if logy:
        ax.set_yscale("log")
    else:
        ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(title)
    return leg, style_handles


def place_style_legend(ax, color_legend, style_handles):
    """The small LOS/NLOS legend, just left of the sigma legend (call after the layout is final)."""
    fig = ax.figure
    box = color_legend.get_window_extent(fig.canvas.get_renderer()).transformed(ax.transAxes.inverted())
    ax.legend(handles=style_handles, loc="upper right", bbox_to_anchor=(box.x0 - 0.01, box.y1),
              borderaxespad=0, fontsize=8)


def fig8(args):
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 8.4))
    def ranging(s):
        return r"$\sigma_{\mathsf{sh}} = " + s + "$ dB"

    def bearing(s):
        return r"$\sigma_{0,\mathsf{b}} = " + s + r"^\circ$"

    styles = [(top, draw_sigma_panel(top, args.ranging_csv, ranging, "Ranging-only measurements", args.logy)),
              (bottom, draw_sigma_panel(bottom, args.bearing_csv, bearing, "Bearing-only measurements", args.logy))]
    fig.tight_layout()
    for ax, (leg, handles) in styles:
        place_style_legend(ax, leg, handles)
    fig.savefig(args.png, dpi=150)


# ---------------------------------------------------------------- command line

ESTIMATOR_STYLE = {"paper": ("tab:grey", "paper model (CRLB draw)"), "ml": ("tab:blue", "ML snapshot"),
                   "ekf": ("tab:red", "iterated EKF"), "smoother": ("tab:green", "fixed-lag smoother")}
CASE_TITLES = {"ranging_los": "Ranging-only, LOS", "bearing_los": "Bearing-only, LOS",
               "ranging_nlos": "Ranging-only, NLOS", "bearing_nlos": "Bearing-only, NLOS"}


def estimators(args):
    formation = read_rows(args.formation_csv, required=("k",))
    estimation = read_rows(args.estimation_csv, required=("k",))
    bound = read_rows(args.pcrlb_csv, required=("k",))
    k = column(formation, "k", args.formation_csv, int)
    kb = column(bound, "k", args.pcrlb_csv, int)
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5), sharex=True)
    for ax, case in zip(axes.flat, CASE_TITLES):
        for est, (color, label) in ESTIMATOR_STYLE.items():
            col = f"{est}_{case}"
            ax.plot(k, column(formation, col, args.formation_csv), color=color, lw=1.6, label=f"{label}: formation")
            ax.plot(k, column(estimation, col, args.estimation_csv), color=color, lw=1.0, ls="--",
                    label=f"{label}: estimation")
        for est, ls in (("ekf", ":"), ("smoother", "-.")):
            ax.plot(kb, column(bound, f"pcrlb_{est}_{case}", args.pcrlb_csv), color="black", lw=1.0, ls=ls,
                    label=f"{ESTIMATOR_STYLE[est][1]}: posterior CRLB")
        ax.set_yscale("log")
        ax.set_title(CASE_TITLES[case])
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylabel("RMSE [m]")
    for ax in axes[1]:
        ax.set_xlabel("Discrete time instant, $k$")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(args.png, dpi=150)


class Parser(argparse.ArgumentParser):
    """argparse that takes '-26,4,-20,12' or '-3.5,2' as a value, not as an unknown option."""

    def _parse_optional(self, arg_string):
        if re.match(r"^-\.?\d", arg_string):
            return None
        return super()._parse_optional(arg_string)


def localize(args):
    """Estimates of `skein localize` / `skein track` (relative frame): each UAV's track, and its
    1-σ ellipses at every `--every`-th epoch and the last one."""
    cols = ("k", "uav", "x_m", "y_m", "sigma_major_m", "sigma_minor_m", "ellipse_angle_rad")
    rows = read_rows(args.csv, cols)
    ks = column(rows, "k", args.csv, int)
    uavs = column(rows, "uav", args.csv, int)
    xs = column(rows, "x_m", args.csv)
    ys = column(rows, "y_m", args.csv)
    major = column(rows, "sigma_major_m", args.csv)
    minor = column(rows, "sigma_minor_m", args.csv)
    angle = column(rows, "ellipse_angle_rad", args.csv)
    epochs = sorted(set(ks))
    shown = {epochs[-1]} | ({k for n, k in enumerate(epochs) if n % args.every == 0} if args.every > 0 else set())
    fig, ax = plt.subplots(figsize=(6.6, 6.4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for u in sorted(set(uavs)):
        idx = [n for n, v in enumerate(uavs) if v == u]
        color = colors[(u - 1) % len(colors)]
        ax.plot([xs[n] for n in idx], [ys[n] for n in idx], "-", color=color, lw=0.8, alpha=0.6)
        last = idx[-1]
        ax.plot(xs[last], ys[last], "o", mfc="none", mec=color, ms=5)
        ax.annotate(str(u), (xs[last], ys[last]), textcoords="offset points", xytext=(5, 5), fontsize=8)
        for n in idx:
            if ks[n] in shown and major[n] > 0:
                ax.add_patch(Ellipse((xs[n], ys[n]), 2 * major[n], 2 * minor[n], angle=np.degrees(angle[n]),
                                     fill=False, color=color, lw=1.0))
    ax.plot([0], [0], "x", color="k", ms=9, mew=2, label="user (origin)")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.1)
    ax.set_xlabel("x [m] (relative frame: +x toward UAV 1)")
    ax.set_ylabel("y [m]")
    ax.set_title(args.title or f"Estimates and 1-σ ellipses, epochs {epochs[0]}–{epochs[-1]}")
    ax.grid(True, alpha=0.3)
    handles = [Line2D([], [], color="grey", lw=0.8, label="estimated track"),
               Line2D([], [], marker="o", ls="", mfc="none", mec="grey", label="last estimate"),
               Patch(fill=False, edgecolor="grey", label="1-σ ellipse" + (f" (every {args.every} epochs)" if args.every else "")),
               Line2D([], [], marker="x", ls="", color="k", mew=2, label="user (origin)")]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(args.png, dpi=150)


def as_number(text):
    try:
        return float(text)
    except ValueError:
        return None


def sweep(args):
    """Summary of `skein sweep` against one swept key: final formation and estimation RMSE,
    one line per combination of the other swept keys (rows where the key is not swept: left out)."""
    rows = read_rows(args.csv, required=("configuration", args.key, "final_rmse_m", "final_estimation_rmse_m"))
    header = list(rows[0].keys())
    keys = header[1:header.index("scenario_name")]
    others = [k for k in keys if k != args.key]
    groups = {}
    for r in rows:
        if r[args.key] == "":
            continue
        label = ", ".join(f"{k}={r[k]}" for k in others if r[k] != "")
        groups.setdefault(label, []).append(r)
    if not groups:
        raise InputError(f"{args.csv}: no row sweeps {args.key}")
    values = [r[args.key] for g in groups.values() for r in g]
    numeric = all(as_number(v) is not None for v in values)
    categories = list(dict.fromkeys(values))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for label, g in groups.items():
        x = [as_number(r[args.key]) if numeric else categories.index(r[args.key]) for r in g]
        for ax, col in zip(axes, ("final_rmse_m", "final_estimation_rmse_m")):
            ax.plot(x, column(g, col, args.csv), marker="o", label=label or None)
    for ax, what in zip(axes, ("formation RMSE at k = K [m]", "estimation RMSE at k = K [m]")):
        ax.set_xlabel(args.key)
        ax.set_ylabel(what)
        ax.grid(True, alpha=0.3)
        if not numeric:
            ax.set_xticks(range(len(categories)), categories, rotation=20, fontsize=8)
    if any(groups.keys()):
        axes[0].legend(fontsize=7)
    if args.title:
        fig.suptitle(args.title)
    fig.tight_layout()
    fig.savefig(args.png, dpi=150)
# ---------------------------------------------------------------- the flight as a film

def cell(row, col):
    """A number of a flight.csv cell; None for an empty one (nothing to say)."""
    v = (row.get(col) or "").strip()
    return float(v) if v else None


def read_flight(path):
    """The frames of flight.csv in order: one dict per k (see docs/cli.md for the columns)."""
    cols = ("k", "t_s", "uav", "x", "y", "x_est", "y_est", "sigma_major_m", "sigma_minor_m", "ellipse_angle_rad",
            "x_target", "y_target", "formation_rmse_m")
    rows = read_rows(path, cols)
    frames = {}
    for i, r in enumerate(rows):
        try:
            k, uav = int(r["k"]), int(r["uav"])
            f = frames.setdefault(k, {"k": k, "t": float(r["t_s"]), "rmse": cell(r, "formation_rmse_m"), "uavs": []})
            if uav == 0:
                f["user"] = (float(r["x_est"]), float(r["y_est"]))
                continue
            truth = (cell(r, "x"), cell(r, "y"))
            f["uavs"].append({
                "truth": truth if None not in truth else None,
                "est": (float(r["x_est"]), float(r["y_est"])),
                "ellipse": None if cell(r, "sigma_major_m") is None else
                (float(r["sigma_major_m"]), float(r["sigma_minor_m"]), float(r["ellipse_angle_rad"])),
                "target": (float(r["x_target"]), float(r["y_target"])),
            })
        except (TypeError, ValueError):
            raise InputError(f"{path}: line {i + 2}: expected numbers in k, t_s, uav, the estimate and the target, "
                             f"got {dict(r)!r}") from None
    out = [frames[k] for k in sorted(frames)]
    for f in out:
        if "user" not in f:
            raise InputError(f"{path}: k = {f['k']}: no row of the user (uav = 0)")
    return out


def flight_extent(frames, obstacles):
    """(xmin, xmax, ymin, ymax) of every position, target and obstacle of the film, with a margin."""
    pts = [f["user"] for f in frames] + [u[key] for f in frames for u in f["uavs"]
                                         for key in ("est", "target", "truth") if u[key] is not None]
    xs = [p[0] for p in pts] + [v for o in obstacles for v in (o[0], o[2])]
    ys = [p[1] for p in pts] + [v for o in obstacles for v in (o[1], o[3])]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    pad = 0.06 * max(x1 - x0, y1 - y0, 1.0)
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def still_background(fig, ax, moving, still):
    """Renders what does not move (axes, ticks, grid, title, legend, obstacles) once into an image
    behind the axes and hides it, so that each frame renders only the `moving` artists."""
    for a in moving:
        a.set_visible(False)
    fig.canvas.draw()
    background = np.asarray(fig.canvas.buffer_rgba()).copy()
    for a in moving:
        a.set_visible(True)
    for a in still:
        a.set_visible(False)
    ax.axis("off")
    ax.patch.set_visible(False)
    ax.set_zorder(1)  # above the background image
    from matplotlib.image import FigureImage

    bottom_up = np.ascontiguousarray(background[::-1])  # the renderer's rows run upward

    class Still(FigureImage):
        """The background as rendered: drawn pixel for pixel, not resampled."""

        def make_image(self, renderer, magnification=1.0, unsampled=False):
            return bottom_up, 0, 0, None

    still_image = Still(fig, zorder=0)
    still_image.set_data(background)
    fig.add_artist(still_image)


def flight(args):
    """The flight as a film: one frame per k of flight.csv, written by matplotlib's Pillow writer
    (GIF) and, with --mp4, its ffmpeg writer, from the same frames."""
    from contextlib import ExitStack

    from matplotlib.animation import FFMpegWriter, PillowWriter

    with open(args.csv, newline="") as f:
        three = "z_est" in f.readline().strip().split(",")
    frames = read_flight(args.csv)
    boxes = parse_points(args.obstacles, "--obstacles", 6 if three else 4)
    obstacles = [(b[0], b[1], b[3], b[4]) for b in boxes] if three else boxes
    n = len(frames[0]["uavs"])
    has_truth = frames[0]["uavs"][0]["truth"] is not None
    has_cov = any(u["ellipse"] is not None for f in frames for u in f["uavs"])
    x0, x1, y0, y1 = flight_extent(frames, obstacles)
    # The frame follows the scene's shape: 6.4 in wide, the plot's height from its aspect,
    # an even number of pixels each way (the mp4's yuv420p needs it).
    width = 6.4
    height = width * min(max((y1 - y0) / (x1 - x0), 0.35), 1.25) + 1.5
    height = 2 * round(height * args.dpi / 2) / args.dpi
    fig, ax = plt.subplots(figsize=(width, height), dpi=args.dpi)
    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20")
    colors = [cmap(i % cmap.N) for i in range(n)]
    for ox0, oy0, ox1, oy1 in obstacles:
        ax.add_patch(Rectangle((min(ox0, ox1), min(oy0, oy1)), abs(ox1 - ox0), abs(oy1 - oy0), facecolor="0.6",
                               edgecolor="0.35", lw=0.8, zorder=1))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    title = fig.suptitle((args.title + ": " if args.title else "") + ("top view (x, y)" if three else "world frame"),
                         fontsize=9)
    user_path, = ax.plot([], [], "-", color="red", lw=0.8, alpha=0.5, zorder=2)
    user, = ax.plot([], [], "^", mfc="red", mec="darkred", ms=9, zorder=7)
    targets, = ax.plot([], [], "+", color="black", ms=8, mew=1.2, zorder=5)
    trails = [ax.plot([], [], "-", color=c, lw=0.7, alpha=0.45, zorder=2)[0] for c in colors]
    tracked = "truth" if has_truth else "est"  # the tracks drawn: true, else (a log) estimated
    truth = ax.scatter(np.zeros(n), np.zeros(n), s=30, c=colors, edgecolors="black", linewidths=0.5,
                       zorder=6) if has_truth else None
    est = ax.scatter(np.zeros(n), np.zeros(n), s=36, c=colors, marker="x", linewidths=1.4, zorder=6)
    ellipses = []
    if has_cov:
        for c in colors:
            e = Ellipse((0, 0), 0, 0, fill=False, color=c, lw=1.0, zorder=4)
            ax.add_patch(e)
            ellipses.append(e)
    clock = ax.text(0.0, 1.015, "k = 0  t = 0.0 s  formation RMSE = 0.00 m", transform=ax.transAxes, va="bottom",
                    ha="left", fontsize=9, family="monospace", zorder=8)
    entries = [("user", Line2D([], [], ls="none", marker="^", mfc="red", mec="darkred", ms=8))]
    if has_truth:
        entries.append(("UAV, true position", Line2D([], [], ls="none", marker="o", mfc="0.6", mec="black", ms=6)))
    entries.append(("estimate", Line2D([], [], ls="none", marker="x", color="0.3", mew=1.4, ms=6)))
    entries.append(("true track so far" if has_truth else "estimated track so far",
                    Line2D([], [], ls="-", color="0.3", lw=0.7, alpha=0.6)))
    entries.append(("1-σ ellipse (estimator's covariance)" if has_cov else "no ellipse: the estimator keeps no covariance",
                    Patch(fill=False, edgecolor="0.3") if has_cov else Line2D([], [], ls="none")))
    entries.append(("target (current frame)", Line2D([], [], ls="none", marker="+", color="black", ms=8)))
    if obstacles:
        entries.append(("obstacle", Patch(facecolor="0.6", edgecolor="0.35")))
    legend = fig.legend([e[1] for e in entries], [e[0] for e in entries], loc="lower center", ncol=3, fontsize=8,
                        frameon=False)
    fig.tight_layout(rect=(0, 0.9 / height, 1, 1))
    moving = [user_path, user, targets, est, clock, *trails, *ellipses] + ([truth] if truth is not None else [])
    still_background(fig, ax, moving, [legend, title, *ax.patches[:len(obstacles)]])

    def draw(i):
        f = frames[i]
        past = frames[:i + 1]
        user_path.set_data([g["user"][0] for g in past], [g["user"][1] for g in past])
        user.set_data([f["user"][0]], [f["user"][1]])
        targets.set_data([u["target"][0] for u in f["uavs"]], [u["target"][1] for u in f["uavs"]])
        if has_truth:
            truth.set_offsets([u["truth"] for u in f["uavs"]])
        for j, line in enumerate(trails):
            line.set_data([g["uavs"][j][tracked][0] for g in past], [g["uavs"][j][tracked][1] for g in past])
        est.set_offsets([u["est"] for u in f["uavs"]])
        for e, u in zip(ellipses, f["uavs"]):
            major, minor, angle = u["ellipse"] or (0.0, 0.0, 0.0)
            e.set_center(u["est"])
            e.width, e.height, e.angle = 2 * major, 2 * minor, np.degrees(angle)
        text = f"k = {f['k']}  t = {f['t']:.1f} s"
        if f["rmse"] is not None:
            text += f"  formation RMSE = {f['rmse']:.2f} m"
        clock.set_text(text)

    writers = [(PillowWriter(fps=args.fps), args.gif)]
    if args.mp4:
        writers.append((FFMpegWriter(fps=args.fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"]), args.mp4))
    with ExitStack() as stack:
        for w, path in writers:
            stack.enter_context(w.saving(fig, path, dpi=args.dpi))
        for i in range(len(frames)):
            draw(i)
            for w, _ in writers:
                w.grab_frame()
    plt.close(fig)


def main(argv):
    p = Parser(prog="skein_plot.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="figure", required=True, metavar="FIGURE")

    s = sub.add_parser("fig4", help="error ellipses (Fig. 4)")
    s.add_argument("csv")
    s.add_argument("png")
    s.add_argument("--known", default="", help="known nodes as 'x,y;x,y' (fig4)")
    s.set_defaults(func=fig4)

    s = sub.add_parser("fig5", help="RMSE vs number of UAVs (Fig. 5)")
    s.add_argument("csv")
    s.add_argument("png")
    s.set_defaults(func=fig5)

    s = sub.add_parser("trajectories", help="one navigation scene (a panel of Fig. 6)")
    s.add_argument("csv", help="k,uav,x,y,x_est,y_est[,x_target,y_target] (3-D: k,uav,x,y,z,x_est,y_est,z_est"
                               "[,x_target,y_target,z_target]: a 3-D and a top view)")
    s.add_argument("png")
    s.add_argument("--user", required=True, help="user position 'X,Y' (3-D: 'X,Y,Z')")
    s.add_argument("--obstacles", default="", help="rectangles 'x0,y0,x1,y1;...' (3-D: boxes 'x0,y0,z0,x1,y1,z1;...') or '-'")
    s.add_argument("--targets", default="", help="desired positions 'x,y;x,y;...' (3-D: 'x,y,z;...') in the start "
                                                 "frame; drawn faint beside the CSV's final-frame targets when it has them")
    s.add_argument("--title", default=None)
    s.add_argument("--every", type=int, default=100, help="intermediate markers every N steps (0: none)")
    s.set_defaults(func=trajectories)

    s = sub.add_parser("fig6", help="2x2 navigation scenes (Fig. 6)")
    s.add_argument("png")
    s.add_argument("--user", required=True, help="user position 'X,Y'")
    s.add_argument("--panel", nargs=3, action="append", metavar=("TITLE", "CSV", "OBSTACLES"),
                   help="4 times: ranging LOS, bearing LOS, ranging NLOS, bearing NLOS; OBSTACLES "
                        "'x0,y0,x1,y1;...' or '-'")
    s.add_argument("--targets", default="", help="desired positions 'x,y;x,y;...'")
    s.add_argument("--every", type=int, default=100, help="intermediate markers every N steps (0: none)")
    s.set_defaults(func=fig6)

    s = sub.add_parser("fig7", help="RMSE vs time (Fig. 7)")
    s.add_argument("csv", help="k,ranging_los,bearing_los,ranging_nlos,bearing_nlos")
    s.add_argument("png")
    s.add_argument("--logy", action="store_true", help="logarithmic RMSE axis")
    s.set_defaults(func=fig7)

    s = sub.add_parser("fig8", help="RMSE vs time for several sensor accuracies (Fig. 8)")
    s.add_argument("ranging_csv", help="k,los_<sigma_sh dB>,nlos_<sigma_sh dB>,...")
    s.add_argument("bearing_csv", help="k,los_<sigma0_b deg>,nlos_<sigma0_b deg>,...")
    s.add_argument("png")
    s.add_argument("--logy", action="store_true", help="logarithmic RMSE axes")
    s.set_defaults(func=fig8)

    s = sub.add_parser("estimators", help="formation and estimation RMSE of the three estimators (beyond the paper)")
    s.add_argument("formation_csv", help="k,<paper|ml|ekf>_<case>,...")
    s.add_argument("estimation_csv", help="same columns, estimation RMSE")
    s.add_argument("pcrlb_csv", help="k,pcrlb_ekf_<case>,pcrlb_smoother_<case>,...")
    s.add_argument("png")
    s.set_defaults(func=estimators)

    s = sub.add_parser("localize", help="estimates of skein localize / track with their 1-sigma ellipses")
    s.add_argument("csv", help="estimates.csv: k,uav,x_m,y_m,...,sigma_major_m,sigma_minor_m,ellipse_angle_rad")
    s.add_argument("png")
    s.add_argument("--title", default=None)
    s.add_argument("--every", type=int, default=100, help="ellipses every N epochs besides the last (0: last only)")
    s.set_defaults(func=localize)

    s = sub.add_parser("sweep", help="final RMSE of a sweep against one swept key")
    s.add_argument("csv", help="summary.csv of skein sweep")
    s.add_argument("key", help="the swept key (a column of the CSV)")
    s.add_argument("png")
    s.add_argument("--title", default=None)
    s.set_defaults(func=sweep)
    s = sub.add_parser("flight", help="the flight as a film (skein simulate/track --animate)")
    s.add_argument("csv", help="flight.csv: one row per frame k and node (uav 0 the user), world frame")
    s.add_argument("gif")
    s.add_argument("--mp4", default=None, help="also this mp4 (needs ffmpeg)")
    s.add_argument("--obstacles", default="", help="rectangles 'x0,y0,x1,y1;...' (3-D: boxes 'x0,y0,z0,x1,y1,z1;...') or '-'")
    s.add_argument("--title", default=None)
    s.add_argument("--fps", type=int, default=15, help="frames per second")
    s.add_argument("--dpi", type=int, default=80, help="pixels per inch of the frames, 6.4 in wide")
    s.set_defaults(func=flight)

    args = p.parse_args(argv)
    try:
        args.func(args)
    except InputError as e:
        print(f"skein_plot.py {args.figure}: error: {e}", file=sys.stderr)
        return 1
    except (KeyError, ValueError) as e:
        print(f"skein_plot.py {args.figure}: error: bad input ({type(e).__name__}: {e})", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"skein_plot.py {args.figure}: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
