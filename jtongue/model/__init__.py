"""The model: shape parameters and the one table of per-field facts, the skeleton, the
topology and its charges, the potential field (paper §3).

Flow: :class:`ShapeParams` -> :func:`skeleton` -> :func:`field`.
"""

from .._config import enable_cache as _enable_cache
from ._field import (
    field as field,
    field_analytic as field_analytic,
    field_and_gradient as field_and_gradient,
    field_and_gradient_from_skeleton as field_and_gradient_from_skeleton,
    field_from_skeleton as field_from_skeleton,
    field_from_skeleton_compact as field_from_skeleton_compact,
)
from ._params import (
    DESCRIPTIONS as DESCRIPTIONS,
    FIELD_INFO as FIELD_INFO,
    FIELDS as FIELDS,
    GROUPS as GROUPS,
    KINDS as KINDS,
    POSITIVE_FIELDS as POSITIVE_FIELDS,
    UNITS as UNITS,
    FieldInfo as FieldInfo,
    ShapeParams as ShapeParams,
    field_mask as field_mask,
    host_params as host_params,
    host_vector as host_vector,
    params_to_vector as params_to_vector,
    vector_to_params as vector_to_params,
)
from ._skeleton import (
    LATERAL_PARENT as LATERAL_PARENT,
    LATERAL_SIDE as LATERAL_SIDE,
    median_directions as median_directions,
    skeleton as skeleton,
    skeleton_paper_equations as skeleton_paper_equations,
)
from ._topology import (
    DEFAULT_TOPOLOGY as DEFAULT_TOPOLOGY,
    EDGE_WEIGHTS as EDGE_WEIGHTS,
    EDGES as EDGES,
    MIDSAGITTAL_TOPOLOGY as MIDSAGITTAL_TOPOLOGY,
    MIRROR as MIRROR,
    TRIANGLES as TRIANGLES,
    VERTEX_WEIGHTS as VERTEX_WEIGHTS,
    Topology as Topology,
    WeightedTopology as WeightedTopology,
)

_enable_cache()  # every program is built on the model; changes no result (jtongue._config)
