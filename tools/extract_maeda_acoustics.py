"""Reference acoustics of Maeda's articulatory model: area functions and formants from maedeep.

For random parameter vectors (seed fixed) and for the 40 + 1 committed Maeda shapes
(``data_synthetic/maeda/params.csv``) this script asks the PyPI package ``maedeep`` 0.1.3 for

* the area function (``parametric._forwardmapping.articulatory_to_area``: the contours of
  ``vector_to_contours``, the sagittal widths of each grid section turned into areas by
  ``1.4 alpha w**beta`` and the lip tube, resampled to 40 equal tubes glottis -> lips),
* its formants F1-F4 (``area_to_formant``: maedeep's chain-matrix transfer function on
  0-5000 Hz every 50 Hz, then ESPRIT on the impulse response) and
* the transfer function's magnitude on that grid (``area_to_transfer_function``),

and writes them into ``data_synthetic/maeda/acoustics.json`` with the grid-line points of each
committed shape (the tongue and wall points maedeep's area function starts from, in the jtongue
frame) and its lip opening.  It is run by hand with an interpreter that has maedeep (see
``tools/extract_maeda.py``), never by the tests: they read the JSON::

    /path/to/venv/bin/python tools/extract_maeda_acoustics.py
    /path/to/venv/bin/python tools/extract_maeda_acoustics.py --held-out

``--held-out`` writes a second, larger set from another seed (:data:`HELD_OUT_SEED`,
:data:`HELD_OUT_COUNT` draws) into ``data_synthetic/maeda/acoustics_heldout.json``: the
parameter vector, the area function (5 significant digits), the one section length of the 40
equal tubes and the formants of each, nothing else, to keep the file small.  The tests check
the tube on it as on the first set, but nothing was tuned on it.

``maedeep.parametric/__init__`` imports TensorFlow, so the package ``maedeep.parametric`` is
registered as an empty namespace and only ``_forwardmapping`` (with ``modeltools``) is loaded.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import types
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SEED = 1
COUNT = 60
#: Random vectors: jaw and tongue uniform within +-2 std, lips and larynx within +-1.5 std (a
#: wider lip range closes the lips: maedeep's lip height is clipped at 0, its area function
#: then has a closed section and its formants are 0).
HALF_RANGE = np.array([2.0, 2.0, 2.0, 2.0, 1.5, 1.5, 1.5])
#: The held-out set: another seed, more draws, the same ranges.
HELD_OUT_SEED = 2026
HELD_OUT_COUNT = 600


def load_forwardmapping():
    """maedeep's ``parametric._forwardmapping`` without running ``parametric/__init__``."""
    import maedeep

    folder = Path(maedeep.__file__).parent / "parametric"
    pkg = types.ModuleType("maedeep.parametric")
    pkg.__path__ = [str(folder)]
    sys.modules["maedeep.parametric"] = pkg
    from maedeep.parametric import _forwardmapping

    return _forwardmapping


def committed_params() -> tuple[list[str], np.ndarray]:
    with open(REPO / "data_synthetic" / "maeda" / "params.csv") as f:
        rows = list(csv.reader(f))
    names = [r[0] for r in rows[1:]]
    return names, np.array([[float(v) for v in r[1:]] for r in rows[1:]])


def to_mm(xy: np.ndarray, model: dict) -> np.ndarray:
    """Maeda grid units -> jtongue mm (the frame of ``tools/extract_maeda.py``: 5 mm/unit)."""
    sp = model["semi-polar coordinates"]
    inc = model["lips"]["statistics"]["upper lip"]
    origin = np.array([inc["x"] + sp["origin"]["x"], inc["y"] + sp["origin"]["y"]])
    d = np.asarray(xy, dtype=float) - origin
    return np.column_stack([-d[:, 0], d[:, 1]]) * 10.0 * sp["map coeff"]


def case(fm, model: dict, p: np.ndarray, geometry: bool) -> dict:
    """One parameter vector's area function, formants and transfer function."""
    af = fm.articulatory_to_area(p.reshape(-1, 1), model)
    area = af.area[:, 0].copy()
    length = af.length[:, 0].copy()
    formants = fm.area_to_formant(af.copy())[:, 0]
    tf, _ = fm.area_to_transfer_function(af.copy())
    out = {
        "params": [round(float(v), 4) for v in p],
        "area_mm2": [round(float(a) * 1e6, 6) for a in area],
        "length_mm": [round(float(v) * 1e3, 6) for v in length],
        "formants_hz": [round(float(f), 3) for f in formants],
        "tf_abs": [float(f"{abs(complex(h)):.6g}") for h in np.ravel(tf)],
    }
    if geometry:
        contour = fm.articulatory_to_contour(p.reshape(-1, 1), model)[0]
        low_x, low_y, up_x, up_y = (np.asarray(a, dtype=float) for a in contour.contours)
        lip_h, lip_w = contour.lips
        sp = model["semi-polar coordinates"]
        c_cm = sp["size correction"] * sp["map coeff"]
        out["interior_mm"] = np.round(to_mm(np.column_stack([low_x, low_y]), model), 4).tolist()
        out["exterior_mm"] = np.round(to_mm(np.column_stack([up_x, up_y]), model), 4).tolist()
        # lip opening area and lip tube length as maedeep's contour_to_area_function makes
        # them (cm -> mm, with the size correction)
        out["lip_area_mm2"] = round(float(np.pi * lip_h * lip_w * c_cm ** 2 * 100), 6)
        out["lip_length_mm"] = round(float(max(0.01, 0.5 * (low_x[-2] - low_x[-1]) * c_cm)) * 10,
                                     6)
    return out


def held_out(fm, model: dict, out: Path) -> None:
    """The held-out set: compact cases (areas to 5 significant digits, one section length)."""
    from importlib.metadata import version

    rng = np.random.default_rng(HELD_OUT_SEED)
    draws = rng.uniform(-1.0, 1.0, (HELD_OUT_COUNT, 7)) * HALF_RANGE
    cases, closed = [], 0
    for p in draws:
        af = fm.articulatory_to_area(p.reshape(-1, 1), model)
        area, length = af.area[:, 0] * 1e6, af.length[:, 0] * 1e3
        formants = fm.area_to_formant(af.copy())[:, 0]
        if not np.all(formants[:3] > 0):
            closed += 1
            continue
        assert np.ptp(length) <= 1e-9 * length[0]  # 40 equal tubes
        cases.append({
            "params": [round(float(v), 4) for v in p],
            "area_mm2": [float(f"{a:.5g}") for a in area],
            "section_mm": round(float(length[0]), 6),
            "formants_hz": [round(float(f), 2) for f in formants],
        })
    doc = {
        "source": f"maedeep {version('maedeep')} (parametric._forwardmapping)",
        "seed": HELD_OUT_SEED, "drawn": HELD_OUT_COUNT, "closed_dropped": closed,
        "half_range_std": HALF_RANGE.tolist(),
        "random": cases,
    }
    out.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    print(f"wrote {len(cases)} held-out cases ({closed} closed, dropped) to {out}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None,
                    help="output JSON (default data_synthetic/maeda/acoustics.json, or "
                         "acoustics_heldout.json with --held-out)")
    ap.add_argument("--held-out", action="store_true",
                    help="write the larger held-out set of another seed instead")
    args = ap.parse_args(argv)
    from importlib.metadata import version

    fm = load_forwardmapping()
    model = fm.check_model(None)
    folder = REPO / "data_synthetic" / "maeda"
    if args.held_out:
        held_out(fm, model, args.out or folder / "acoustics_heldout.json")
        return
    args.out = args.out or folder / "acoustics.json"
    rng = np.random.default_rng(SEED)
    draws = rng.uniform(-1.0, 1.0, (COUNT, 7)) * HALF_RANGE
    random_cases, closed = [], 0
    for p in draws:
        c = case(fm, model, p, geometry=False)
        if not np.all(np.asarray(c["formants_hz"][:3]) > 0):
            closed += 1  # a closed section: maedeep returns no formants
            continue
        random_cases.append(c)
    names, params = committed_params()
    shapes = {}
    for name, p in zip(names, params, strict=True):
        shapes[name] = case(fm, model, p, geometry=True)
    sp = model["semi-polar coordinates"]
    doc = {
        "source": f"maedeep {version('maedeep')} (parametric._forwardmapping)",
        "seed": SEED, "drawn": COUNT, "closed_dropped": closed,
        "half_range_std": HALF_RANGE.tolist(),
        "size_correction": sp["size correction"], "map_coeff_cm": sp["map coeff"],
        "tf_freq_hz": {"start": 0.0, "stop": 5000.0, "step": 50.0},
        "random": random_cases,
        "shapes": shapes,
    }
    args.out.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    print(f"wrote {len(random_cases)} random cases ({closed} closed, dropped) and "
          f"{len(shapes)} shapes to {args.out}")


if __name__ == "__main__":
    main()
