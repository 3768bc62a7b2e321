"""jtongue: a differentiable soft-object tongue model (Pelachaud, van Overveld & Seah 1994).

Flow: :class:`ShapeParams` -> :func:`skeleton` -> :func:`field` -> :func:`tessellate`
-> :class:`Mesh`.  The subpackages follow the flows: :mod:`jtongue.model`,
:mod:`jtongue.geometry`, :mod:`jtongue.tessellate`, :mod:`jtongue.render`; the speech side
(:mod:`jtongue.speech`, :mod:`jtongue.coarticulation`, :mod:`jtongue.animation`,
:mod:`jtongue.edit`).

Every name here is imported on first use (PEP 562): ``import jtongue`` loads no JAX, so that
``jtongue --help`` is instant; ``jtongue.ShapeParams`` and ``from jtongue import ShapeParams``
load the model then.  Importing jtongue changes no setting that alters a result (the model keeps
compiled programs in a persistent cache when the process has none); :func:`configure` is the
one explicit switch for float64 in the whole process.  See ``docs/architecture.md``.
"""

from __future__ import annotations

import sys
import types
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: The curated names, by the module that defines them.
_EXPORTS: dict[str, tuple[str, ...]] = {
    "_config": ("cache_dir", "configure"),
    "_errors": ("InputError",),
    "geometry": (
        "Palate", "avoid_penetration", "correct_skeleton", "dorsal_outline", "keep_volume",
        "mesh_volume", "params_from_skeleton", "penetration_penalty", "penetration_residuals",
        "project_into", "read_palate_csv", "sagittal_section", "solve_volume", "surface_margin",
    ),
    "model": (
        "DEFAULT_TOPOLOGY", "FIELDS", "TRIANGLES", "ShapeParams", "Topology", "field",
        "field_and_gradient", "skeleton", "skeleton_paper_equations",
    ),
    "tessellate": ("Mesh", "tessellate"),
    "speaker": ("Speaker",),  # one speaker, one tongue
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

#: Subpackages reachable as attributes (``jtongue.render``), imported on first access.
_SUBPACKAGES = ("animation", "cli", "coarticulation", "edit", "geometry", "model", "presets",
                "render", "speaker", "speech")

__all__ = sorted(_WHERE)

if TYPE_CHECKING:  # what static analysis sees; at run time __getattr__ imports them
    from ._config import cache_dir as cache_dir, configure as configure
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
    from .speaker import Speaker as Speaker
    from .tessellate import Mesh as Mesh, tessellate as tessellate


def _module_of(where: str) -> types.ModuleType:
    # explicit imports (not importlib) so that the import graph read from the source
    # (tests/test_architecture.py) sees what the root package depends on
    if where == "_config":
        from . import _config as module
    elif where == "_errors":
        from . import _errors as module
    elif where == "geometry":
        from . import geometry as module
    elif where == "model":
        from . import model as module
    elif where == "tessellate":
        from .tessellate import Mesh  # noqa: F401 - loads the subpackage, whose name is taken

        module = sys.modules[f"{__name__}.tessellate"]
    else:
        from . import speaker as module
    return module


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is not None:
        value = getattr(_module_of(where), name)
        if name != "tessellate":  # that one is a property (below)
            globals()[name] = value  # later look-ups are plain attribute reads
        return value
    if name in _SUBPACKAGES:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'jtongue' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | set(_SUBPACKAGES))


class _Package(types.ModuleType):
    """The package's module type: ``jtongue.tessellate`` is the function :func:`tessellate`,
    also after the subpackage of that name has been imported (the import system binds the
    subpackage to its parent's attribute; with the eager imports of old, the function was bound
    last)."""

    @property
    def tessellate(self):  # noqa: D102 - the function's own docstring
        from .tessellate import tessellate

        return tessellate

    @tessellate.setter
    def tessellate(self, value) -> None:
        pass  # the subpackage stays reachable as sys.modules["jtongue.tessellate"]


sys.modules[__name__].__class__ = _Package
