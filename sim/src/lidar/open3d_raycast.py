"""Cast the rays exported by `tacood bench lidar` with Open3D's RaycastingScene (Embree).

argv: export folder, repetitions, threads. Prints one JSON object: per sensor the median cast
time and the per-ray hit distance agreement with our ranges (ours.bin, NaN = no return).
"""
import json
import sys
import time

import numpy as np
import open3d as o3d

d, reps, threads = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
meta = json.load(open(f"{d}/meta.json"))
tris = np.fromfile(f"{d}/triangles.bin", dtype=np.float32).reshape(-1, 3, 3)
owners = np.fromfile(f"{d}/owners.bin", dtype=np.int32)
out = {"open3d": o3d.__version__, "threads": threads, "triangles": int(len(tris)), "sensors": []}
for i, m in enumerate(meta):
    # Each sensor's own carrier is left out, as our caster excludes it.
    t = tris[owners != m["carrier"]]
    verts = np.ascontiguousarray(t.reshape(-1, 3))
    idx = np.arange(len(verts), dtype=np.uint32).reshape(-1, 3)
    t0 = time.perf_counter()
    scene = o3d.t.geometry.RaycastingScene(nthreads=threads)
    scene.add_triangles(o3d.core.Tensor(verts), o3d.core.Tensor(idx))
    rays = o3d.core.Tensor(np.fromfile(f"{d}/rays_{i}.bin", dtype=np.float32).reshape(-1, 6))
    scene.cast_rays(rays[:1], nthreads=threads)  # builds the BVH (lazily, on first query)
    build = time.perf_counter() - t0
    times = []
    for _ in range(reps):
        t1 = time.perf_counter()
        ans = scene.cast_rays(rays, nthreads=threads)
        times.append(time.perf_counter() - t1)
    hit = ans["t_hit"].numpy()
    hit = np.where((hit >= m["min_range"]) & (hit <= m["max_range"]), hit, np.nan)
    ours = np.fromfile(f"{d}/ours_{i}.bin", dtype=np.float32)
    both_miss = np.isnan(hit) & np.isnan(ours)
    both_hit = ~np.isnan(hit) & ~np.isnan(ours) & (np.abs(np.nan_to_num(hit) - np.nan_to_num(ours)) < 0.01)
    out["sensors"].append({
        "agent": m["agent"], "rays": int(len(hit)), "seconds": float(np.median(times)), "build_seconds": build,
        "agree": float((both_miss | both_hit).mean()),
    })
print(json.dumps(out))
