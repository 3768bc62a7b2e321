"""Padded array sizes, so that compiled programs see a few shapes only (no recompile per call)."""

from __future__ import annotations

import math


def bucket(n: int, lo: int) -> int:
    """The smallest power of two >= ``n`` and >= ``lo``: the padded length of ``n`` items."""
    return max(lo, 1 << math.ceil(math.log2(max(n, 1))))
