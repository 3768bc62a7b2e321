"""Coarticulation: timed phonemes -> tongue shape parameters and FACS lip tracks (paper §4, §6, §7).

* :func:`coarticulate` -- a :class:`~jtongue.speech.Timeline` to :class:`Tracks` (key-frames
  and per-frame shape parameters and AU intensities) with the paper's look-ahead model or
  Cohen-Massaro dominance blending (``model=``).
* :func:`plan` -- the same as an object evaluable at any time (:class:`Plan`).
* :class:`TongueTargets` / :class:`VowelSpace` -- one tongue target per phoneme.
* :data:`AUS`, :func:`lip_target`, :func:`lip_clusters` -- the FACS lip model.  AU values
  are arrays in :data:`AUS` order (a (13,) row, an (N, 13) matrix); :func:`au_dict`,
  :func:`au_columns` and :func:`au_row` convert to and from ``{AU: value}`` views.
* :class:`CoarticulationConfig` -- every tunable number; all are proposal-grade assumptions.
* :mod:`~jtongue.coarticulation` -- compression, curvature, displacement.
"""

from . import _measures as measures  # noqa: F401 - a public module of measures
from ._config import CoarticulationConfig as CoarticulationConfig, ContactSite as ContactSite
from ._gestures import (
    Gesture as Gesture,
    apply_geometric_constraints as apply_geometric_constraints,
    apply_lookahead_rules as apply_lookahead_rules,
    apply_popcorn as apply_popcorn,
    apply_prosody as apply_prosody,
    make_gestures as make_gestures,
    raw_targets as raw_targets,
)
from ._lips import (
    AU_INDEX as AU_INDEX,
    AU_NAMES as AU_NAMES,
    AUS as AUS,
    CLOSURES as CLOSURES,
    DIPHTHONG_LIPS as DIPHTHONG_LIPS,
    SHAPE_AUS as SHAPE_AUS,
    au_columns as au_columns,
    au_dict as au_dict,
    au_row as au_row,
    lip_class as lip_class,
    lip_clusters as lip_clusters,
    lip_target as lip_target,
    specified_aus as specified_aus,
)
from ._measures import (
    arrival_times as arrival_times,
    compression as compression,
    curvature as curvature,
    displacement as displacement,
    dorsum_bulge as dorsum_bulge,
    dorsum_height as dorsum_height,
    median_points as median_points,
    turning_angles as turning_angles,
)
from ._models import (
    MODELS as MODELS,
    Plan as Plan,
    Ramps as Ramps,
    cohen_massaro_plan as cohen_massaro_plan,
    lookahead_plan as lookahead_plan,
    plan as plan,
    relative_rate_of as relative_rate_of,
    smoothstep as smoothstep,
)
from ._pose import (
    CHAIN_FIELDS as CHAIN_FIELDS,
    chain_points as chain_points,
    closest_placement as closest_placement,
    from_pose_form as from_pose_form,
    to_pose_form as to_pose_form,
    with_chain_points as with_chain_points,
)
from ._speaker_targets import (
    SpeakerTargets as SpeakerTargets,
    default_speaker_targets as default_speaker_targets,
)
from ._tongue import (
    ANCHOR_VOWELS as ANCHOR_VOWELS,
    IDX as IDX,
    NO_TONGUE_PLACES as NO_TONGUE_PLACES,
    POSE_FIELDS as POSE_FIELDS,
    POSE_GROUPS as POSE_GROUPS,
    TONGUE_GROUPS as TONGUE_GROUPS,
    TongueTargets as TongueTargets,
    VowelSpace as VowelSpace,
    apply_compression as apply_compression,
    compression_of as compression_of,
    contact_point as contact_point,
    default_targets as default_targets,
    median_lengths as median_lengths,
    solve_contact as solve_contact,
    surface_distance as surface_distance,
    vowel_coordinates as vowel_coordinates,
)
from ._tracks import (
    FORMAT as FORMAT,
    VERSION as VERSION,
    Keyframe as Keyframe,
    Tracks as Tracks,
    coarticulate as coarticulate,
    frame_times as frame_times,
    keyframes_of as keyframes_of,
)
