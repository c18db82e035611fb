"""Load the compiled kernels of the pipeline before an interactive event loop starts.

The retrieval's dynamic programming and the rasteriser's scan are numba
kernels. Their first call in a process loads them from numba's cache and sets
up its type registry: a few tenths of a second in which the calling thread
holds the GIL. In the editor that first call would land on a worker thread
during the first edit or preview, and freeze the window for as long. The
window calls :func:`warm_up_kernels` once, before it is shown. It also imports
the editing session, whose modules import the whole edit and render path at
their top (an import holds the GIL while it runs, so it must not land on a
worker during an edit either).
"""

from __future__ import annotations

import importlib
import time

import numpy as np

from vdub_studio.render.raster import interpolate, rasterise
from vdub_studio.synthesis.retrieval import warm_up

__all__ = ["warm_up_kernels"]

#: The editing session (its imports are the edit and render path), and the render modules that
#: ``pipeline/appearance.py`` still imports on first use (issue 12 section 4 reworks that module).
MODULES = ("vdub_studio.pipeline.session", "vdub_studio.pipeline.frame_store", "vdub_studio.render.interior",
           "vdub_studio.render.interior_teeth", "vdub_studio.render.detail")


def warm_up_kernels() -> dict[str, float]:
    """Run each compiled kernel once on a tiny input; returns the seconds each took.

    Later calls cost about a millisecond each. Without numba the kernels are
    NumPy code and this only costs their (small) first call.

    Examples
    --------
    >>> sorted(warm_up_kernels())
    ['imports', 'raster', 'retrieval']
    """
    start = time.perf_counter()
    for name in MODULES:
        importlib.import_module(name)
    out = {"imports": time.perf_counter() - start, "retrieval": warm_up()}
    start = time.perf_counter()
    v = np.array([[1.0, 1.0, 0.0], [14.0, 2.0, 0.5], [3.0, 13.0, 1.0], [13.0, 13.0, 0.2]])
    t = np.array([[0, 1, 2], [1, 3, 2]])
    uv = np.asarray(v[:, :2] / 16.0, dtype=np.float32)
    r = rasterise(v, t, width=16, height=16, attributes=uv)
    interpolate(r, uv, t)
    out["raster"] = time.perf_counter() - start
    return out
