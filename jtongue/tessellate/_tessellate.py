"""The public entry point: :func:`tessellate` picks one of the two tessellators."""

from __future__ import annotations

from typing import Any

from .._errors import InputError
from ..model import ShapeParams
from ._marching import marching_cubes
from ._mesh import Mesh
from ._shrinkwrap import shrinkwrap


def tessellate(params: ShapeParams, method: str = "marching_cubes", spacing_mm: float = 1.0,
               *, refine: bool = True, narrow_band: bool = True, **options: Any) -> Mesh:
    """Triangle mesh of the tongue surface ``f = V0`` of ``params``.

    Parameters
    ----------
    params : ShapeParams
        Shape parameters (scalar fields).
    method : {"marching_cubes", "shrinkwrap"}
        ``"marching_cubes"`` samples the field on a grid of ``spacing_mm``;
        ``"shrinkwrap"`` is the paper's adaptive tessellator (options ``alpha``, ``lmax``, ...
        of :func:`~jtongue.tessellate.shrinkwrap`).
    spacing_mm : float
        Grid spacing of marching cubes, mm.
    refine : bool
        Move marching-cubes vertices onto the exact surface with Newton steps.
    narrow_band : bool
        Evaluate the marching-cubes grid only near the surface (same mesh, fewer evaluations).
    **options
        Options of shrink-wrap; marching cubes takes none.

    Returns
    -------
    Mesh
        Closed, outward-facing mesh in mm; ``mesh.info`` holds the method and its counters
        (grid, field evaluations, largest vertex error, ...).

    Raises
    ------
    InputError
        For an unknown method, a marching-cubes option given to shrink-wrap, or a bad value.
    TypeError
        For options given to marching cubes.
    """
    if method == "shrinkwrap":
        if spacing_mm != 1.0 or not refine or not narrow_band:
            raise InputError("spacing_mm, refine and narrow_band are marching-cubes options; "
                             "shrinkwrap takes alpha, lmax and tolerance_mm")
        return shrinkwrap(params, **options)
    if method != "marching_cubes":
        raise InputError(
            f"unknown tessellation method {method!r}; use 'marching_cubes' or 'shrinkwrap'"
        )
    if options:
        raise TypeError(f"unexpected options for marching_cubes: {sorted(options)}")
    return marching_cubes(params, spacing_mm, refine=refine, narrow_band=narrow_band)
