"""Detail synthesis by space-time retrieval (paper section 5, docs/method.md section 5).

Public API
----------
- :func:`mouth_features` -> :class:`MouthPCA`: PCA features of mouth geometry in
  retrieval units; :func:`mouth_region_indices`.
- :func:`solve_retrieval` (exact, the default), :func:`solve_windowed` (exact
  blocks with a proven gap: long shots, memory-lean), :func:`resolve_window` (local
  re-solve after an edit), :func:`solve_dense` (brute-force reference),
  :func:`solve_hyperheuristic` (the paper's baseline) -> :class:`RetrievalResult`.
- :func:`retrieval_energy`, :func:`energy_terms`: the energy of given indices.
- :func:`warm_up`: load the compiled kernels before an event loop starts.
"""

from vdub_studio.synthesis.retrieval.energy import (
    DEFAULT_WEIGHTS,
    RetrievalResult,
    energy_terms,
    retrieval_energy,
)
from vdub_studio.synthesis.retrieval.exact import resolve_window, solve_dense, solve_retrieval, warm_up
from vdub_studio.synthesis.retrieval.features import (
    MOTION_UNIT,
    MouthPCA,
    mouth_features,
    mouth_region_indices,
)
from vdub_studio.synthesis.retrieval.heuristic import solve_hyperheuristic
from vdub_studio.synthesis.retrieval.windowed import WINDOW_FRAMES, solve_windowed

__all__ = [
    "DEFAULT_WEIGHTS", "MOTION_UNIT", "WINDOW_FRAMES", "MouthPCA", "RetrievalResult",
    "energy_terms", "mouth_features", "mouth_region_indices", "resolve_window",
    "retrieval_energy", "solve_dense", "solve_hyperheuristic", "solve_retrieval", "solve_windowed",
    "warm_up",
]
