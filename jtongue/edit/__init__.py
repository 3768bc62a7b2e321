"""The interactive shape tool (sliders over the shape parameters).
"""

from ._tool import (
    MESH_DELAY_S as MESH_DELAY_S,
    MESH_SPACING_MM as MESH_SPACING_MM,
    SLIDER_SPECS as SLIDER_SPECS,
    SLIDERS as SLIDERS,
    ShapeEditor as ShapeEditor,
    ShapeTool as ShapeTool,
    SliderSpec as SliderSpec,
    is_interactive_backend as is_interactive_backend,
)
