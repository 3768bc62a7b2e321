"""Matplotlib pictures of the tongue: the midsagittal clipping view and a 3-D view.
"""

from ._figures import (
    PALATE_COLOR as PALATE_COLOR,
    TEETH_COLOR as TEETH_COLOR,
    TONGUE_EDGE as TONGUE_EDGE,
    TONGUE_FACE as TONGUE_FACE,
    draw_3d as draw_3d,
    draw_palate as draw_palate,
    draw_sagittal as draw_sagittal,
    figure_views as figure_views,
    new_figure as new_figure,
    render_views as render_views,
    save_figure as save_figure,
)
