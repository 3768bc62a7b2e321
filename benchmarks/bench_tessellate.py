"""Marching-cubes tessellation at 1 mm: time per call and field evaluations per mesh."""

from __future__ import annotations

import jtongue
from _common import table, timeit


def main() -> None:
    rows = []
    base = None
    for name, params in [("default", jtongue.ShapeParams.default())] + [
        (k, jtongue.presets.load(k)) for k in ("IY", "AA", "UW")
    ]:
        for narrow in (False, True):
            mesh = jtongue.tessellate(params, narrow_band=narrow)
            t = timeit(lambda p=params, nb=narrow: jtongue.tessellate(p, narrow_band=nb))
            if base is None:
                base = t
            rows.append((name, "narrow band" if narrow else "full grid", f"{t * 1e3:.0f} ms",
                         f"{mesh.info['field_evaluations']:,}", len(mesh.faces),
                         f"{base / t:.2f}x"))
    print("tessellate(params, spacing_mm=1.0); ratio vs the default tongue on the full grid")
    print(table(rows, ("shape", "grid", "median", "field evals", "faces", "speed")))


if __name__ == "__main__":
    main()
