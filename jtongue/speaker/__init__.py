"""One speaker, one tongue: shared anatomy, named poses, the speaker's palate, constrictions.

Flow: contours of one speaker -> :func:`fitting.fit_speaker` -> :class:`Speaker` (an
:class:`Anatomy` shared by every shape, a :class:`Pose` per shape, the palate) ->
:meth:`Speaker.params` -> :class:`~jtongue.ShapeParams`; consonants are
:meth:`Speaker.constriction` of a vowel pose at a place of the palate.  See docs/speaker.md.
"""

from ._anatomy import (
    BEND_RANGE as BEND_RANGE,
    MAX_STRETCH as MAX_STRETCH,
    MIN_SEGMENT_MM as MIN_SEGMENT_MM,
    ORIENTATION_RANGE as ORIENTATION_RANGE,
    Anatomy as Anatomy,
    Pose as Pose,
    plausibility_violations as plausibility_violations,
    pose_from_params as pose_from_params,
    pose_params as pose_params,
)
from ._constriction import (
    CONSONANT_PLACES as CONSONANT_PLACES,
    PLACES as PLACES,
    Constriction as Constriction,
    consonant as consonant,
    place_points as place_points,
    solve_constriction as solve_constriction,
    solve_constriction_from as solve_constriction_from,
)
from ._speaker import Speaker as Speaker
