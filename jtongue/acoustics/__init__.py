"""Acoustics of a tongue shape: the vocal tract's area function, its formants, its sound.

Flow: :class:`~jtongue.ShapeParams` + :class:`~jtongue.geometry.Palate` ->
:func:`area_function` (tongue and wall on a grid across the tract, sagittal widths -> areas)
-> :func:`tube_formants` / :func:`transfer_function` (lossy chain-matrix tube) ->
:func:`synthesize` (a glottal source through the tube).  See docs/acoustics.md.
"""

from ._area import (
    ALPHA as ALPHA,
    AREA_FACTOR as AREA_FACTOR,
    BETA as BETA,
    SECTIONS as SECTIONS,
    AreaFunction as AreaFunction,
    Larynx as Larynx,
    Lips as Lips,
    Tract as Tract,
    area_function as area_function,
    lines_area_function as lines_area_function,
    lips_from_aus as lips_from_aus,
    resample as resample,
    sections_from_lines as sections_from_lines,
    tract as tract,
)
from ._midline import (
    EPIGLOTTIS_GAPS_MM as EPIGLOTTIS_GAPS_MM,
    MAEDA_GRID as MAEDA_GRID,
    tract_gaps as tract_gaps,
    tract_wall as tract_wall,
    wall_crossings as wall_crossings,
)
from ._synth import (
    rosenberg as rosenberg,
    synthesize as synthesize,
    synthesize_frames as synthesize_frames,
)
from ._tube import (
    LOSSLESS as LOSSLESS,
    MAEDA as MAEDA,
    TubeConstants as TubeConstants,
    transfer_function as transfer_function,
    tube_formants as tube_formants,
    tube_resonances as tube_resonances,
)
from ._vowels import (
    HILLENBRAND_MEN as HILLENBRAND_MEN,
    HILLENBRAND_WOMEN as HILLENBRAND_WOMEN,
    nearest_vowel as nearest_vowel,
)
