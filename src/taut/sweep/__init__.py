"""Sweeps and Monte Carlo studies on Dask: sweep files, cells, the cluster, the Parquet table, plots.

A sweep names a base scenario (or a spatial robot's workspace), fixed
settings and the axes to vary (:mod:`taut.sweep.spec`); every cell is one
closed-loop run or one chunk of workspace poses (:mod:`taut.sweep.run`), run
on a ``dask.distributed`` cluster (:mod:`taut.sweep.engine`) and recorded as
it finishes (:mod:`taut.sweep.table`).  The public names are imported on
first use, so the command line starts without loading numpy or dask.
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
