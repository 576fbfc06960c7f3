"""``taut view``: a run or a workspace as one self-contained HTML page with a 3-D plotly scene.

:func:`load_scene` reads a folder into a :class:`Scene` (plain arrays: anchors, cables as polylines,
platform, tensions, paths, cells); :func:`write_page` writes the page (plotly.js embedded, works offline);
:func:`build_figure` gives the plotly figure as data.  Needs the ``view`` extra (plotly).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from taut.lazy import lazy_exports

_LAZY = {
    "Scene": "taut.view.scene",
    "load_scene": "taut.view.scene",
    "build_figure": "taut.view.page",
    "write_page": "taut.view.page",
}

if TYPE_CHECKING:
    from taut.view.page import build_figure, write_page
    from taut.view.scene import Scene, load_scene


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


__all__ = ["Scene", "build_figure", "load_scene", "write_page"]
