#!/usr/bin/env python3
"""The folder dependency edges that skein's #include lines really have.

Each file of include/skein/F/, src/F/, apps/skein/ and python/src/ belongs to folder F
(apps/skein, python); an `#include "skein/G/…"` or, from src/, `#include "G/…"` of another
folder G is an edge F → G. Prints the edges, one folder a line, the architecture page's
format:

    sim → bounds, control, core, estimation, io, sensing

With --check PAGE, compares them with the ```text block under the page's "## Dependencies"
heading and exits 1 naming each folder whose edges differ (docs/architecture.md must list
every edge the includes have, and none that they lack).

Usage: scripts/include_graph.py [--check docs/architecture.md]
"""
import argparse
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
FOLDERS = ["apps/skein", "python", "sim", "io", "estimation", "bounds", "control", "sensing", "core", "linalg"]
SOURCES = ["include/skein/*/*.h", "src/*/*.h", "src/*/*.cpp", "apps/skein/*.h", "apps/skein/*.cpp",
           "python/src/*.h", "python/src/*.cpp"]


def folder_of(path: pathlib.Path) -> str:
    parts = path.relative_to(ROOT).parts
    if parts[0] == "include":
        return parts[2]
    if parts[0] == "src":
        return parts[1]
    return "apps/skein" if parts[0] == "apps" else "python"


def edges() -> dict:
    out = {f: set() for f in FOLDERS}
    for pattern in SOURCES:
        for path in ROOT.glob(pattern):
            source = folder_of(path)
            for include in re.findall(r'^#include "([^"]+)"', path.read_text(encoding="utf-8"), re.M):
                parts = include.split("/")
                if len(parts) == 3 and parts[0] == "skein":
                    target = parts[1]
                elif len(parts) == 2 and parts[0] in FOLDERS:
                    target = parts[0]
                else:
                    continue
                if target != source:
                    out[source].add(target)
    return out


def page_edges(page: pathlib.Path) -> dict:
    text = page.read_text(encoding="utf-8")
    section = text.split("## Dependencies", 1)
    block = re.search(r"```text\n(.*?)```", section[1], re.S) if len(section) == 2 else None
    if not block:
        sys.exit(f"{page}: no ```text block under '## Dependencies'")
    out = {}
    for number, line in enumerate(block.group(1).splitlines(), 1):
        if not line.strip():
            continue
        m = re.fullmatch(r"\s*(\S+)\s+→\s*(.*?)\s*", line)
        if not m:
            sys.exit(f"{page}: dependency line {number} is not 'folder → a, b, …': {line!r}")
        targets = m.group(2)
        out[m.group(1)] = set() if targets.startswith("(") else {t.strip() for t in targets.split(",")}
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", type=pathlib.Path, metavar="PAGE")
    args = parser.parse_args()
    real = edges()
    if not args.check:
        for f in FOLDERS:
            print(f"{f} → {', '.join(sorted(real[f])) or '(nothing of skein)'}")
        return 0
    listed = page_edges(args.check)
    wrong = 0
    for f in sorted(set(real) | set(listed)):
        have, says = real.get(f, set()), listed.get(f)
        if says is None:
            print(f"{args.check}: folder {f} is missing (its includes: {', '.join(sorted(have)) or 'none'})")
            wrong += 1
        elif have != says:
            print(f"{args.check}: {f} lists {', '.join(sorted(says)) or 'nothing'}; its includes have "
                  f"{', '.join(sorted(have)) or 'nothing'}")
            wrong += 1
    return 1 if wrong else 0


if __name__ == "__main__":
    sys.exit(main())
