"""Pictures of scenes (matplotlib's object API: no pyplot, no global backend, headless).

:func:`draw_scene` draws one scene on a matplotlib ``Axes`` you own (so a notebook or a report can place it);
:func:`scene_figure` / :func:`compare_figure` return a ``Figure``; :func:`render_scene` and
:func:`render_compare` write PNG files atomically.  The implementation is :mod:`.scenes`.
"""

from .scenes import (
    DPI,
    FILL,
    LABEL_PT,
    MAX_NAME_BYTES,
    MIN_DRAWN,
    MIN_MARKER_PX,
    compare_figure,
    compare_png,
    draw_scene,
    new_figure,
    png_names,
    render_compare,
    render_scene,
    safe_name,
    scene_figure,
    scene_png,
)

__all__ = ["DPI", "FILL", "LABEL_PT", "MAX_NAME_BYTES", "MIN_DRAWN", "MIN_MARKER_PX", "compare_figure", "compare_png",
           "draw_scene", "new_figure", "png_names", "render_compare", "render_scene", "safe_name", "scene_figure",
           "scene_png"]
