"""Benchmarks that ship with the project: ``vdub-studio bench NAME [--json]``.

Each benchmark is a module with ``run(*, testdata: Path, progress: Progress) -> dict``
returning JSON-ready figures. Speed figures are ratios against a baseline
run side by side in the same process, because absolute times vary between
machines. ``BENCHMARKS`` maps a name to its module path (imported lazily).
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from types import ModuleType

#: The real clips of ``testdata/video`` that the per-clip benchmarks run on.
CLIPS: tuple[str, ...] = (
    "grid_bbaf2n.mpg",
    "grid_pwij3p.mpg",
    "grid_id2_vcd_swwp2s.mpg",
    "sadtalker_WDA_KatieHill_000.mp4",
    "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4",
)

BENCHMARKS: dict[str, str] = {}
BENCHMARKS["align"] = "vdub_studio.bench.align"
BENCHMARKS["capture"] = "vdub_studio.bench.capture"
BENCHMARKS["io"] = "vdub_studio.bench.io"
BENCHMARKS["ui"] = "vdub_studio.gui.bench_ui"  # drives Qt, so it lives in the gui layer
BENCHMARKS["motion"] = "vdub_studio.bench.motion"
BENCHMARKS["provenance"] = "vdub_studio.bench.provenance"
BENCHMARKS["render"] = "vdub_studio.bench.render"
BENCHMARKS["retrieval-validation"] = "vdub_studio.bench.retrieval_validation"
BENCHMARKS["retrieval"] = "vdub_studio.bench.retrieval"
BENCHMARKS["quality"] = "vdub_studio.bench.quality"
BENCHMARKS["picture"] = "vdub_studio.bench.picture"
BENCHMARKS["long-shot"] = "vdub_studio.bench.picture_long"
BENCHMARKS["script-fit"] = "vdub_studio.bench.script_fit"
BENCHMARKS["timing"] = "vdub_studio.bench.timing"
BENCHMARKS["viseme-table"] = "vdub_studio.bench.visemes"
BENCHMARKS["audio-driven"] = "vdub_studio.bench.audio_driven"
BENCHMARKS["reel"] = "vdub_studio.bench.reel"
BENCHMARKS["delivery"] = "vdub_studio.bench.delivery"


def testdata_dir() -> Path:
    """``$VDUB_TESTDATA``, else ``shared/testdata`` beside the project checkout."""
    env = os.environ.get("VDUB_TESTDATA")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent.parent / "shared" / "testdata"
        if cand.is_dir():
            return cand
    return Path.cwd().parent / "shared" / "testdata"


def load(name: str) -> ModuleType:
    """Import the module of benchmark ``name``."""
    try:
        return importlib.import_module(BENCHMARKS[name])
    except KeyError:
        raise KeyError(f"unknown benchmark {name!r}; known: {', '.join(sorted(BENCHMARKS))}") from None
