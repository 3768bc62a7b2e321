"""Geometry around the tongue: the palate and teeth, the midsagittal section, penetration
avoidance (paper §5) and volume.
"""

from ._palate import (
    LANDMARKS as LANDMARKS,
    LATERAL_KNEE as LATERAL_KNEE,
    LATERAL_RADIUS_MM as LATERAL_RADIUS_MM,
    OUTLINE_POINTS as OUTLINE_POINTS,
    UNBOUNDED_MM as UNBOUNDED_MM,
    Palate as Palate,
    lateral_drop as lateral_drop,
    read_palate_csv as read_palate_csv,
)
from ._penetration import (
    INSIDE_TOL_MM as INSIDE_TOL_MM,
    MARGIN_PER_OFFSET as MARGIN_PER_OFFSET,
    PASS1_SWEEPS as PASS1_SWEEPS,
    SEGMENT_LATERALS as SEGMENT_LATERALS,
    TEETH_MAX_STEPS as TEETH_MAX_STEPS,
    TEETH_STEP_MM as TEETH_STEP_MM,
    SkeletonCorrection as SkeletonCorrection,
    avoid_penetration as avoid_penetration,
    correct_skeleton as correct_skeleton,
    params_from_skeleton as params_from_skeleton,
    penetration_penalty as penetration_penalty,
    penetration_residuals as penetration_residuals,
    project_into as project_into,
    project_points as project_points,
    surface_margin as surface_margin,
)
from ._section import dorsal_outline as dorsal_outline, sagittal_section as sagittal_section
from ._volume import (
    ESTIMATE_GRID as ESTIMATE_GRID,
    ESTIMATE_SCALE as ESTIMATE_SCALE,
    VolumeResult as VolumeResult,
    keep_volume as keep_volume,
    mesh_volume as mesh_volume,
    smooth_volume as smooth_volume,
    solve_volume as solve_volume,
)
