#!/usr/bin/env python3
"""Check cgp demo datasets (Zarr v3, diffusion_policy ReplayBuffer layout) with Python zarr 3.

Usage: python3 scripts/check_dataset.py PATH [PATH...]

For each dataset: prints the root attributes' task/robot, every array's shape/dtype/chunks,
the episode count and min/mean/max episode length, checks that every data/ array has
episode_ends[-1] rows and every meta/ array one row per episode, and reads every array in
full (so a missing or corrupt chunk is caught; zarr would otherwise read a missing chunk as
the fill value, so chunk files are checked for existence too). Exits 1 on any problem.
Needs zarr 3: scripts/setup.sh installs it into .pydeps (or: pip install 'zarr>=3,<4').
"""

import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".pydeps"))

import numpy as np
import zarr


def chunk_files_missing(path, group, key, arr):
    """Names of chunk files absent within the array's extent (default '/' key encoding)."""
    n_chunks = math.ceil(arr.shape[0] / arr.chunks[0]) if arr.shape and arr.shape[0] else 0
    rest = ["0"] * (arr.ndim - 1)
    missing = []
    for c in range(n_chunks):
        chunk = os.path.join(path, group, key, "c", str(c), *rest)
        if not os.path.isfile(chunk):
            missing.append(c)
    return missing


def check(path):
    problems = []
    root = zarr.open_group(path, mode="r")
    attrs = dict(root.attrs)
    print(f"{path}")
    print(f"  format: {attrs.get('format')} v{attrs.get('format_version')}")
    print(f"  task: {attrs.get('task')}  robot: {attrs.get('robot')}")
    ends = np.asarray(root["meta/episode_ends"][:])
    n_steps = int(ends[-1]) if len(ends) else 0
    if len(ends) and (ends[0] < 0 or np.any(np.diff(ends) < 0)):
        problems.append("meta/episode_ends is negative or decreasing")
    for group, want in (("data", n_steps), ("meta", len(ends))):
        for key in sorted(root[group].array_keys()):
            arr = root[f"{group}/{key}"]
            print(f"  {group}/{key}: shape={arr.shape} dtype={arr.dtype} chunks={arr.chunks}")
            if arr.shape[0] != want:
                problems.append(f"{group}/{key}: {arr.shape[0]} rows, expected {want}")
            missing = chunk_files_missing(path, group, key, arr)
            if missing:
                problems.append(f"{group}/{key}: missing chunk file(s) {missing}")
            try:
                arr[:]
            except Exception as exc:  # noqa: BLE001 - any decode failure is a problem
                problems.append(f"{group}/{key}: cannot be read: {exc}")
    lengths = np.diff(np.concatenate([[0], ends]))
    if len(lengths):
        print(
            f"  episodes: {len(ends)}  steps: {n_steps}  length min/mean/max: "
            f"{lengths.min()}/{lengths.mean():.1f}/{lengths.max()}"
        )
    else:
        print("  episodes: 0")
    for p in problems:
        print(f"  PROBLEM: {p}")
    return not problems


def main(argv):
    if len(argv) < 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    ok = True
    for path in argv[1:]:
        try:
            ok &= check(path)
        except Exception as exc:  # noqa: BLE001 - report and go on to the next dataset
            print(f"{path}: PROBLEM: cannot open: {exc}")
            ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
