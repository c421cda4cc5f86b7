"""Load tacood's OPV2V and CoSense3D exports with the real loaders' own code and compare what
they yield with the native dataset (frames.jsonl and the native PCDs).

    python verify_loaders.py --opencood PATH/OpenCOOD --cosense3d PATH/CoSense3D OUT [OUT ...]

Each OUT is a `tacood generate --out OUT --format opv2v --format cosense3d` folder (split
`train`). The loaders are imported from the given checkouts, unmodified. A third-party module
in STUBBED is replaced by a placeholder only when it is not installed: meant for the compiled
CUDA extensions that cannot be built here (cuda_ops, torch_scatter, cumm, spconv), imported at
module level by the loaders but on no path this script calls. The script prints which it used.
"""

import argparse
import importlib.abc
import importlib.machinery
import json
import math
import os
import random
import sys
import types

import numpy as np

STUBBED = ["torch", "torch_scatter", "cuda_ops", "cumm", "spconv"]
used_stubs = set()


class _Stub(types.ModuleType):
    """A module whose every attribute is a placeholder class (so `class X(torch.nn.Module)` and
    `from torch.utils.data import Dataset` work); calling into it raises."""

    __path__ = []

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        cls = type(name, (), {"__init__": lambda self, *a, **k: None})
        setattr(self, name, cls)
        return cls


class _StubFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, fullname, path, target=None):
        if fullname.split(".")[0] in STUBBED:
            try:
                if importlib.machinery.PathFinder.find_spec(fullname.split(".")[0]) is not None:
                    return None
            except (ImportError, ValueError):
                pass
            return importlib.machinery.ModuleSpec(fullname, self, is_package=True)
        return None

    def create_module(self, spec):
        used_stubs.add(spec.name.split(".")[0])
        return _Stub(spec.name)

    def exec_module(self, module):
        pass


def install_stubs():
    sys.meta_path.insert(0, _StubFinder())


# ---------------------------------------------------------------- native data (ours)


def read_native_pcd(path):
    with open(path, "rb") as fh:
        data = fh.read()
    end = data.index(b"DATA binary\n") + len(b"DATA binary\n")
    head = data[:end].decode().splitlines()
    get = lambda k: next(l.split()[1:] for l in head if l.startswith(k))
    fields, sizes, types_ = get("FIELDS"), get("SIZE"), get("TYPE")
    kind = {"F": "f", "U": "u", "I": "i"}
    dt = np.dtype([(f, "<" + kind[t] + s) for f, s, t in zip(fields, sizes, types_)])
    return np.frombuffer(data[end:], dtype=dt)


def read_frames(scenario_dir):
    with open(os.path.join(scenario_dir, "frames.jsonl")) as fh:
        return [json.loads(l) for l in fh if l.strip()]


VEHICLES = {"car", "truck", "bus", "motorcycle"}


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def box_diff(a, b):
    """Max abs difference of [x, y, z, l, w, h] and of yaw (wrapped)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a[:6] - b[:6]).max()), abs(wrap(a[6] - b[6]))


class Stats:
    def __init__(self):
        self.v = {}

    def max(self, key, value):
        self.v[key] = max(self.v.get(key, 0.0), float(value))

    def min(self, key, value):
        self.v[key] = min(self.v.get(key, math.inf), float(value))

    def add(self, key, n=1):
        self.v[key] = self.v.get(key, 0) + n


# ---------------------------------------------------------------- OpenCOOD


def check_opencood(out, scenario, frames, st):
    from opencood.data_utils.datasets.basedataset import BaseDataset
    from opencood.data_utils.post_processor.base_postprocessor import BasePostprocessor
    from opencood.data_utils.datasets import GT_RANGE
    from opencood.hypes_yaml.yaml_utils import load_yaml
    from opencood.utils import box_utils

    root = os.path.join(out, "opv2v", "train")
    params = {"data_augment": [], "root_dir": root, "validate_dir": root,
              "train_params": {"max_cav": 7}}
    ds = BaseDataset(params, visualize=False, train=True)
    scen_index = sorted(os.listdir(root)).index(scenario)
    offset = 0 if scen_index == 0 else ds.len_record[scen_index - 1]
    n = ds.len_record[scen_index] - offset
    st.add("frames", len(frames))
    assert n == len(frames), f"OpenCOOD sees {n} timestamps, the dataset has {len(frames)}"
    post = BasePostprocessor({"order": "lwh", "max_num": 200,
                              "anchor_args": {"cav_lidar_range": GT_RANGE}}, train=False)
    by_key = {f"{f['frame']:06d}": f for f in frames}
    for i in range(n):
        try:
            data = ds.retrieve_base_data(offset + i)
        except Exception as e:  # noqa: BLE001 - a failed sample is counted and reported
            st.add("failed")
            print(f"  OpenCOOD sample {i}: {type(e).__name__}: {e}")
            continue
        key = ds.return_timestamp_key(ds.scenario_database[scen_index], i)
        f = by_key[key]
        ego_folder = next(c for c, d in data.items() if d["ego"])
        ego_yaml = load_yaml(ds.scenario_database[scen_index][ego_folder][key]["yaml"])
        # The ego OpenCOOD picked is ours: its lidar_pose is our ego pose at t_aligned.
        e = f["ego_pose_aligned"]
        ours = [e[0], -e[1], e[2], math.degrees(e[3]), -math.degrees(e[5]), -math.degrees(e[4])]
        st.max("opencood ego pose diff", np.abs(np.array(ego_yaml["lidar_pose"]) - ours).max())
        st.max("opencood timestamp diff", abs(ego_yaml["timestamp"] - f["t_aligned"]))
        ego_pose = data[ego_folder]["params"]["lidar_pose"]
        boxes, mask, ids = post.generate_object_center(list(data.values()), ego_pose)
        got = {int(k): boxes[j] for j, k in enumerate(ids)}
        # Ours: every vehicle but the ego's carrier, in the ego frame at t_aligned, mirrored
        # into CARLA's axes, inside the same evaluation range (their own range rule).
        want = {}
        for o in f["objects"]:
            if o["is_ego"] or o["class"] not in VEHICLES:
                continue
            b = o["box_aligned_ego"]
            c = np.array([[b[0], -b[1], b[2], b[3], b[4], b[5], -b[6]]])
            if box_utils.mask_boxes_outside_range_numpy(c, GT_RANGE, "lwh").shape[0]:
                want[o["id"]] = c[0]
        if set(got) != set(want):
            st.add("opencood id mismatches")
            print(f"  OpenCOOD {key}: ids {sorted(got)} vs ours {sorted(want)}")
        for k in set(got) & set(want):
            d, dy = box_diff(got[k], want[k])
            st.max("opencood box diff (m)", d)
            st.max("opencood yaw diff (rad)", dy)
            st.add("opencood boxes compared")
        # Velocities: km/h in `vehicles`, ego_speed.
        speeds = {o["id"]: 3.6 * math.hypot(*o["velocity"]) for o in f["objects"]}
        for c, d in data.items():
            for k, v in d["params"]["vehicles"].items():
                st.max("opencood speed diff (km/h)", abs(v["speed"] - speeds[int(k)]))
        # Points: the ego's cloud as pcd_to_np yields it, against the native cloud.
        ego_agent = next(a for a in f["agents"] if a["id"] == f["ego"])
        nat = read_native_pcd(os.path.join(out, "train", scenario, ego_agent["pcd"]))
        lid = data[ego_folder]["lidar_np"]
        assert lid.shape == (len(nat), 4), (lid.shape, len(nat))
        xyz = np.stack([nat["x"], -nat["y"], nat["z"]], axis=1)
        st.max("opencood point xyz diff (m)", np.abs(lid[:, :3] - xyz).max(initial=0))
        st.max("opencood intensity diff", np.abs(lid[:, 3] - nat["intensity"]).max(initial=0))
        # Every other agent's cloud: its native points, or none where it did not contribute.
        for c, d in data.items():
            y = load_yaml(ds.scenario_database[scen_index][c][key]["yaml"])
            if not y["contributes"]:
                # Not in the native frame: an empty cloud (OpenCOOD's COM_RANGE decides).
                assert d["lidar_np"].shape[0] == 0, d["lidar_np"].shape
                st.add("opencood empty clouds (non-contributing agents)")
                continue
            a = [a for a in f["agents"] if pose_match(a, y)]
            assert len(a) == 1, (c, key)
            if d["lidar_np"].shape[0] != len(read_native_pcd(os.path.join(out, "train", scenario, a[0]["pcd"]))):
                st.add("opencood cloud size mismatches")
            # reform_param's x1_to_x2 (this agent's LiDAR to the ego's), against our poses.
            p = e if d["ego"] else a[0]["sensor_pose_end"]
            mine = MIRROR @ np.linalg.inv(pose_matrix(e)) @ pose_matrix(p) @ MIRROR
            st.max("opencood transformation_matrix diff", np.abs(d["params"]["transformation_matrix"] - mine).max())
        st.add("opencood samples loaded")


MIRROR = np.diag([1.0, -1.0, 1.0, 1.0])


def pose_matrix(p):
    """Our pose [x, y, z, roll, pitch, yaw] as a 4x4 matrix, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    (cr, sr), (cp, sp), (cy, sy) = [(math.cos(v), math.sin(v)) for v in p[3:6]]
    m = np.eye(4)
    m[:3, :3] = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array(
        [[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]]) @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    m[:3, 3] = p[:3]
    return m


def pose_match(agent, yaml):
    p = agent["sensor_pose_end"]  # the ego's is at t_aligned: equal under scan_end
    return abs(p[0] - yaml["lidar_pose"][0]) < 1e-9 and abs(-p[1] - yaml["lidar_pose"][1]) < 1e-9


# ---------------------------------------------------------------- CoSense3D


def check_cosense3d(out, scenario, frames, st):
    from cosense3d.config.pycfg.base import opv2vt
    from cosense3d.dataset.temporal_cosense_dataset import TemporalCosenseDataset

    meta = os.path.join(out, "cosense3d", "train")
    cfg = dict(opv2vt.seq4_vox04)
    cfg.update(meta_path=meta, data_path=meta)
    ds = TemporalCosenseDataset(cfg, "train")
    by_key = {f"{f['frame']:06d}": f for f in frames}
    random.seed(0)
    for item, (scen, key) in enumerate(ds.samples):
        if scen != scenario:
            continue
        try:
            q = ds[item]
        except Exception as e:  # noqa: BLE001
            st.add("failed")
            print(f"  CoSense3D sample {key}: {type(e).__name__}: {e}")
            continue
        f = by_key[key]
        assert q["frame"][-1] == key
        # Time-aligned boxes and velocities (ego frame at t_aligned, m/s).
        g = q["global_bboxes_3d"][-1]
        gid = q["global_bboxes_id"][-1]
        objs = {o["id"]: o for o in f["objects"]}
        want_ids = sorted(o["id"] for o in f["objects"] if not o["is_ego"] and o["class"] in VEHICLES)
        if sorted(gid.tolist()) != want_ids:
            st.add("cosense3d id mismatches")
        for row, k in zip(g, gid):
            o = objs[int(k)]
            d, dy = box_diff(row[:7], o["box_aligned_ego"])
            st.max("cosense3d global box diff (m)", d)
            st.max("cosense3d global yaw diff (rad)", dy)
            st.max("cosense3d velocity diff (m/s)", np.abs(row[7:9] - np.array(o["velocity_ego"])).max())
            st.add("cosense3d global boxes compared")
        st.max("cosense3d global_time diff (s)", abs(q["global_time"][-1] - f["t_aligned"]))
        agents = {a["id"]: a for a in f["agents"]}
        for j, ai in enumerate(q["valid_agent_ids"][-1]):
            pts = q["points"][-1][j]
            if ai not in agents:
                assert pts.shape[0] == 0
                continue
            a = agents[ai]
            nat = read_native_pcd(os.path.join(out, "train", scenario, a["pcd"]))
            assert pts.shape == (len(nat), 5), (pts.shape, len(nat))
            st.max("cosense3d point time diff (s)", np.abs(pts[:, 4] - nat["t"]).max(initial=0))
            st.max("cosense3d point xyz diff (m)", np.abs(pts[:, :3] - np.stack([nat["x"], nat["y"], nat["z"]], 1)).max(initial=0))
            if len(nat):
                st.min("cosense3d min per-cloud time spread (s)", pts[:, 4].max() - pts[:, 4].min())
            st.max("cosense3d lidar time diff (s)", abs(q["timestamp"][-1][j] - a["scan_end"]))
            # Local boxes: observed, in the agent's sensor frame.
            lb, lid = q["local_bboxes_3d"][-1][j], q["local_bboxes_id"][-1][j]
            for row, k in zip(lb, lid):
                ob = next(x for x in objs[int(k)]["observed"] if x["agent"] == ai)
                d, dy = box_diff(row[:7], ob["box_sensor"])
                st.max("cosense3d local box diff (m)", d)
                st.add("cosense3d local boxes compared")
        st.add("cosense3d samples loaded")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--opencood", required=True, help="OpenCOOD checkout (contains opencood/)")
    ap.add_argument("--cosense3d", required=True, help="CoSense3D checkout (contains cosense3d/)")
    ap.add_argument("outs", nargs="+")
    a = ap.parse_args()
    install_stubs()
    sys.path[:0] = [a.opencood, a.cosense3d]
    worst = 0
    for out in a.outs:
        for scenario in sorted(os.listdir(os.path.join(out, "train"))):
            frames = read_frames(os.path.join(out, "train", scenario))
            st = Stats()
            check_opencood(out, scenario, frames, st)
            check_cosense3d(out, scenario, frames, st)
            v = st.v
            print(f"{os.path.basename(out.rstrip('/'))}/{scenario}: " + json.dumps(v, sort_keys=True))
            worst += v.get("failed", 0) + v.get("opencood id mismatches", 0) + v.get("cosense3d id mismatches", 0) + v.get("opencood cloud size mismatches", 0)
    print("stubbed third-party modules:", sorted(used_stubs))
    print("FAILED" if worst else "OK")
    return 1 if worst else 0


if __name__ == "__main__":
    sys.exit(main())
