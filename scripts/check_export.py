#!/usr/bin/env python3
"""Check a `cgp export --format zarr2|lerobot` copy against the dataset it came from.

Usage: python3 scripts/check_export.py --dataset DATASET (--zarr2 EXPORT | --lerobot EXPORT)

## --zarr2

The export is opened with zarr 2 (scripts/setup.sh installs zarr<3 into .pydeps-zarr2, as
diffusion_policy pins it) and read the way diffusion_policy's ReplayBuffer reads it:
`zarr.open(path, 'r')`, `meta/episode_ends`, `data/action`, and episode k as rows
episode_ends[k-1]:episode_ends[k] of every data/ array. The source dataset is read with
zarr 3 (.pydeps) in a second process. Every exported array must equal its source
(`action` = `target`, `timestamp` = `time`, `robot0_eye_in_hand_image` = `wristview_image`,
the rest by name) in shape, dtype and every element, and episode slicing must give the
source's episodes.

## --lerobot
The LeRobot v3.0 layout is read with pyarrow and PyAV alone (.pydeps; no torch):
`meta/info.json` (version, fps, totals, the default features, one column or video per
feature), the data table's schema (`fixed_size_list` for a vector, the `datasets` Array2D
extension for the taxels) and values (`observation.state` = `state`, `action` = `target`,
`observation.tactile` = `tactile`, element for element; `timestamp` = frame index / fps,
`index`, `episode_index`), `meta/episodes` (row ranges = `episode_ends`, each video's time
range), `meta/tasks.parquet` (the task string is the pandas index), `meta/stats.json`
(mean and std against numpy), every video: one frame per step at pts = i / fps, each
decoded frame within MAX_MEAN_ABS_ERROR grey levels of its source image on average, and
every Digit360 image (PNG, decoded with Pillow) equal to its source pixel for pixel.
`scripts/check_lerobot.py` loads it with the lerobot package itself.

Exits 1 on any problem.
"""

import argparse
import hashlib
import io
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
PYDEPS = {
    "zarr3": os.path.join(HERE, "..", ".pydeps"),
    "lerobot": os.path.join(HERE, "..", ".pydeps"),
    "zarr2": os.path.join(HERE, "..", ".pydeps-zarr2"),
}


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


# A decoded H.264 frame may differ from its source by this many grey levels on average.
MAX_MEAN_ABS_ERROR = 6.0


def check_lerobot(source, export):
    """Problems of a LeRobot export against its source (run under .pydeps: zarr 3, pyarrow, av)."""
    import av
    import numpy as np
    import pyarrow.parquet as pq
    import zarr

    src = zarr.open_group(source, mode="r")
    problems, lines = [], []
    info = json.load(open(os.path.join(export, "meta", "info.json")))
    ends = src["meta/episode_ends"][:]
    n, fps = int(ends[-1]), info["fps"]
    starts = np.concatenate([[0], ends[:-1]]).astype(np.int64)
    lines.append(f"{export}: LeRobot {info['codebase_version']}, {fps} fps, pyarrow {__import__('pyarrow').__version__}, PyAV {av.__version__}")
    lines.append(f"  {info['total_episodes']} episodes, {info['total_frames']} frames, robot {info['robot_type']}")
    if info["codebase_version"] != "v3.0":
        problems.append(f"codebase_version {info['codebase_version']}, expected v3.0")
    if (info["total_episodes"], info["total_frames"]) != (len(ends), n):
        problems.append(f"totals {info['total_episodes']}/{info['total_frames']}, source {len(ends)}/{n}")
    if abs(fps - src.attrs["rates"]["policy_hz"]) > 1e-9:
        problems.append(f"fps {fps}, source policy rate {src.attrs['rates']['policy_hz']}")
    feats = info["features"]
    for f in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        if f not in feats:
            problems.append(f"info.json: default feature {f} missing")

    table = pq.read_table(os.path.join(export, info["data_path"].format(chunk_index=0, file_index=0)))
    schema = table.schema
    for name, ft in feats.items():
        if ft["dtype"] == "video":
            continue
        if ft["dtype"] == "image":
            if name not in schema.names or str(schema.field(name).type) != "struct<bytes: binary, path: string>":
                problems.append(f"{name}: no struct<bytes, path> image column")
            continue
        if name not in schema.names:
            problems.append(f"data table: no column {name}")
            continue
        field = schema.field(name)
        shape = ft["shape"]
        if len(shape) == 1 and shape[0] > 1 and not (str(field.type).startswith("fixed_size_list") and field.type.list_size == shape[0]):
            problems.append(f"{name}: type {field.type}, expected fixed_size_list[{shape[0]}]")
        if len(shape) > 1:
            ext = (field.metadata or {}).get(b"ARROW:extension:name", b"").decode()
            if ext != f"datasets.features.features.Array{len(shape)}DExtensionType":
                problems.append(f"{name}: extension {ext!r}, expected datasets Array{len(shape)}D")
        lines.append(f"  {name}: {field.type}  shape {tuple(shape)}")
    if table.num_rows != n:
        problems.append(f"data table: {table.num_rows} rows, source {n}")

    def col(name, shape):
        return np.asarray(table.column(name).to_pylist(), dtype=np.float64).reshape((n, *shape))

    pairs = [("observation.state", "state"), ("action", "target")]
    if "observation.tactile" in feats:
        pairs.append(("observation.tactile", "tactile"))
    if "object_state" in list(src["data"].array_keys()):
        if "observation.environment_state" not in feats:
            problems.append("data/object_state is not exported as observation.environment_state")
        else:
            pairs.append(("observation.environment_state", "object_state"))
    for name, key in pairs:
        want = src[f"data/{key}"][:]
        got = col(name, want.shape[1:]).astype(want.dtype)
        if not np.array_equal(got, want):
            problems.append(f"{name} differs from data/{key} (max |d| {np.abs(got - want).max()})")
        else:
            lines.append(f"  {name} = data/{key}, {want.size} values equal")
    frame = np.concatenate([np.arange(e - s) for s, e in zip(starts, ends)])
    episode = np.concatenate([np.full(e - s, k) for k, (s, e) in enumerate(zip(starts, ends))])
    if not np.array_equal(table.column("frame_index").to_numpy(), frame):
        problems.append("frame_index is not 0.. in every episode")
    if not np.array_equal(table.column("episode_index").to_numpy(), episode):
        problems.append("episode_index does not follow meta/episode_ends")
    if not np.array_equal(table.column("index").to_numpy(), np.arange(n)):
        problems.append("index is not 0..N")
    if not np.allclose(table.column("timestamp").to_numpy(), frame / fps, atol=1e-6):
        problems.append("timestamp is not frame_index / fps")

    for name, ft in feats.items():
        if ft["dtype"] != "image" or name not in schema.names:
            continue
        from PIL import Image

        sensor = int(name.rsplit("_", 1)[1])
        want = src["data/tactile"][:][:, sensor]
        cells = table.column(name).to_pylist()
        got = np.stack([np.asarray(Image.open(io.BytesIO(c["bytes"])).convert("RGB")) for c in cells])
        if got.shape != want.shape or not np.array_equal(got, want):
            problems.append(f"{name}: the PNG images differ from data/tactile sensor {sensor}")
        else:
            lines.append(f"  {name}: {len(cells)} PNG images {got.shape[1:]} = data/tactile sensor {sensor}, lossless")
    eps = pq.read_table(os.path.join(export, "meta", "episodes", "chunk-000", "file-000.parquet")).to_pylist()
    if [e["dataset_from_index"] for e in eps] != starts.tolist() or [e["dataset_to_index"] for e in eps] != ends.tolist():
        problems.append("meta/episodes: row ranges differ from meta/episode_ends")
    tasks = pq.read_table(os.path.join(export, "meta", "tasks.parquet"))
    pandas = json.loads(tasks.schema.metadata[b"pandas"])
    index = tasks.column(pandas["index_columns"][0]).to_pylist()
    if index != [src.attrs["task"]]:
        problems.append(f"tasks.parquet: index {index}, expected [{src.attrs['task']!r}]")
    lines.append(f"  tasks: {index} (pandas index {pandas['index_columns'][0]})")
    stats = json.load(open(os.path.join(export, "meta", "stats.json")))
    state = src["data/state"][:].astype(np.float64)
    if not (np.allclose(stats["observation.state"]["mean"], state.mean(0)) and np.allclose(stats["observation.state"]["std"], state.std(0))):
        problems.append("stats.json: observation.state mean/std differ from numpy's")
    missing = [f for f in feats if f not in stats]
    if missing:
        problems.append(f"stats.json: no stats for {missing}")

    for name, ft in feats.items():
        if ft["dtype"] != "video":
            continue
        path = os.path.join(export, info["video_path"].format(video_key=name, chunk_index=0, file_index=0))
        camera = name.removeprefix("observation.images.")
        source_images = src[f"data/{camera}_image"][:]
        with av.open(path) as container:
            stream = container.streams.video[0]
            decoded = [(f.pts * stream.time_base, f.to_ndarray(format="rgb24")) for f in container.decode(stream)]
        if len(decoded) != n:
            problems.append(f"{name}: {len(decoded)} frames, expected {n}")
            continue
        late = [i for i, (t, _) in enumerate(decoded) if abs(float(t) - i / fps) > 1e-4]
        if late:
            problems.append(f"{name}: frame {late[0]} at {float(decoded[late[0]][0])} s, expected {late[0] / fps}")
        mae = np.array([np.abs(img.astype(np.int16) - source_images[i].astype(np.int16)).mean() for i, (_, img) in enumerate(decoded)])
        for k, e in enumerate(eps):
            if abs(e[f"videos/{name}/from_timestamp"] - starts[k] / fps) > 1e-9:
                problems.append(f"{name}: episode {k} from_timestamp {e[f'videos/{name}/from_timestamp']}")
        lines.append(f"  {name}: {stream.codec_context.name} {stream.width}x{stream.height}, {len(decoded)} frames, mean |decoded - source| {mae.mean():.2f} (max {mae.max():.2f}) grey levels")
        if mae.mean() > MAX_MEAN_ABS_ERROR:
            problems.append(f"{name}: decoded frames differ from the source by {mae.mean():.2f} grey levels on average (bound {MAX_MEAN_ABS_ERROR})")
    return {"lines": lines, "problems": problems}


def in_child(mode, *paths):
    env = dict(os.environ, PYTHONPATH=PYDEPS[mode])
    out = subprocess.run(
        [sys.executable, __file__, "--child", mode, *paths], env=env, capture_output=True, text=True
    )
    if out.returncode != 0:
        sys.exit(f"check_export: reading {path} under {mode} failed:\n{out.stderr}")
    return json.loads(out.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dataset")
    ap.add_argument("--zarr2")
    ap.add_argument("--lerobot")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        mode, *paths = args.child
        if mode == "lerobot":
            print(json.dumps(check_lerobot(*paths)))
        else:
            print(json.dumps(read_source(paths[0]) if mode == "zarr3" else read_export(paths[0])))
        return 0
    if not args.dataset or bool(args.zarr2) == bool(args.lerobot):
        ap.error("--dataset and one of --zarr2, --lerobot are required")
    if args.lerobot:
        report = in_child("lerobot", args.dataset, args.lerobot)
        for line in report["lines"]:
            print(line)
        for p in report["problems"]:
            print(f"  PROBLEM: {p}")
        print("ok" if not report["problems"] else f"{len(report['problems'])} problem(s)")
        return 1 if report["problems"] else 0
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
