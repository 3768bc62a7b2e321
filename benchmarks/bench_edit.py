"""Milliseconds per slider move of the shape tool, against the section it has to recompute.

A slider move recomputes the midsagittal section and shows it.  In a window the tool blits:
it restores the saved background under the section and the moved slider (and the status panel,
except during a mouse drag), redraws only their artists and copies those regions to the screen;
the 3-D view waits for the mouse release (one tessellation on a 2.5 mm grid plus a full
redraw).  The drag is simulated with the mouse events a window would deliver.  The same code
runs here on an off-screen Agg canvas (``blit=True``), which leaves out only the toolkit's copy
to the screen.  Baseline: :func:`jtongue.sagittal_section` alone, measured in this run.

Run: ``.venv/bin/python benchmarks/bench_edit.py [--moves N]``
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from matplotlib.backend_bases import MouseEvent

import _common  # noqa: F401  (jtongue.configure(): float64, as the tests run)
import jtongue
from jtongue.edit import SLIDER_SPECS, ShapeTool


def per_call(fn, values) -> float:
    """Median seconds per call of ``fn(v)`` over ``values`` (after one warm-up call)."""
    fn(values[0])
    times = []
    for v in values:
        t0 = time.perf_counter()
        fn(v)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=20, help="slider moves per measurement")
    args = ap.parse_args()
    # A drag of the bend at vl1 over 20 degrees, one move per step.
    angles = [math.radians(a) for a in np.linspace(45.0, 65.0, args.moves)]
    blit = ShapeTool(headless=True, blit=True)
    plain = ShapeTool(headless=True, blit=False)
    blit.draw()
    plain.draw()
    base = blit.params

    slider = blit.sliders["a2"]
    box = slider.ax.bbox

    def mouse(kind: str, a: float) -> None:
        # the pixel of the a2 slider that shows angle a, as a window reports it
        frac = (SLIDER_SPECS["a2"].to_display(a) - slider.valmin) / (slider.valmax - slider.valmin)
        MouseEvent(kind, blit.canvas, box.x0 + frac * box.width, box.y0 + 0.5 * box.height,
                   button=1)._process()

    def drag_step(a):
        mouse("motion_notify_event", a)

    def move_blit(a):
        blit.set("a2", a)

    def move_full(a):
        plain.set("a2", a)
        plain.draw()

    mesh_times = []

    def release(a):
        blit.set("a2", a)
        blit.refresh_3d()  # the 3-D view follows and the figure is redrawn in full
        mesh_times.append(blit.timings["mesh_s"])

    section = per_call(lambda a: jtongue.sagittal_section(base.replace(a2=a)), angles)
    mouse("button_press_event", angles[0])
    drag = per_call(drag_step, angles)
    assert abs(float(blit.params.a2) - angles[-1]) < 1e-3, "the drag did not move the slider"
    mouse("button_release_event", angles[-1])
    rows = [
        ("sagittal_section alone (baseline)", section),
        ("mouse drag step on a slider, blitted", drag),
        ("tool.set(), blitted with the status panel", per_call(move_blit, angles)),
        ("slider move + full figure redraw", per_call(move_full, angles)),
        ("mouse release: 3-D view + full redraw", per_call(release, angles[::4])),
        ("  of which tessellate (2.5 mm grid)", float(np.median(mesh_times))),
    ]
    print(f"shape tool, {args.moves} moves of a2 over 45..65 degrees, 1500x900 px figure\n")
    print(f"{'step':44s} {'ms':>8s} {'x baseline':>11s}")
    for label, t in rows:
        print(f"{label:44s} {1e3 * t:8.1f} {t / section:11.2f}")
    limit = 0.2
    move = max(rows[1][1], rows[2][1])
    print(f"\nslowest slider move {1e3 * move:.0f} ms: {'within' if move <= limit else 'OVER'} "
          f"the {1e3 * limit:.0f} ms budget")


if __name__ == "__main__":
    main()
