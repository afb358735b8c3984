#!/usr/bin/env bash
# The main job on built-in defaults: provision MuJoCo and EGL, build, check the
# installation, and run a short headless simulation.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
scripts/setup.sh
cargo build --release --locked
bin="${CARGO_TARGET_DIR:-target}/release/cgp"
"$bin" doctor
"$bin" demo --png out/demo.png
