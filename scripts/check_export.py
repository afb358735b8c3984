#!/usr/bin/env python3
"""Check a `cgp export --format zarr2` copy against the dataset it came from.

Usage: python3 scripts/check_export.py --dataset DATASET --zarr2 EXPORT

The export is opened with zarr 2 (scripts/setup.sh installs zarr<3 into .pydeps-zarr2, as
diffusion_policy pins it) and read the way diffusion_policy's ReplayBuffer reads it:
`zarr.open(path, 'r')`, `meta/episode_ends`, `data/action`, and episode k as rows
episode_ends[k-1]:episode_ends[k] of every data/ array. The source dataset is read with
zarr 3 (.pydeps) in a second process. Every exported array must equal its source
(`action` = `target`, `timestamp` = `time`, `robot0_eye_in_hand_image` = `wristview_image`,
the rest by name) in shape, dtype and every element, and episode slicing must give the
source's episodes. Exits 1 on any problem.
"""

import argparse
import hashlib
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
PYDEPS = {"zarr3": os.path.join(HERE, "..", ".pydeps"), "zarr2": os.path.join(HERE, "..", ".pydeps-zarr2")}


def digest(arr):
    import numpy as np

    a = np.ascontiguousarray(arr)
    return {"shape": list(a.shape), "dtype": a.dtype.str, "sha256": hashlib.sha256(a.tobytes()).hexdigest()}


def read_source(path):
    """Digests of every array of the Zarr v3 dataset (run under zarr 3)."""
    import zarr

    root = zarr.open_group(path, mode="r")
    out = {}
    for group in ("data", "meta"):
        for key in sorted(root[group].array_keys()):
            out[f"{group}/{key}"] = digest(root[f"{group}/{key}"][:])
    return {"zarr": zarr.__version__, "arrays": out}


def read_export(path):
    """Read the export as diffusion_policy's ReplayBuffer does (run under zarr 2)."""
    import numpy as np
    import zarr

    root = zarr.open(os.path.expanduser(path), "r")
    ends = root["meta"]["episode_ends"][:]
    data = root["data"]
    n = int(ends[-1]) if len(ends) else 0
    problems = []
    # ReplayBuffer.get_episode(k): every data/ array sliced to the episode's rows
    starts = np.concatenate([[0], ends[:-1]])
    for k, (s, e) in enumerate(zip(starts, ends)):
        ep = {key: data[key][s:e] for key in data.array_keys()}
        if len(ep["action"]) != e - s:
            problems.append(f"episode {k}: action has {len(ep['action'])} rows, expected {e - s}")
    arrays = {}
    for group in ("data", "meta"):
        for key in sorted(root[group].array_keys()):
            arr = root[group][key]
            if group == "data" and arr.shape[0] != n:
                problems.append(f"data/{key}: {arr.shape[0]} rows, episode_ends says {n}")
            arrays[f"{group}/{key}"] = digest(arr[:])
    return {
        "zarr": zarr.__version__,
        "arrays": arrays,
        "key_map": dict(root.attrs).get("key_map", {}),
        "episodes": len(ends),
        "steps": n,
        "chunks": {f"data/{k}": list(data[k].chunks) for k in data.array_keys()},
        "problems": problems,
    }


def in_child(mode, path):
    env = dict(os.environ, PYTHONPATH=PYDEPS[mode])
    out = subprocess.run(
        [sys.executable, __file__, "--child", mode, path], env=env, capture_output=True, text=True
    )
    if out.returncode != 0:
        sys.exit(f"check_export: reading {path} under {mode} failed:\n{out.stderr}")
    return json.loads(out.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dataset")
    ap.add_argument("--zarr2")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        mode, path = args.child
        print(json.dumps(read_source(path) if mode == "zarr3" else read_export(path)))
        return 0
    if not (args.dataset and args.zarr2):
        ap.error("--dataset and --zarr2 are both required")
    src = in_child("zarr3", args.dataset)
    exp = in_child("zarr2", args.zarr2)
    problems = list(exp["problems"])
    if not exp["zarr"].startswith("2."):
        problems.append(f"the export was read with zarr {exp['zarr']}, not zarr 2")
    print(f"{args.zarr2}: zarr {exp['zarr']} (source read with zarr {src['zarr']})")
    print(f"  {exp['episodes']} episodes, {exp['steps']} steps")
    key_map = exp["key_map"]
    for key, d in sorted(exp["arrays"].items()):
        source_key = key_map.get(key, key)
        want = src["arrays"].get(source_key)
        shown = f"  {key}: shape={tuple(d['shape'])} dtype={d['dtype']}"
        if key in exp["chunks"]:
            shown += f" chunks={tuple(exp['chunks'][key])}"
        if source_key != key:
            shown += f"  = {source_key}"
        print(shown)
        if want is None:
            problems.append(f"{key}: no source array {source_key}")
        elif want != d:
            problems.append(f"{key}: differs from {source_key} ({want} vs {d})")
    for key in ("data/action", "data/timestamp", "meta/episode_ends"):
        if key not in exp["arrays"]:
            problems.append(f"{key}: missing (diffusion_policy reads it)")
    missing = [k for k in src["arrays"] if k not in key_map.values() and k not in exp["arrays"]]
    if missing:
        problems.append(f"source arrays not exported: {missing}")
    for p in problems:
        print(f"  PROBLEM: {p}")
    print("ok" if not problems else f"{len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
