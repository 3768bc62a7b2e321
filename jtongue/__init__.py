"""jtongue: a differentiable soft-object tongue model (Pelachaud, van Overveld & Seah 1994).

Flow: :class:`ShapeParams` -> :func:`skeleton` -> :func:`field` -> :func:`tessellate`
-> :class:`Mesh`.  The subpackages follow the flows: :mod:`jtongue.model`,
:mod:`jtongue.geometry`, :mod:`jtongue.tessellate`, :mod:`jtongue.render`; the speech side
(:mod:`jtongue.speech`, :mod:`jtongue.coarticulation`, :mod:`jtongue.animation`,
:mod:`jtongue.edit`) is imported on first use.

Importing jtongue changes no setting that alters a result (it keeps compiled programs in a
persistent cache when the process has none); :func:`configure` is the one explicit switch for
float64 in the whole process.  See ``docs/architecture.md``.
"""

from ._config import cache_dir as cache_dir, configure as configure, enable_cache as _enable_cache
from ._errors import InputError as InputError
from .geometry import (
    Palate as Palate,
    avoid_penetration as avoid_penetration,
    correct_skeleton as correct_skeleton,
    dorsal_outline as dorsal_outline,
    keep_volume as keep_volume,
    mesh_volume as mesh_volume,
    params_from_skeleton as params_from_skeleton,
    penetration_penalty as penetration_penalty,
    penetration_residuals as penetration_residuals,
    project_into as project_into,
    read_palate_csv as read_palate_csv,
    sagittal_section as sagittal_section,
    solve_volume as solve_volume,
    surface_margin as surface_margin,
)
from .model import (
    DEFAULT_TOPOLOGY as DEFAULT_TOPOLOGY,
    FIELDS as FIELDS,
    TRIANGLES as TRIANGLES,
    ShapeParams as ShapeParams,
    Topology as Topology,
    field as field,
    field_and_gradient as field_and_gradient,
    skeleton as skeleton,
    skeleton_paper_equations as skeleton_paper_equations,
)
from .tessellate import Mesh as Mesh, tessellate as tessellate

__version__ = "0.1.0"

_enable_cache()  # results are the same with or without it; see jtongue._config

#: Subpackages imported on first attribute access (fitting and meshing do not pay for them).
_LAZY = ("animation", "coarticulation", "edit", "presets", "render", "speaker", "speech")


def __getattr__(name: str):
    if name == "Speaker":  # one speaker, one tongue (jtongue.speaker), imported on first use
        from .speaker import Speaker

        return Speaker
    if name in _LAZY:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'jtongue' has no attribute {name!r}")
