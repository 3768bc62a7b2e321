"""Exports shipped with the package: ``python -m fitting._ship [CONTOUR.csv ...]``.

Writes the exported (traced, not compiled) one-contour fit programs that ``jtongue fit
CONTOUR`` uses with its default options into ``fitting/programs/`` (:data:`fitting._cache.SHIPPED`),
so that the first ``jtongue fit`` on a fresh install does not trace the solver in Python (about
a third of its time once XLA compiles it the quick way).  XLA still compiles it on the machine:
compiled code is not portable.  A shipped file is named by a digest of its key, the sources it
is traced from and the jax and optimistix versions, so it is used only while all of them match:
run this again when they change (before a release).
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from . import _cache
from ._api import fit_contour
from .io import read_contour

#: What a first run fits: the Maeda neutral contour of the synthetic data.
DEFAULT_CONTOURS = (Path(__file__).resolve().parent.parent / "data_synthetic" / "maeda"
                    / "neutral.csv",)


def ship(contours=DEFAULT_CONTOURS, folder: Path = _cache.SHIPPED) -> list[Path]:
    """Fit ``contours`` as ``jtongue fit`` does (default options) and write the exports of the
    programs used into ``folder``, replacing the files there; returns the files written."""
    _cache._used.clear()
    for c in contours:
        for points in read_contour(c).values():
            fit_contour(points)
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("*.jaxexport"):
        old.unlink()
    written = []
    for path in sorted(_cache._used):
        if path.exists():
            shutil.copyfile(path, folder / path.name)
            written.append(folder / path.name)
    return written


if __name__ == "__main__":
    import jtongue

    jtongue.configure()
    for f in ship([Path(a) for a in sys.argv[1:]] or DEFAULT_CONTOURS):
        print(f"wrote {f} ({f.stat().st_size / 1e3:.0f} kB)")
