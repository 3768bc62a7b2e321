"""Helpers of the glTF tests: accessor data read from a GLB, and the Khronos validator run
through node (skipped when node or the npm package gltf-validator is missing)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest

ROOT = Path(__file__).resolve().parents[1]
VALIDATE_JS = ROOT / "tests" / "gltf_validate.js"


def validator_available() -> bool:
    return shutil.which("node") is not None and \
        (ROOT / "node_modules" / "gltf-validator" / "package.json").is_file()


needs_validator = pytest.mark.skipif(
    not validator_available(),
    reason="node or the npm package gltf-validator is missing (make test runs npm ci)")


def validate(*paths: Path) -> list[dict]:
    """The Khronos validator's report of each file (errors, warnings, messages)."""
    out = subprocess.run(["node", str(VALIDATE_JS), *map(str, paths)], cwd=ROOT,
                         capture_output=True, text=True, timeout=120, check=True)
    return [json.loads(line) for line in out.stdout.splitlines()]


def accessor(g: pygltflib.GLTF2, index: int) -> np.ndarray:
    """An accessor's data as float32/uint32 rows, read from the GLB's binary chunk."""
    acc = g.accessors[index]
    view = g.bufferViews[acc.bufferView]
    dtype = {5126: np.float32, 5125: np.uint32}[acc.componentType]
    width = {"SCALAR": 1, "VEC3": 3}[acc.type]
    blob = g.binary_blob()
    start = view.byteOffset + (acc.byteOffset or 0)
    a = np.frombuffer(blob, dtype=dtype, count=acc.count * width, offset=start)
    return a.reshape(acc.count, width) if width > 1 else a
