#!/usr/bin/env bash
# Provision what cgp needs to build and run, idempotently:
#   1. MuJoCo 3.17.0, from the PyPI wheel (downloaded with pip, never installed into your
#      Python), checked against a pinned sha256 and unpacked into .mujoco/ (git-ignored):
#        .mujoco/lib/libmujoco.so.3.17.0, .mujoco/lib/libmujoco.so -> libmujoco.so.3.17.0
#        .mujoco/plugin/*.so            (MuJoCo's first-party plugin libraries)
#   2. The Debian packages for offscreen EGL rendering on CPU (Mesa). As root they are
#      installed when missing; otherwise the exact apt-get line is printed.
#   3. The Python packages of the dataset/checkpoint check scripts (scripts/check_*.py),
#      pinned, installed with `pip install --target .pydeps` (git-ignored): your Python's
#      own site-packages are untouched; the scripts add .pydeps to their path.
# A second run downloads nothing and says so.
set -euo pipefail

MUJOCO_VERSION=3.17.0
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
dest="${CGP_MUJOCO_DIR:-$repo/.mujoco}"
cache="$dest/cache"

say() { printf 'setup: %s\n' "$*"; }
die() { printf 'setup: error: %s\n' "$*" >&2; exit 1; }

# The wheel is pinned by platform and Python tag, so its hash is the same whatever Python
# runs pip; only libmujoco and the plugins are used, never the Python bindings.
case "$(uname -s)-$(uname -m)" in
  Linux-x86_64)
    platform=manylinux_2_28_x86_64
    wheel=mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl
    sha256=d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874 ;;
  Linux-aarch64)
    platform=manylinux_2_28_aarch64
    wheel=mujoco-3.17.0-cp311-cp311-manylinux_2_27_aarch64.manylinux_2_28_aarch64.whl
    sha256=91a70ed9979c383ff1f5c03f25cc2e1280a8254c1a8e558d5dd7f4184f01efc9 ;;
  *) die "unsupported platform $(uname -s)-$(uname -m): cgp supports Linux x86_64 and aarch64" ;;
esac

py=$(command -v python3 || true)
[ -n "$py" ] || die "python3 is required (only to run pip download); install python3 and python3-pip"

sha_of() { "$py" -c 'import hashlib,sys; print(hashlib.sha256(open(sys.argv[1],"rb").read()).hexdigest())' "$1"; }

install_mujoco() {
  local lib="$dest/lib/libmujoco.so.$MUJOCO_VERSION" stamp="$dest/lib/.wheel-sha256"
  if [ -f "$lib" ] && [ -L "$dest/lib/libmujoco.so" ] && [ "$(cat "$stamp" 2>/dev/null)" = "$sha256" ]; then
    say "MuJoCo $MUJOCO_VERSION already installed in $dest (nothing downloaded)"
    return
  fi
  mkdir -p "$cache"
  if [ -f "$cache/$wheel" ] && [ "$(sha_of "$cache/$wheel")" = "$sha256" ]; then
    say "using the cached wheel $cache/$wheel (nothing downloaded)"
  else
    rm -f "$cache/$wheel"
    say "downloading $wheel from PyPI (pip download only; nothing is installed)"
    "$py" -m pip download --quiet --no-deps --only-binary=:all: \
      --python-version 3.11 --implementation cp --abi cp311 --platform "$platform" \
      --dest "$cache" "mujoco==$MUJOCO_VERSION" \
      || die "pip download of mujoco==$MUJOCO_VERSION failed (is pip installed and PyPI reachable?)"
    [ -f "$cache/$wheel" ] || die "pip did not produce $cache/$wheel"
    local got; got=$(sha_of "$cache/$wheel")
    if [ "$got" != "$sha256" ]; then
      rm -f "$cache/$wheel"
      die "sha256 mismatch for $wheel: expected $sha256, got $got (file removed)"
    fi
    say "sha256 ok ($sha256)"
  fi
  rm -rf "$dest/lib" "$dest/plugin"
  mkdir -p "$dest/lib" "$dest/plugin"
  "$py" - "$cache/$wheel" "$dest" "$MUJOCO_VERSION" <<'PY'
import os, sys, zipfile
wheel, dest, version = sys.argv[1:4]
with zipfile.ZipFile(wheel) as zf:
    for name in zf.namelist():
        base = os.path.basename(name)
        if name == f"mujoco/libmujoco.so.{version}":
            out = os.path.join(dest, "lib", base)
        elif name.startswith("mujoco/plugin/") and base.endswith(".so"):
            out = os.path.join(dest, "plugin", base)
        else:
            continue
        with zf.open(name) as src, open(out, "wb") as dst:
            dst.write(src.read())
        os.chmod(out, 0o755)
PY
  ln -sf "libmujoco.so.$MUJOCO_VERSION" "$dest/lib/libmujoco.so"
  echo "$sha256" > "$stamp"
  say "installed MuJoCo $MUJOCO_VERSION into $dest ($(ls "$dest/plugin" | wc -l) plugin libraries)"
}

install_egl() {
  local pkgs=(libegl1 libegl-mesa0 libgl1-mesa-dri) missing=()
  if ! command -v dpkg-query >/dev/null; then
    say "not a Debian-based system: make sure EGL and Mesa's software OpenGL are installed for offscreen rendering"
    return
  fi
  for p in "${pkgs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    say "EGL rendering packages present (${pkgs[*]})"
  elif [ "$(id -u)" -eq 0 ]; then
    say "installing ${missing[*]}"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null \
      || die "apt-get install ${missing[*]} failed"
  else
    say "offscreen rendering needs: sudo apt-get install -y ${missing[*]}"
  fi
}

# Pinned packages for scripts/check_*.py (and their tests).
# pyarrow, PyAV and Pillow read the LeRobot export (parquet tables, H.264 videos, PNG
# images) without torch.
PY_CHECK_PACKAGES=("zarr==3.1.6" "numcodecs==0.16.6" "numpy==2.4.6" "safetensors==0.8.0" "pyarrow==26.0.1" "av==15.1.0" "pillow==13.0.0")

# Installs the pinned packages "$@" (after DIR and FOR) into the repo-local folder DIR,
# unless its stamp says they are there; FOR says what they serve.
install_pydeps() {
  local dir="$1" for="$2"; shift 2
  local pydeps="$repo/$dir" stamp="$repo/$dir/.cgp-packages" want="$*"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    say "$for packages present in $dir ($want; nothing downloaded)"
    return
  fi
  say "installing $want into $dir for $for (your Python is untouched)"
  rm -rf "$pydeps"
  "$py" -m pip install --quiet --disable-pip-version-check --no-warn-script-location --root-user-action=ignore \
    --target "$pydeps" "$@" \
    || die "pip install --target $dir $* failed (is PyPI reachable?)"
  echo "$want" > "$stamp"
}

# zarr 2 for scripts/check_export.py, as diffusion_policy pins it (a folder of its own:
# zarr 2 and zarr 3 cannot share one).
PY_ZARR2_PACKAGES=("zarr==2.18.7" "numcodecs==0.15.1" "numpy==2.4.6")

install_mujoco
install_egl
install_pydeps .pydeps "scripts/check_*.py" "${PY_CHECK_PACKAGES[@]}"
install_pydeps .pydeps-zarr2 "scripts/check_export.py (zarr 2)" "${PY_ZARR2_PACKAGES[@]}"
command -v cargo >/dev/null || say "cargo not found: install Rust with rustup (https://rustup.rs), toolchain >= 1.95"
say "done"
