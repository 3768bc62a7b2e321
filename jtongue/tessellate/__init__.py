"""Tessellation: the equipotential surface as a :class:`Mesh`, by marching cubes with Newton
refinement or by the paper's adaptive shrink-wrap.

Modules, in import order (each uses only those above it): ``_gltf`` (the one GLB writer:
static, per-frame or morph targets), ``_mesh`` (the :class:`Mesh`, its geometry from trimesh),
``_kernels`` (jitted field and gradient on padded point batches, shared by both tessellators),
``_marching`` (marching cubes + Newton), ``_shrinkwrap`` (paper §3.3, seeded from marching
cubes when the topology changes), ``_carry`` (fixed-topology meshes of an animation: one
template carried onto every frame) and ``_tessellate`` (:func:`tessellate`, which picks one).
"""

from ._carry import (
    CarriedMeshes as CarriedMeshes,
    carry_template as carry_template,
    template_mesh as template_mesh,
)
from ._gltf import (
    TONGUE_RGBA as TONGUE_RGBA,
    MorphTargets as MorphTargets,
    frame_morph as frame_morph,
    glb_bytes as glb_bytes,
    write_glb as write_glb,
)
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
