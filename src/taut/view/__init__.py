"""``taut view``: a run or a workspace as one self-contained HTML page with a 3-D plotly scene.

:func:`load_scene` reads a folder into a :class:`Scene` (plain arrays: anchors, cables as polylines,
platform, tensions, paths, cells); :func:`write_page` writes the page (plotly.js embedded, works offline);
:func:`build_figure` gives the plotly figure as data.  Needs the ``view`` extra (plotly).
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
