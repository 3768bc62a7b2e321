"""Fit the jtongue model to every committed Maeda tongue contour, with Maeda's wall as the palate.

Writes ``data_synthetic/maeda/fitted.json``: the fitted :class:`~jtongue.ShapeParams` of each
shape (``ShapeParams.to_dict``) and the fit's two-sided RMS.  The whole-chain acoustics check
(``tests/test_acoustics.py``: jtongue's area function of the fitted tongue against maedeep's
formants of the same Maeda vector) reads it, so the test needs no fitting.  Run by hand with the
project's environment::

    python tools/fit_maeda_shapes.py
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jtongue
from data_synthetic import maeda
from fitting import fit_contours

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "data_synthetic" / "maeda" / "fitted.json")
    args = ap.parse_args(argv)
    jtongue.configure()
    palate = jtongue.Palate.from_contour(maeda.wall())
    contours = maeda.contours()
    names = list(contours)
    results = fit_contours([contours[n] for n in names], palate=palate)
    doc = {"fitted_with": "fitting.fit_contours(contour, palate=Palate.from_contour(wall))",
           "shapes": {n: {"params": r.params.to_dict(), "rms_mm": round(float(r.rms_mm), 4),
                          "converged": bool(r.converged)}
                      for n, r in zip(names, results, strict=True)}}
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    rms = [float(r.rms_mm) for r in results]
    print(f"wrote {len(names)} fits to {args.out}; rms {min(rms):.2f}-{max(rms):.2f} mm")


if __name__ == "__main__":
    main()
