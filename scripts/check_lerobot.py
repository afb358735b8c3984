#!/usr/bin/env python3
"""Load a `cgp export --format lerobot` copy with the lerobot package itself.

Usage:
    python3 -m pip install --target /var/tmp/lerobotdeps lerobot==0.4.4   # pulls torch, ~8 GB
    PYTHONPATH=/var/tmp/lerobotdeps python3 scripts/check_lerobot.py --lerobot EXPORT

Not run by the test suite (torch is too heavy for every run): `scripts/check_export.py
--lerobot` checks the layout with pyarrow and PyAV in CI. This script opens the export as
a training script would:

1. `LeRobotDataset(repo_id, root=EXPORT, video_backend="pyav")` (torchcodec needs system
   FFmpeg libraries; the script says whether it works too);
2. every item: state, action (and taxels) equal to the data table's row, every camera
   frame decoded at its time stamp, every Digit360 image equal to its PNG, the task string;
3. the same dataset with diffusion_policy's windows (`delta_timestamps`: 2 observation
   steps, 16 action steps), across episode ends, checking LeRobot's padding masks;
4. `meta.stats` as the normaliser reads it.

Exits 1 on any problem.
"""

import argparse
import io
import sys
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--lerobot", required=True, help="the exported folder")
    args = ap.parse_args()

    import numpy as np
    import pyarrow.parquet as pq
    import lerobot
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    problems = []
    repo_id = "local/" + args.lerobot.rstrip("/").split("/")[-1]
    t0 = time.time()
    ds = LeRobotDataset(repo_id, root=args.lerobot, video_backend="pyav")
    print(f"lerobot {lerobot.__version__ if hasattr(lerobot, '__version__') else '?'}: opened {args.lerobot} in {time.time() - t0:.2f} s")
    print(f"  {ds.num_episodes} episodes, {ds.num_frames} frames, {ds.fps} fps, robot {ds.meta.robot_type}")
    print(f"  features: {list(ds.features)}")
    cameras = ds.meta.camera_keys
    print(f"  cameras: {cameras} (videos {ds.meta.video_keys}, images {ds.meta.image_keys})")

    table = pq.read_table(f"{args.lerobot}/data/chunk-000/file-000.parquet")
    low = [k for k in ("observation.state", "action", "observation.tactile") if k in ds.features]
    rows = {k: np.asarray(table.column(k).to_pylist(), dtype=np.float32) for k in low}
    # image features (the Digit360 frames): PNG in the table, lossless
    from PIL import Image

    images = {
        k: [np.asarray(Image.open(io.BytesIO(c["bytes"])).convert("RGB")) for c in table.column(k).to_pylist()]
        for k in ds.meta.image_keys
    }
    t0 = time.time()
    for i in range(len(ds)):
        item = ds[i]
        for k in low:
            if not np.array_equal(item[k].numpy(), rows[k][i]):
                problems.append(f"item {i}: {k} differs from the data table")
        for c in cameras:
            shape = tuple(item[c].shape)
            want = (3, *ds.features[c]["shape"][:2])
            if shape != want:
                problems.append(f"item {i}: {c} shape {shape}, expected {want}")
        for k, pngs in images.items():
            got = np.round(item[k].permute(1, 2, 0).numpy() * 255).astype(np.uint8)
            if not np.array_equal(got, pngs[i]):
                problems.append(f"item {i}: {k} differs from its PNG")
        if int(item["index"]) != i:
            problems.append(f"item {i}: index {int(item['index'])}")
    print(f"  all {len(ds)} items read in {time.time() - t0:.1f} s; task {item['task']!r}")
    first = ds[0]
    for c in cameras:
        img = first[c]
        print(f"  {c}: {tuple(img.shape)} {img.dtype}, range [{float(img.min()):.3f}, {float(img.max()):.3f}]")

    # diffusion_policy's windows: n_obs_steps = 2, horizon = 16
    dt = 1.0 / ds.fps
    delta = {c: [-dt, 0.0] for c in cameras}
    delta["observation.state"] = [-dt, 0.0]
    delta["action"] = [(i - 1) * dt for i in range(16)]
    win = LeRobotDataset(repo_id, root=args.lerobot, video_backend="pyav", delta_timestamps=delta)
    ep0_end = int(win.meta.episodes[0]["dataset_to_index"])
    for i in (0, ep0_end - 1, ep0_end):
        item = win[i]
        pad = item["action_is_pad"].numpy()
        ep = int(item["episode_index"])
        start = int(win.meta.episodes[ep]["dataset_from_index"])
        end = int(win.meta.episodes[ep]["dataset_to_index"])
        want_pad = np.array([not (start <= i + j - 1 < end) for j in range(16)])
        if not np.array_equal(pad, want_pad):
            problems.append(f"window at {i}: action_is_pad {pad.tolist()}, expected {want_pad.tolist()}")
        shapes = {k: tuple(v.shape) for k, v in item.items() if hasattr(v, "shape") and v.ndim > 0}
        print(f"  window at frame {i} (episode {ep}): {shapes}, {int(pad.sum())} padded action steps")

    stats = ds.meta.stats
    print(f"  stats: {sorted(stats)}; observation.state mean[:3] {np.round(stats['observation.state']['mean'][:3], 4).tolist()}")
    try:
        tc = LeRobotDataset(repo_id, root=args.lerobot)
        _ = tc[0]
        print(f"  default video backend ({tc.video_backend}): works")
    except Exception as e:  # noqa: BLE001 - reported, not a failure of the export
        print(f"  default video backend: {type(e).__name__}: {str(e).splitlines()[0][:160]}")
    for p in problems[:20]:
        print(f"  PROBLEM: {p}")
    print("ok" if not problems else f"{len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
