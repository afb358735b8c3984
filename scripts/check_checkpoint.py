#!/usr/bin/env python3
"""Open cgp checkpoint weights with Python's `safetensors` package and list them.

Usage: python3 scripts/check_checkpoint.py CKPT.safetensors [MORE.safetensors ...]

For each file: prints the metadata, then every tensor's name, shape and dtype, reads every
tensor in full (numpy), and checks that all values are finite. Exits 1 on any problem.
Needs safetensors + numpy: scripts/setup.sh installs them into .pydeps.
"""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".pydeps"))

import numpy as np
from safetensors import safe_open


def check(path):
    problems = []
    with safe_open(path, framework="numpy") as f:
        print(f"{path}")
        for key, value in sorted((f.metadata() or {}).items()):
            print(f"  metadata {key} = {value}")
        names = sorted(f.keys())
        total = 0
        for name in names:
            tensor = f.get_tensor(name)
            total += tensor.size
            print(f"  {name}  shape={list(tensor.shape)}  dtype={tensor.dtype}")
            if np.issubdtype(tensor.dtype, np.floating) and not np.all(np.isfinite(tensor)):
                problems.append(f"{name}: non-finite values")
        print(f"  {len(names)} tensors, {total} values")
    return problems


def main(argv):
    if len(argv) < 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    failed = False
    for path in argv[1:]:
        try:
            problems = check(path)
        except Exception as e:  # a corrupt file: name it and go on
            problems = [f"cannot open: {e}"]
        for p in problems:
            print(f"ERROR {path}: {p}", file=sys.stderr)
        failed = failed or bool(problems)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
