#!/usr/bin/env bash
# The main job on built-in defaults: provision MuJoCo and EGL, build, check the
# installation, then run the whole pipeline (collect demos -> train CGP, visuotactile DP and
# visuomotor DP -> evaluate in closed loop -> compare) as a quick SMOKE RUN on one task, and
# print the table and where its chart and rerun recording are.
#
#   scripts/quickstart.sh                 # box-flip, quick preset
#   TASK=egg scripts/quickstart.sh        # another task
#   PRESET=cpu scripts/quickstart.sh      # the cpu recipe (hours; rerun to resume)
#
# A rerun resumes where a stopped one left off.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
task="${TASK:-box-flip}"
preset="${PRESET:-quick}"
scripts/setup.sh
cargo build --release --locked
bin="${CARGO_TARGET_DIR:-target}/release/cgp"
"$bin" doctor
out="out/pipeline-${task}-${preset}"
# prints the success table at the end, and where the Markdown table, the PNG charts and
# the .rrd recording are
"$bin" pipeline --task "$task" --preset "$preset" --out "$out" --resume
