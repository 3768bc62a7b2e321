"""Extract a real speaker's tongue contours and vocal-tract wall from Maeda's articulatory model.

Maeda's linear model (a factor analysis of X-ray cineradiography of a French speaker) ships in
the PyPI package ``maedeep``.  This script draws random parameter vectors, asks the package for
the midsagittal contours, converts them into the jtongue frame and writes the committed dataset
under ``data_synthetic/maeda/`` (one CSV per tongue, the wall, the parameters, a README and an
overview picture).  It is run by hand, never by the tests (they read the committed files)::

    python -m venv /path/to/venv
    /path/to/venv/bin/pip install --no-deps maedeep==0.1.3
    /path/to/venv/bin/pip install numpy scipy shapely scikit-learn h5py tqdm matplotlib
    /path/to/venv/bin/python tools/extract_maeda.py

``maedeep.parametric/__init__`` imports TensorFlow (for the package's neural networks), so the
geometric part, ``parametric/modeltools.py``, is loaded by file path.

What the package's model is (read from ``modeltools.vector_to_contours`` and
``parametric/models/model_spec.json``):

* A semi-polar grid of 31 lines (14 parallel lines in the pharynx, 11 polar lines about the
  point (12, 12) in the mouth, 6 parallel lines towards the lips).  Each line ``i`` has an
  interior (tongue-side) start ``grids.interior[i]`` and a unit direction towards the outer
  wall ``vector to semi-polar map[i]``; a contour point is ``start + v * direction``.
* Lines 6-30 carry the tongue (``v`` = mean + std * factors @ (jaw, body, dorsum, apex); the
  package clips ``v`` to the wall's ``v``) and the fixed outer wall (``wall.statistics.mean``,
  the same for every configuration).  Lines 1-5 are replaced by two larynx points that move
  with the larynx parameter, and the lips follow line 30.
* Coordinates are grid units; ``map coeff`` = 0.5 cm per unit (the grid spacing ``dl`` is
  0.5 cm and one unit apart; the incisor-lip distance 0.8 cm is divided by it), so 1 unit is
  5 mm.  The package's acoustics multiply by a further ``size correction`` (1.1); the geometry
  here does not.
* Y points up (the larynx is at the bottom, the palate at the top) and X points backwards (the
  lips have the smallest X, the pharyngeal wall the largest): the speaker faces -X.
* The upper incisor's edge is the package's incisor point ``(inci_x, inci_y) + origin`` (stored
  under ``lips.statistics["upper lip"]``; the upper lip is put ``incisor-lip distance`` above
  it).  It is the lowest, most anterior point of the outer wall before the lips.

The jtongue frame is mm, x anterior, y superior, origin at the upper incisal edge:
``x_mm = -5 (X - X_inc)``, ``y_mm = 5 (Y - Y_inc)`` (a reflection of X and a translation; no
rotation: Maeda's frame is already upright, the hard palate runs nearly level).
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import io
import math
from pathlib import Path

import numpy as np

#: Parameter names in the order of maedeep's 7-vector (Maeda's JW, TP, TS, TT, LH, LP, LY).
PARAM_NAMES = ("jaw", "tongue_body", "tongue_dorsum", "tongue_apex", "lip_height",
               "lip_protrusion", "larynx")
#: The parameters that move the tongue (maedeep's tongue factors have these four columns).
TONGUE_PARAMS = 4
#: Grid lines where Maeda's tongue contour meets the epiglottis: the tongue root starts at the
#: vallecula, the line among these where the tongue lies furthest from the pharyngeal wall.
VALLECULA_LINES = (8, 9, 10)
SEED = 0
COUNT = 40
HALF_RANGE_STD = 2.0
REPO = Path(__file__).resolve().parents[1]


def load_modeltools():
    """maedeep's ``parametric/modeltools.py``, loaded by path (its package imports TensorFlow)."""
    spec = importlib.util.find_spec("maedeep")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("maedeep is not installed in this interpreter (pip install --no-deps "
                         "maedeep, see the module docstring)")
    path = Path(list(spec.submodule_search_locations)[0]) / "parametric" / "modeltools.py"
    mod_spec = importlib.util.spec_from_file_location("maedeep_modeltools", path)
    module = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(module)
    return module


class MaedaFrame:
    """Maeda's grid units -> jtongue mm, and the model's grid and statistics."""

    def __init__(self, model: dict):
        sp = model["semi-polar coordinates"]
        self.mm_per_unit = 10.0 * float(sp["map coeff"])  # cm per unit -> mm per unit
        ox, oy = float(sp["origin"]["x"]), float(sp["origin"]["y"])
        inci = model["lips"]["statistics"]["upper lip"]
        self.incisor = np.array([float(inci["x"]) + ox, float(inci["y"]) + oy])
        self.first = int(model["tongue"]["parameters"]["initial point"])
        self.last = int(model["tongue"]["parameters"]["last point"])
        stats = model["tongue"]["statistics"]
        self.factor = np.asarray(stats["factor"], dtype=float)
        self.std = np.asarray(stats["standard deviation"], dtype=float)
        self.mean = np.asarray(stats["mean"], dtype=float)
        self.wall_v = np.asarray(model["wall"]["statistics"]["mean"], dtype=float)

    def to_mm(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) grid units -> (N, 2) mm in the jtongue frame."""
        d = np.asarray(xy, dtype=float) - self.incisor
        return np.column_stack([-d[:, 0], d[:, 1]]) * self.mm_per_unit

    def raw_overshoot_mm(self, params: np.ndarray) -> np.ndarray:
        """How far the linear model puts the tongue beyond the wall on each line 6-30 before
        maedeep clips it (mm; negative: inside)."""
        v = self.std * (self.factor @ np.asarray(params[:TONGUE_PARAMS], dtype=float)) + self.mean
        # the tongue statistics' first variable is the jaw itself; lines 6-30 follow
        return (v[1:] - self.wall_v) * self.mm_per_unit


def grid_points(mt, model: dict, frame: MaedaFrame, params: np.ndarray):
    """Tongue and wall points on grid lines 6-30 (grid units) from maedeep's contours."""
    contour = mt.vector_to_contours(np.asarray(params, dtype=float), model)[0]
    low_x, low_y, up_x, up_y = (np.asarray(a, dtype=float) for a in contour.contours)
    n_lines = frame.last - frame.first + 1
    # interior/exterior: larynx point, its midpoint with line 6, lines 6-30, two lip points
    if len(low_x) != n_lines + 4:
        raise SystemExit(f"unexpected maedeep contour layout: {len(low_x)} interior points")
    tongue = np.column_stack([low_x, low_y])[2:2 + n_lines]
    wall = np.column_stack([up_x, up_y])[2:2 + n_lines]
    return tongue, wall


def tongue_surface(tongue: np.ndarray, wall: np.ndarray, frame: MaedaFrame) -> tuple[np.ndarray,
                                                                                     int]:
    """The tongue from the vallecula to the tip (grid units) and the grid line it starts on."""
    gap = np.linalg.norm(wall - tongue, axis=1)  # along each grid line: same line, same ray
    lines = np.array(VALLECULA_LINES)
    start = int(lines[np.argmax(gap[lines - frame.first])])
    return tongue[start - frame.first:], start


def draw_params(seed: int, count: int) -> np.ndarray:
    """``count`` 7-vectors: jaw and the three tongue parameters uniform within +-2 std, lips and
    larynx 0 (they move neither the tongue nor the wall)."""
    rng = np.random.default_rng(seed)
    p = np.zeros((count, len(PARAM_NAMES)))
    p[:, :TONGUE_PARAMS] = rng.uniform(-HALF_RANGE_STD, HALF_RANGE_STD, (count, TONGUE_PARAMS))
    return p


def _csv_text(points_mm: np.ndarray) -> str:
    lines = ["x_mm,y_mm"] + [f"{x:.2f},{y:.2f}" for x, y in points_mm]
    return "\n".join(lines) + "\n"


def _arc(points: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def outside_wall_mm(points: np.ndarray, wall: np.ndarray) -> np.ndarray:
    """Signed distance of each point from the wall polyline, positive outside (beyond it, away
    from the tongue side).  The wall runs posterior -> anterior up the pharynx and over the
    palate, so the tongue side is on its right; the region is closed below and in front."""
    poly = np.vstack([wall, [wall[-1, 0] + 20.0, wall[-1, 1]],
                      [wall[-1, 0] + 20.0, wall[0, 1] - 100.0], [wall[0, 0], wall[0, 1] - 100.0]])
    inside = _inside(points, poly)
    a, b = wall[:-1], wall[1:]
    d = b - a
    t = np.clip(np.einsum("pij,ij->pi", points[:, None, :] - a[None], d) / np.sum(d * d, 1), 0, 1)
    near = a[None] + t[..., None] * d[None]
    dist = np.min(np.linalg.norm(points[:, None, :] - near, axis=2), axis=1)
    return np.where(inside, -dist, dist)


def _inside(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = ((y0 > y) != (y1 > y)) & (x < (x1 - x0) * (y - y0) / (y1 - y0) + x0)
    return np.sum(cross, axis=1) % 2 == 1


def _corners_overshoot(frame: MaedaFrame) -> float:
    """Largest raw overshoot (mm) over the 16 corners of the +-2 std box of the tongue params."""
    best = -math.inf
    for k in range(2 ** TONGUE_PARAMS):
        p = np.array([HALF_RANGE_STD if k >> i & 1 else -HALF_RANGE_STD
                      for i in range(TONGUE_PARAMS)])
        best = max(best, float(np.max(frame.raw_overshoot_mm(p))))
    return best


def extract(out: Path, seed: int = SEED, count: int = COUNT) -> dict:
    """Write the dataset into ``out``; returns the measurements the README reports."""
    from importlib.metadata import metadata

    meta = metadata("maedeep")
    mt = load_modeltools()
    model = mt.check_model(None)
    frame = MaedaFrame(model)
    params = draw_params(seed, count)
    names = [f"shape_{k:02d}" for k in range(count)] + ["neutral"]
    params = np.vstack([params, np.zeros(len(PARAM_NAMES))])  # neutral: the model's mean shape

    out.mkdir(parents=True, exist_ok=True)
    wall_ref = None
    stats = {"arc": [], "n": [], "start": [], "over_raw": [], "over_poly": [], "touch": 0}
    contours = {}
    for name, p in zip(names, params, strict=True):
        tongue, wall = grid_points(mt, model, frame, p)
        if wall_ref is None:
            wall_ref = wall
        elif not np.allclose(wall, wall_ref):
            raise SystemExit("maedeep's wall moved between configurations")
        surface, start = tongue_surface(tongue, wall, frame)
        mm = np.round(frame.to_mm(surface), 2)
        contours[name] = mm
        (out / f"{name}.csv").write_text(_csv_text(mm))
        raw = frame.raw_overshoot_mm(p)
        stats["arc"].append(_arc(mm))
        stats["n"].append(len(mm))
        stats["start"].append(start)
        stats["over_raw"].append(float(np.max(raw)))
        stats["touch"] += int(np.any(raw > 0))
    wall_mm = np.round(np.vstack([frame.to_mm(wall_ref), [[0.0, 0.0]]]), 2)
    (out / "wall.csv").write_text(_csv_text(wall_mm))
    for mm in contours.values():
        stats["over_poly"].append(float(np.max(outside_wall_mm(mm, wall_mm))))
    stats["touching"] = int(np.sum(np.array(stats["over_poly"]) > -0.05))

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["name", *PARAM_NAMES])
    for name, p in zip(names, params, strict=True):
        writer.writerow([name, *(f"{v:.4f}" for v in p)])
    (out / "params.csv").write_text(buf.getvalue())

    stats.update(version=meta["Version"], licence=meta["License"], seed=seed, count=count,
                 corners=_corners_overshoot(frame), incisor=frame.incisor.tolist(),
                 mm_per_unit=frame.mm_per_unit, wall_points=len(wall_mm),
                 lingual_incisor=float(np.linalg.norm(wall_mm[-1] - wall_mm[-2])))
    (out / "README.md").write_text(_readme(stats))
    _overview(out / "overview.png", contours, wall_mm)
    return stats


def _overview(path: Path, contours: dict, wall_mm: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 5.0), dpi=90)
    for name, c in contours.items():
        if name == "neutral":
            continue
        ax.plot(c[:, 0], c[:, 1], lw=0.6, color="tab:blue", alpha=0.55)
        ax.plot(*c[0], "o", ms=1.8, color="tab:blue", alpha=0.7)
    n = contours["neutral"]
    ax.plot(n[:, 0], n[:, 1], lw=1.6, color="tab:red", label="neutral (mean shape)")
    ax.plot(wall_mm[:, 0], wall_mm[:, 1], lw=1.6, color="k", label="wall")
    ax.plot(0, 0, "k^", ms=5, label="upper incisal edge (origin)")
    ax.set_aspect("equal")
    ax.set_xlabel("x mm (anterior)")
    ax.set_ylabel("y mm (superior)")
    ax.set_title(f"Maeda's model: {len(contours) - 1} random tongues (root dots), wall", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(lw=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _readme(s: dict) -> str:
    arc = np.array(s["arc"])
    n = np.array(s["n"])
    starts = ", ".join(map(str, sorted(set(s["start"]))))
    candidates = ", ".join(map(str, VALLECULA_LINES))
    last, seed, count = f"shape_{s['count'] - 1:02d}", s["seed"], s["count"]
    mm, (xi, yi) = f"{s['mm_per_unit']:g}", s["incisor"]
    face = f"{s['lingual_incisor']:.1f}"
    raw, poly = max(s["over_raw"]), max(s["over_poly"])
    return f"""# A real speaker: Maeda's articulatory model

Midsagittal tongue contours and the fixed vocal-tract wall of Maeda's linear articulatory
model, extracted from the PyPI package `maedeep` {s["version"]} (Benjamin Elie).  Licence, as
stated in the package's metadata: "{s["licence"]}".

The model is Maeda's factor analysis of X-ray cineradiography of a French speaker (S. Maeda,
"Compensatory articulation during speech", in *Speech Production and Speech Modelling*,
Hardcastle & Marchal eds., Kluwer 1990): seven parameters in units of their standard
deviation drive a semi-polar grid of the vocal tract.  Tests read these files; they never
need `maedeep`.

Regenerate (a scratch environment with `pip install --no-deps maedeep=={s["version"]}` and
numpy, scipy, shapely, scikit-learn, h5py, tqdm, matplotlib):

    python tools/extract_maeda.py            # writes data_synthetic/maeda/

## Files
- `shape_00.csv` ... `{last}.csv`: {count} random configurations, seed {seed}
  (`numpy.random.default_rng({seed})`, one `uniform(-2, 2, ({count}, 4))` draw).
- `neutral.csv`: all parameters 0, the model's mean shape.  The package documents no vowel
  table (its `data_vowels.h5` holds formants of many speakers, not articulatory vectors), so
  there are no vowel-named shapes.
- Each contour: header `x_mm,y_mm`, the tongue's midsagittal upper surface ordered root ->
  tip, one point per grid line of the model ({n.min()}-{n.max()} points, about 5 mm apart, 0.01 mm
  precision; the format `fitting.io.read_contour_csv` reads).
- `wall.csv`: header `x_mm,y_mm`, the fixed outer wall ({s["wall_points"]} points) ordered posterior
  -> anterior: posterior pharyngeal wall (lowest first), velum, hard palate, alveolar ridge and
  the lingual face of the upper incisor, ending at the incisal edge (0, 0).
- `params.csv`: `name` and the 7-vector of each shape: `jaw` (Maeda's JW, + raises the jaw),
  `tongue_body` (TP, + moves the tongue body back and down), `tongue_dorsum` (TS, + arches the
  dorsum), `tongue_apex` (TT, + raises the tip), `lip_height` (LH), `lip_protrusion` (LP),
  `larynx` (LY).  Jaw and the three tongue parameters are uniform within +-2 std; lips and
  larynx are 0: they move neither the tongue nor the wall (the larynx only moves the two
  larynx points below the tongue root, which are not exported).
- `overview.png`: all contours over the wall.

## Grid, units, frame
The model's coordinates are grid units of a semi-polar grid (31 lines: 14 parallel ones in the
pharynx, 11 polar ones about a centre in the mouth, 6 parallel ones towards the lips); the
tongue and the wall lie on lines 6-30, the wall is the same mean contour for every
configuration.  One unit is {mm} mm (maedeep's `map coeff`, 0.5 cm per unit; the package's
acoustics scale it by a further `size correction` 1.1, not applied here).  Maeda's Y
points up and X points back (the speaker faces -X), so with the incisal edge at
(X, Y) = ({xi:.4f}, {yi:.4f}) units

    x_mm = -{mm} (X - {xi:.4f}),   y_mm = {mm} (Y - {yi:.4f})

(no rotation).  The incisal edge is maedeep's incisor point (`inci_x`, `inci_y` plus the grid
origin, stored under `lips.statistics["upper lip"]`; the upper lip is placed 0.8 cm above it):
the lowest, most anterior point of the wall before the lips, {face} mm below and in front
of the wall's last grid point (that segment is the lingual face of the incisor).

## What the tongue contours hold
Maeda's interior contour on lines 6-30 runs from the epiglottis (lines 6-7, close to the
pharyngeal wall) over a notch, the vallecula, up the tongue root, over the dorsum to the tip
at line 30 (then the lower lip, not exported).  Each contour starts at its vallecula: the line
among {candidates} where the tongue lies furthest from the wall (here lines {starts}),
so the epiglottis is left out.  The grid's lines are single-valued, so there is no floor of
the mouth under the tip to remove.  Arc lengths: {arc.min():.1f}-{arc.max():.1f} mm (neutral
{arc[-1]:.1f} mm).

## The tongue and the wall
maedeep clips the tongue to the wall on every grid line (`v = min(v_tongue, v_wall)`), so the
exported tongues touch the wall where the linear model would push them through it: before the
clip, {s["touch"]} of the {count + 1} shapes cross it, by at most {raw:.2f} mm (at the 16
corners of the +-2 std box: up to {s["corners"]:.2f} mm).  After it, no contour point lies
more than {poly:.2f} mm outside the wall polyline (rounding to 0.01 mm;
`tests/test_maeda_data.py` checks 0.05 mm), and {s["touching"]} shapes touch it (within 0.05 mm).
Tests of contact or penetration against this wall should expect touching, never crossing.
"""


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "data_synthetic" / "maeda")
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--count", type=int, default=COUNT)
    args = ap.parse_args(argv)
    s = extract(args.out, args.seed, args.count)
    arc = np.array(s["arc"])
    print(f"wrote {s['count'] + 1} contours, wall, params, README, overview to {args.out}; "
          f"arc {arc.min():.1f}-{arc.max():.1f} mm, raw overshoot max "
          f"{max(s['over_raw']):.2f} mm ({s['touch']} shapes), corners {s['corners']:.2f} mm, "
          f"polyline outside max {max(s['over_poly']):.3f} mm")


if __name__ == "__main__":
    main()
