#!/usr/bin/env python3
"""Figures of `skein reproduce` (matplotlib). Reads the CSVs that skein wrote; computes nothing.

usage: skein_plot.py fig4 ELLIPSES.csv OUT.png --known "x0,y0;x1,y1"
       skein_plot.py fig5 RMSE_VS_N.csv OUT.png
"""
import argparse
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

LABELS = {
    "ranging_xi0": r"Ranging-only, $\xi=0$",
    "ranging_xi1": r"Ranging-only, $\xi=1$",
    "bearing": "Bearing-only",
}
COLORS = {"ranging_xi0": "tab:red", "ranging_xi1": "black", "bearing": "tab:blue"}


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def fig4(args):
    rows = read_rows(args.csv)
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
    rows = read_rows(args.csv)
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


def main(argv):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("figure", choices=["fig4", "fig5"])
    p.add_argument("csv")
    p.add_argument("png")
    p.add_argument("--known", default="", help="known nodes as 'x,y;x,y' (fig4)")
    args = p.parse_args(argv)
    {"fig4": fig4, "fig5": fig5}[args.figure](args)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
