"""The one error type for bad input, and the checks that raise it."""

from __future__ import annotations

import math
from typing import Any


class InputError(ValueError):
    """Bad user input; the message names the field or file and what is wrong.

    A :class:`ValueError` subclass, so ``except ValueError`` still catches it.  The ``jtongue``
    command prints exactly this error as one line and exits with code 2; any other exception
    is a bug and keeps its traceback.
    """


def check_positive(name: str, value: Any) -> float:
    """``value`` as a float, or :class:`InputError` naming ``name`` unless finite and > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{name} must be a positive finite number, got {value!r}")
    return v
