#!/usr/bin/env bash
# The main job on built-in defaults: provision MuJoCo and EGL, build, check the
# installation, and run a short headless simulation.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
scripts/setup.sh
cargo build --release --locked
target/release/cgp doctor
target/release/cgp demo --png out/demo.png
