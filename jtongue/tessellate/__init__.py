"""Tessellation: the equipotential surface as a :class:`Mesh`, by marching cubes with Newton
refinement or by the paper's adaptive shrink-wrap.

Modules, in import order (each uses only those above it): ``_mesh`` (the :class:`Mesh`, its
geometry from trimesh), ``_kernels`` (jitted field and gradient on padded point batches, shared
by both tessellators), ``_marching`` (marching cubes + Newton), ``_shrinkwrap`` (paper §3.3,
seeded from marching cubes when the topology changes) and ``_tessellate`` (:func:`tessellate`,
which picks one).
"""

from ._marching import (
    BAND_FACTOR as BAND_FACTOR,
    MAX_GRID_NODES as MAX_GRID_NODES,
    surface_offset as surface_offset,
)
from ._mesh import MESH_FORMATS as MESH_FORMATS, Mesh as Mesh
from ._shrinkwrap import (
    DEFAULT_ALPHA as DEFAULT_ALPHA,
    DEFAULT_GROWTH as DEFAULT_GROWTH,
    DEFAULT_LMAX as DEFAULT_LMAX,
    Criteria as Criteria,
    charge_centre as charge_centre,
    deviation_bound as deviation_bound,
    radius_ratio as radius_ratio,
    safe_lmax as safe_lmax,
    shrinkwrap as shrinkwrap,
)
from ._tessellate import tessellate as tessellate
