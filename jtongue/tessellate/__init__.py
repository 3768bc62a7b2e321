"""Tessellation: the equipotential surface as a :class:`Mesh`, by marching cubes with Newton
refinement or by the paper's adaptive shrink-wrap.
"""

from ._mesh import (
    BAND_FACTOR as BAND_FACTOR,
    MAX_GRID_NODES as MAX_GRID_NODES,
    MESH_FORMATS as MESH_FORMATS,
    Mesh as Mesh,
    surface_offset as surface_offset,
    tessellate as tessellate,
)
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
