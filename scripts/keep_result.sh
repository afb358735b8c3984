#!/usr/bin/env bash
# Keeps the small records behind a reported number under results/, so that the tables
# regenerate on any clone (`cgp compare --results results/<track>`): never checkpoints or
# datasets.
#   scripts/keep_result.sh EVAL DEST [RUN]
#     EVAL  a finished `cgp eval --out` folder: episodes.jsonl, summary.json,
#           provenance.json and eval.json are copied into DEST
#     RUN   its `cgp train --out` folder: config.json, profile.toml, dataset.json and the
#           loss logs (loss_<stage>.jsonl) are copied into DEST/train
#   scripts/keep_result.sh --demos DATASET DEST
#     the dataset's `cgp info --json` record, as DEST/demonstrator.json (the reference row)
set -euo pipefail
die() { printf 'keep_result: error: %s\n' "$*" >&2; exit 1; }
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cgp="$repo/target/release/cgp"

if [ "${1:-}" = "--demos" ]; then
  [ $# -eq 3 ] || die "usage: keep_result.sh --demos DATASET DEST"
  [ -d "$2" ] || die "$2 is not a dataset folder"
  mkdir -p "$3"
  "$cgp" info --data "$2" --json | python3 -c '
import json, sys
d = json.load(sys.stdin)
d.pop("path", None)  # where it lay on the machine that collected it
d.pop("bytes_on_disk", None)
json.dump(d, sys.stdout, indent=2, sort_keys=True)
print()' > "$3/demonstrator.json"
  echo "kept $3/demonstrator.json"
  exit 0
fi

[ $# -ge 2 ] && [ $# -le 3 ] || die "usage: keep_result.sh EVAL DEST [RUN]"
eval_dir=$1 dest=$2 run=${3:-}
[ -f "$eval_dir/summary.json" ] || die "$eval_dir is not a finished eval folder (no summary.json)"
mkdir -p "$dest"
for f in episodes.jsonl summary.json provenance.json eval.json; do
  [ -f "$eval_dir/$f" ] || die "$eval_dir/$f is missing"
  cp "$eval_dir/$f" "$dest/$f"
done
if [ -n "$run" ]; then
  [ -f "$run/config.json" ] || die "$run is not a training run (no config.json)"
  mkdir -p "$dest/train"
  cp "$run/config.json" "$run/profile.toml" "$run/dataset.json" "$dest/train/"
  cp "$run"/loss_*.jsonl "$dest/train/"
fi
echo "kept $eval_dir${run:+ and $run} in $dest"
