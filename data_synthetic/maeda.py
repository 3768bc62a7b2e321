"""A real speaker: tongue contours and the vocal-tract wall of Maeda's articulatory model.

Maeda's linear model is a factor analysis of X-ray cineradiography of a French speaker.  The
committed set under ``data_synthetic/maeda/`` holds 40 random configurations (jaw and the three
tongue parameters uniform within +-2 std, seed 0) and the model's mean shape (``"neutral"``),
extracted from the package ``maedeep`` by ``tools/extract_maeda.py``; ``maeda/README.md``
gives the provenance, the frame conversion and what each file holds.  Reading it needs no
``maedeep``.

Everything is in the jtongue frame: mm, x anterior, y superior, origin at the upper incisal
edge.  Contours are the tongue's midsagittal upper surface from the vallecula to the tip
(root -> tip, one point per grid line of the model, about 5 mm apart); the wall runs from the
lower pharynx (posterior) over the velum and the hard palate to the incisal edge (0, 0).
"""

from __future__ import annotations

import csv
import os
from importlib import resources
from pathlib import Path

import numpy as np

from jtongue import InputError

#: The seven Maeda parameters in maedeep's order (units: standard deviations): JW, TP, TS, TT,
#: LH, LP, LY.
PARAM_NAMES = ("jaw", "tongue_body", "tongue_dorsum", "tongue_apex", "lip_height",
               "lip_protrusion", "larynx")


def maeda_dir() -> Path:
    """The folder of the committed Maeda set (CSVs and README)."""
    return Path(str(resources.files("data_synthetic").joinpath("maeda")))


def _read_rows(path: Path) -> list[list[str]]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(f"cannot read the Maeda file {path}: {exc.strerror or exc}") from exc
    rows = [r for r in csv.reader(text.splitlines()) if r]
    if len(rows) < 2:
        raise InputError(f"{path}: expected a header and data rows, got {len(rows)} line(s)")
    return rows


def read_xy(path: str | os.PathLike) -> np.ndarray:
    """An ``x_mm,y_mm`` CSV as an (N, 2) float array.

    Raises
    ------
    InputError
        The file cannot be read, its header is not ``x_mm,y_mm``, or a value is not a finite
        number.
    """
    path = Path(path)
    rows = _read_rows(path)
    if [h.strip().lower() for h in rows[0]] != ["x_mm", "y_mm"]:
        raise InputError(f"{path}: expected the header x_mm,y_mm, got {','.join(rows[0])}")
    try:
        xy = np.array([[float(v) for v in r] for r in rows[1:]], dtype=np.float64)
    except ValueError as exc:
        raise InputError(f"{path}: a value is not a number ({exc})") from exc
    if xy.ndim != 2 or xy.shape[1] != 2 or not np.all(np.isfinite(xy)):
        raise InputError(f"{path}: every row must hold two finite numbers x_mm,y_mm")
    return xy


def params() -> dict[str, np.ndarray]:
    """The Maeda 7-vector of every shape (``name -> (7,)``, in :data:`PARAM_NAMES` order), in
    the order of ``params.csv``."""
    path = maeda_dir() / "params.csv"
    rows = _read_rows(path)
    if [h.strip() for h in rows[0]] != ["name", *PARAM_NAMES]:
        raise InputError(f"{path}: expected the header name,{','.join(PARAM_NAMES)}, got "
                         f"{','.join(rows[0])}")
    out: dict[str, np.ndarray] = {}
    for lineno, row in enumerate(rows[1:], start=2):
        try:
            vec = np.array([float(v) for v in row[1:]], dtype=np.float64)
        except ValueError as exc:
            raise InputError(f"{path}, line {lineno}: {exc}") from exc
        if vec.shape != (len(PARAM_NAMES),):
            raise InputError(f"{path}, line {lineno}: expected {len(PARAM_NAMES)} values, got "
                             f"{len(vec)}")
        out[row[0]] = vec
    return out


def names() -> list[str]:
    """The shape names (``shape_00`` ... ``shape_39``, ``neutral``), in ``params.csv`` order."""
    return list(params())


def contour(name: str) -> np.ndarray:
    """One tongue contour, (N, 2) mm, root -> tip."""
    if name not in names():
        raise InputError(f"no Maeda shape {name!r}; the set has {', '.join(names())}")
    return read_xy(maeda_dir() / f"{name}.csv")


def contours() -> dict[str, np.ndarray]:
    """Every tongue contour: ``name -> (N, 2)`` mm, root -> tip, in :func:`names` order."""
    return {name: read_xy(maeda_dir() / f"{name}.csv") for name in names()}


def wall() -> np.ndarray:
    """The fixed outer wall, (M, 2) mm, posterior-inferior pharynx first, the upper incisal
    edge (0, 0) last."""
    return read_xy(maeda_dir() / "wall.csv")
