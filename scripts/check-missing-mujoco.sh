#!/usr/bin/env bash
# Scripted acceptance check: with the MuJoCo library folder really removed, the built
# `cgp doctor` must fail with the actionable message (and the folder is put back).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bin="${CARGO_TARGET_DIR:-target}/release/cgp"
[ -x "$bin" ] || { echo "check-missing-mujoco: $bin not built" >&2; exit 1; }
unset CGP_MUJOCO_DIR
lib_dir=$("$bin" doctor | sed -n 's/^mujoco .*(from \(.*\))$/\1/p')
[ -n "$lib_dir" ] || { echo "check-missing-mujoco: doctor did not report the library folder" >&2; exit 1; }
mujoco_dir=$(dirname "$lib_dir")
moved="$mujoco_dir.moved-by-check"
mv "$mujoco_dir" "$moved"
trap 'mv "$moved" "$mujoco_dir"' EXIT
set +e
out=$("$bin" doctor 2>&1); rc=$?
set -e
if [ "$rc" -ne 0 ] && grep -q "scripts/setup.sh" <<<"$out"; then
  echo "check-missing-mujoco: ok (exit $rc): $(head -n1 <<<"$out")"
else
  echo "check-missing-mujoco: FAILED: exit $rc, output:" >&2; echo "$out" >&2; exit 1
fi
