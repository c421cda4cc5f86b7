#!/usr/bin/env python3
"""Where a detector's AP is lost: each detection near a vehicle has one error component of its
box replaced by the truth's (centre along the heading, across it, size, yaw, ...), and the
result is scored again by `tacood eval` (the same protocol: vehicles, time-aligned boxes, score
filter, NMS, rotated BEV IoU). A component whose removal raises AP@0.7 most is what limits it.

Usage: error_budget.py --data SCENARIO_FOLDER --detections detections.jsonl [--range R]
       [--tacood BIN] [--out table.md]
A detection is paired with the nearest vehicle (its aligned box, ego frame at t_aligned) whose
centre lies within 2 m; unpaired detections are left as they are.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

VEHICLES = {"car", "truck", "bus", "motorcycle"}
VARIANTS = [
    ("as detected", set()),
    ("exact size", {"size"}),
    ("exact yaw", {"yaw"}),
    ("exact size and yaw", {"size", "yaw"}),
    ("no longitudinal error", {"lon"}),
    ("no lateral error", {"lat"}),
    ("exact centre", {"lon", "lat"}),
    ("exact box (score only)", {"lon", "lat", "size", "yaw"}),
]


def fix(box, truth, parts):
    b = list(box)
    if "size" in parts:
        b[3], b[4], b[5] = truth[3], truth[4], truth[5]
    if "yaw" in parts:
        b[6] = truth[6]
    if parts & {"lon", "lat"}:
        c, s = math.cos(truth[6]), math.sin(truth[6])
        dx, dy = b[0] - truth[0], b[1] - truth[1]
        lon, lat = dx * c + dy * s, -dx * s + dy * c
        lon = 0.0 if "lon" in parts else lon
        lat = 0.0 if "lat" in parts else lat
        b[0], b[1] = truth[0] + lon * c - lat * s, truth[1] + lon * s + lat * c
    return b


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--detections", required=True)
    ap.add_argument("--range", default="-51.2,-51.2,-3,51.2,51.2,1")
    ap.add_argument("--tacood", default="target/release/tacood")
    ap.add_argument("--out")
    a = ap.parse_args()
    frames_path = os.path.join(a.data, "frames.jsonl")
    truth = {}
    with open(frames_path) as f:
        for n, line in enumerate(f, 1):
            try:
                fr = json.loads(line)
            except json.JSONDecodeError as e:
                sys.exit(f"{frames_path}:{n}: not a JSON frame record ({e})")
            truth[fr["frame"]] = [
                o["box_aligned_ego"] for o in fr["objects"]
                if o["class"] in VEHICLES and not o["is_ego"]
            ]
    dets = []
    with open(a.detections) as f:
        for n, line in enumerate(f, 1):
            try:
                dets.append(json.loads(line))
            except json.JSONDecodeError as e:
                sys.exit(f"{a.detections}:{n}: not a JSON detections line ({e})")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, parts in VARIANTS:
            path = os.path.join(tmp, "detections.jsonl")
            with open(path, "w") as f:
                for d in dets:
                    gts = truth.get(d["frame"])
                    if gts is None:
                        sys.exit(f"{a.detections}: frame {d['frame']} is not in {frames_path}")
                    boxes = []
                    for b in d["boxes"]:
                        near = min(gts, key=lambda g: math.hypot(b[0] - g[0], b[1] - g[1]),
                                   default=None)
                        if near is not None and math.hypot(b[0] - near[0], b[1] - near[1]) < 2.0:
                            b = fix(b, near, parts)
                        boxes.append(b)
                    f.write(json.dumps({**d, "boxes": boxes}) + "\n")
            subprocess.run([a.tacood, "eval", "--data", a.data, "--detections", path,
                            f"--range={a.range}", "--out", tmp, "--log", "warn"],
                           check=True, stdout=subprocess.DEVNULL)
            with open(os.path.join(tmp, "metrics.json")) as m:
                m = json.load(m)
            rows.append((name, m["AP@0.5"], m["AP@0.7"], m.get("AP@0.7/static"),
                         m.get("AP@0.7/slow"), m.get("AP@0.7/fast")))
    fmt = lambda v: "n/a" if v is None else f"{v:.1f}"
    lines = ["| boxes | AP@0.5 | AP@0.7 | AP@0.7 static | AP@0.7 slow | AP@0.7 fast |",
             "|---|---:|---:|---:|---:|---:|"]
    lines += [f"| {r[0]} | " + " | ".join(fmt(v) for v in r[1:]) + " |" for r in rows]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if a.out:
        tmp_out = a.out + ".tmp"
        with open(tmp_out, "w") as f:
            f.write(text)
        os.replace(tmp_out, a.out)


if __name__ == "__main__":
    main()
