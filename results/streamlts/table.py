#!/usr/bin/env python3
"""Table 2 / Table 3 of results/streamlts/README.md from the runs' metrics files.

Usage: results/streamlts/table.py RUN_DIR... (each a `tacood train` output folder of a
StreamLTS config: metrics_latency{0,100,200}.json), plus optional --single-frame METRICS.json
(the single-frame detector scored on the same held-out frames). Prints Markdown."""
import json
import os
import sys


def load(path):
    with open(path) as f:
        return json.load(f)


def fmt(v):
    return "n/a" if v is None else f"{v:.1f}"


def main(argv):
    runs, single = [], None
    it = iter(argv)
    for a in it:
        if a == "--single-frame":
            single = next(it)
        else:
            runs.append(a)
    print("| model | latency ms | AP@0.3 | AP@0.5 | AP@0.7 | AP@0.7 static | AP@0.7 slow | AP@0.7 fast | predictions |")
    print("|---|---|---|---|---|---|---|---|---|")
    if single:
        m = load(single)
        print(f"| single-frame (ego only) | - | {fmt(m['AP@0.3'])} | {fmt(m['AP@0.5'])} | {fmt(m['AP@0.7'])} "
              f"| {fmt(m['AP@0.7/static'])} | {fmt(m['AP@0.7/slow'])} | {fmt(m['AP@0.7/fast'])} | {m['num_pred']} |")
    for r in runs:
        name = os.path.basename(os.path.normpath(r))
        for ms in ("0", "100", "200", "ego_only"):
            p = os.path.join(r, f"metrics_latency{ms}.json" if ms != "ego_only" else "metrics_ego_only.json")
            if not os.path.exists(p):
                continue
            m = load(p)
            label = f"{name} (ego only)" if ms == "ego_only" else name
            lat = "0" if ms == "ego_only" else ms
            print(f"| {label} | {lat} | {fmt(m['AP@0.3'])} | {fmt(m['AP@0.5'])} | {fmt(m['AP@0.7'])} "
                  f"| {fmt(m['AP@0.7/static'])} | {fmt(m['AP@0.7/slow'])} | {fmt(m['AP@0.7/fast'])} | {m['num_pred']} |")


if __name__ == "__main__":
    main(sys.argv[1:])
