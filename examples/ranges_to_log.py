#!/usr/bin/env python3
"""Converts a generic per-pair range CSV (one two-way ranging reading per line: a time, the two
nodes, the range and optionally the radio's own σ) into a skein measurement log (docs/logs.md)
for `skein track` and `skein localize`.

By default the output is an asynchronous log (version 3): each reading at its own time, in
time order, both directions of a two-way exchange two readings; `skein track` follows it
reading by reading, `skein localize --window` bins it.

With --window the readings are binned into a log of epochs (version 2) instead: epochs of
--window seconds from the first reading's time (epoch k holds the readings with t − t₀ in
[k·w, (k+1)·w) and is stamped t₀ + k·w); the readings of one unordered pair in one epoch (both
directions of a two-way exchange, or repeated exchanges) are combined into one: their
inverse-variance weighted mean with σ = (Σ σᵢ⁻²)^(−1/2) when every one gives a σ, else their
mean without a σ (the scenario's law then applies) — the merge `skein localize --window`
applies to an asynchronous log. Nodes are the log's ids (0 the user, 1..N the UAVs): integers
in the input, or names mapped with --nodes.

Usage:
  ranges_to_log.py INPUT.csv OUTPUT.csv [--window 0.1] [--nodes tag0=0,tag1=1,...]
                   [--time t --a a --b b --range range --sigma sigma]

The input has a header line; its column names are given by --time, --a, --b, --range and
--sigma (the defaults above; --sigma's column may be absent). An unreadable line stops the
conversion with the file, the line and what was expected; OUTPUT is written whole or not at all.
Python's standard library only.
"""
import argparse
import collections
import csv
import math
import os
import sys
import tempfile


class ConversionError(Exception):
    pass


def parse_nodes(text):
    """'tag0=0,tag1=1' → {'tag0': 0, 'tag1': 1}."""
    nodes = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, sep, value = item.partition("=")
        if not sep or not value.strip().isdigit():
            raise ConversionError(f"--nodes: expected NAME=ID with ID an integer ≥ 0, got {item!r}")
        nodes[name.strip()] = int(value)
    return nodes


def node_id(cell, nodes, where):
    cell = cell.strip()
    if nodes is not None:
        if cell not in nodes:
            raise ConversionError(f"{where}: node {cell!r} is not in --nodes")
        return nodes[cell]
    if not cell.isdigit():
        raise ConversionError(f"{where}: expected a node id (an integer ≥ 0, or a name with --nodes), got {cell!r}")
    return int(cell)


def number(cell, where, positive=False):
    try:
        x = float(cell)
    except ValueError:
        raise ConversionError(f"{where}: expected a number, got {cell.strip()!r}") from None
    if not math.isfinite(x) or (positive and x <= 0.0):
        raise ConversionError(f"{where}: expected a {'positive' if positive else 'finite'} number, got {cell.strip()!r}")
    return x


def read_readings(path, columns, nodes):
    """The input's readings as (t, a, b, range, sigma or None), in the file's order."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = [h.strip() for h in next(reader, [])]
        missing = [columns[c] for c in ("time", "a", "b", "range") if columns[c] not in header]
        if missing:
            raise ConversionError(f"{path}:1: header {header}: no column {', '.join(map(repr, missing))}")
        at = {c: header.index(columns[c]) for c in columns if columns[c] in header}
        readings = []
        for line, row in enumerate(reader, start=2):
            if not row or all(not cell.strip() for cell in row):
                continue
            if len(row) != len(header):
                raise ConversionError(f"{path}:{line}: expected {len(header)} fields as the header, got {len(row)}")
            where = lambda c: f"{path}:{line}: column {columns[c]!r}"  # noqa: E731
            a, b = node_id(row[at["a"]], nodes, where("a")), node_id(row[at["b"]], nodes, where("b"))
            if a == b:
                raise ConversionError(f"{path}:{line}: a range between node {a} and itself")
            sigma_cell = row[at["sigma"]].strip() if "sigma" in at else ""
            sigma = number(sigma_cell, where("sigma"), positive=True) if sigma_cell else None
            readings.append((number(row[at["time"]], where("time")), a, b, number(row[at["range"]], where("range")), sigma))
    if not readings:
        raise ConversionError(f"{path}: no readings")
    return readings


def combine(group):
    """One pair's readings in one epoch → (range, σ or None)."""
    if all(s is not None for _, s in group):
        weights = [1.0 / (s * s) for _, s in group]
        total = sum(weights)
        return sum(w * r for w, (r, _) in zip(weights, group)) / total, 1.0 / math.sqrt(total)
    return sum(r for r, _ in group) / len(group), None


def epochs(readings, window):
    """{k: {(i, j): [(range, σ), …]}} with i > j, pairs in the order of their first reading."""
    t0 = min(t for t, *_ in readings)
    out = collections.defaultdict(dict)
    for t, a, b, r, s in sorted(readings, key=lambda x: x[0]):
        k = int((t - t0) // window)
        out[k].setdefault((max(a, b), min(a, b)), []).append((r, s))
    return t0, out


def binned_lines(source, readings, window):
    """A log of epochs (version 2): the readings binned into windows, each pair's combined."""
    t0, binned = epochs(readings, window)
    lines = ["# skein measurements 2",
             f"# converted from {os.path.basename(source)} by ranges_to_log.py: {len(readings)} readings into "
             f"{len(binned)} epochs of {window:g} s",
             "k,t_s,i,j,kind,value,los,sigma"]
    for k in sorted(binned):
        t_s = repr(t0 + k * window)
        for (i, j), group in binned[k].items():
            r, s = combine(group)
            lines.append(f"{k},{t_s},{i},{j},range_m,{r!r},,{'' if s is None else repr(s)}")
    return lines, f"{len(binned)} epochs of {window:g} s"


def asynchronous_lines(source, readings):
    """An asynchronous log (version 3): every reading at its own time, in time order."""
    lines = ["# skein measurements 3",
             f"# converted from {os.path.basename(source)} by ranges_to_log.py: {len(readings)} readings",
             "t_s,i,j,kind,value,los,sigma"]
    for t, a, b, r, s in sorted(readings, key=lambda x: x[0]):
        lines.append(f"{t!r},{a},{b},range_m,{r!r},,{'' if s is None else repr(s)}")
    return lines, "an asynchronous log"


def write_log(path, lines):
    directory = os.path.dirname(os.path.abspath(path))
    with tempfile.NamedTemporaryFile("w", dir=directory, delete=False, suffix=".part") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(f.name, path)  # whole or not at all


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("input")
    p.add_argument("output")
    p.add_argument("--window", type=float, help="bin into epochs of this length [s] (default: an asynchronous log)")
    p.add_argument("--nodes", help="node names to ids, NAME=ID,…")
    for c, default in (("time", "t"), ("a", "a"), ("b", "b"), ("range", "range"), ("sigma", "sigma")):
        p.add_argument(f"--{c}", default=default, help=f"the {c} column's name (default {default!r})")
    args = p.parse_args(argv)
    try:
        if args.window is not None and not (math.isfinite(args.window) and args.window > 0.0):
            raise ConversionError(f"--window: expected a positive number of seconds, got {args.window}")
        columns = {c: getattr(args, c) for c in ("time", "a", "b", "range", "sigma")}
        readings = read_readings(args.input, columns, parse_nodes(args.nodes) if args.nodes else None)
        if args.window is None:
            lines, what = asynchronous_lines(args.input, readings)
        else:
            lines, what = binned_lines(args.input, readings, args.window)
        write_log(args.output, lines)
    except (ConversionError, OSError) as e:
        print(f"ranges_to_log.py: {e}", file=sys.stderr)
        return 2
    print(f"ranges_to_log.py: {len(readings)} readings into {what} → {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
