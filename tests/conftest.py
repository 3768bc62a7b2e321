"""Shared test settings: float64, the persistent compile cache, a headless backend."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import hypothesis  # noqa: E402

import jtongue  # noqa: E402

jtongue.configure()  # float64 and the persistent compilation cache

hypothesis.settings.register_profile(
    "jtongue", deadline=None, max_examples=25, derandomize=True, print_blob=True
)
hypothesis.settings.load_profile("jtongue")
