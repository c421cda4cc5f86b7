"""An external detector for `perception.model: external` (README, "External detectors").
It reads one frame per line on stdin and answers one detections line on stdout. This one is a
point-label oracle: a box of car size at the centroid of the ego's points on each object (the
simulator labels every point with the object it hit); put a real model in its place."""
import json
import struct
import sys

RECORD = struct.Struct("<ffffdHi")  # x y z intensity t ring object: 30 bytes a point


def read_pcd(path):
    data = open(path, "rb").read()
    body = data[data.index(b"DATA binary\n") + len(b"DATA binary\n"):]
    return [RECORD.unpack_from(body, i) for i in range(0, len(body), RECORD.size)]


for line in sys.stdin:
    frame = json.loads(line)
    ego = frame["agents"][0]  # the ego first; its points are in its sensor frame
    objects = {}
    for x, y, z, _intensity, _t, _ring, obj in read_pcd(ego["pcd"]):
        if obj > 0:
            objects.setdefault(obj, []).append((x, y, z))
    boxes = []
    for obj in sorted(objects):
        pts = objects[obj]
        c = [sum(p[k] for p in pts) / len(pts) for k in range(3)]
        boxes.append([c[0], c[1], c[2], 4.5, 1.8, 1.5, 0.0])
    reply = {"frame": frame["frame"], "boxes": boxes, "scores": [0.9] * len(boxes)}
    print(json.dumps(reply), flush=True)
