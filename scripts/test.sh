#!/usr/bin/env bash
# The whole test suite: provisions what it needs (idempotent), then runs every test of
# every workspace crate in release mode (the tests step physics).
# CI runs exactly this script (.ci/run).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
scripts/setup.sh
cargo test --release --workspace --locked "$@"
# With the MuJoCo folder really removed, `cgp doctor` fails with the actionable message.
scripts/check-missing-mujoco.sh
