#!/usr/bin/env python3
"""Compares the report.json files of two `dom suite --out` directories, timing fields aside.

    scripts/report-diff.py BEFORE_DIR AFTER_DIR

Prints every run whose report differs in anything but wall-clock fields (`wall_s` and the
`*_ms` planning times) and exits 1 if any does; 0 when every run is identical. Lockstep runs
are deterministic, so a refactor that keeps behaviour must leave them identical.
"""
import json
import pathlib
import sys

TIMING = {"wall_s"}


def strip(o):
    if isinstance(o, dict):
        return {k: strip(v) for k, v in o.items() if k not in TIMING and not k.endswith("_ms")}
    if isinstance(o, list):
        return [strip(v) for v in o]
    return o


def main(before, after):
    b, a = pathlib.Path(before), pathlib.Path(after)
    runs = sorted(p.parent.name for p in b.glob("*/report.json"))
    missing = [r for r in runs if not (a / r / "report.json").exists()]
    differ = []
    for r in runs:
        if r in missing:
            continue
        x = strip(json.loads((b / r / "report.json").read_text()))
        y = strip(json.loads((a / r / "report.json").read_text()))
        if x != y:
            keys = [k for k in x if x.get(k) != y.get(k)]
            differ.append((r, keys))
    for r, keys in differ:
        print(f"differs: {r}: {', '.join(keys)}")
    for r in missing:
        print(f"missing: {r}")
    print(f"{len(runs)} runs, {len(differ)} differ, {len(missing)} missing")
    return 1 if differ or missing or not runs else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
