"""``long-shot`` benchmark (also ``bench picture --long``): a 10-minute shot's retrieval and memory.

Two figures of issue 11 that need a long shot, each measured in a fresh process
whose peak resident memory is read from ``/proc/self/status`` (``VmHWM``):

``retrieval_s_15000``, ``retrieval_peak_mb_15000``
    The retrieval stage's solver
    (:func:`~vdub_studio.synthesis.retrieval.windowed.solve_windowed`: exact
    blocks of 1500 frames over all target frames, a proven gap) on ``f = n =
    15000`` frames of real mouth motion, built as ``bench retrieval`` builds its
    inputs (the test clips' tracked mouths cycled forward, reversed and resampled).
    Beside it ``retrieval_gap_15000`` (proven), and on ``f = n = 3000``, where both
    run, the exact solver against the windowed one (``side_by_side_3000``).
``peak_rss_mb_10s``, ``peak_rss_mb_10min``
    ``vdub-studio dub`` end to end on the ``bench picture`` 1080p shot (the
    512 x 512 clip at 700 px in a black 1920 x 1080 frame) looped to 10 s and to
    10 minutes (``ffmpeg -f concat -c copy``), dubbed by the 512 x 512 dubber clip
    played forward and backward in turn to the same length (a looped take would
    have a hard cut at every loop, which ``dub`` refuses). Aim: the ratio
    ``peak_rss_ratio_10min`` at most 1.2.

The 10-minute dub tracks 2 x 15,000 frames and renders 15,000 at 1080p: about
half an hour on a quiet two-core machine, which is why these figures are not
part of the default ``bench picture`` run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vdub_studio.core.errors import MediaError
from vdub_studio.core.progress import Progress, null_progress

#: Frames of the long retrieval (10 minutes at 25 fps), and of the side-by-side check.
LONG_FRAMES = 15000
BOTH_FRAMES = 3000

_HWM = """
def hwm():
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) for l in fh if l.startswith("VmHWM:")) / 1024.0
"""

# A fresh process per figure: getrusage's ru_maxrss would carry the parent's peak over the fork.
_RETRIEVAL_CHILD = _HWM + """
import json, sys, time
import numpy as np
from vdub_studio.synthesis.retrieval import solve_windowed, warm_up
warm_up()
data = np.load(sys.argv[1])
P_T, P_S = data["P_T"], data["P_S"]
before = hwm()
c0 = time.process_time()
r = solve_windowed(P_T, P_S, **({"window": int(sys.argv[2])} if len(sys.argv) > 2 else {}))
print(json.dumps({"seconds": r.seconds, "cpu_s": time.process_time() - c0, "peak_mb": hwm(),
                  "start_mb": before, "energy": r.energy, "lower_bound": r.lower_bound, "gap": r.gap,
                  "method": r.method, "certificate": r.certificate}))
"""

_DUB_CHILD = _HWM + """
import json, sys, time
from vdub_studio.cli.main import main
t0 = time.perf_counter()
code = main(["dub", sys.argv[1], sys.argv[2], "-o", sys.argv[3], "--quiet"])
print(json.dumps({"code": code, "peak_mb": hwm(), "seconds": time.perf_counter() - t0}))
"""


def _child(script: str, *args: str, what: str, timeout: float) -> dict:
    proc = subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ))
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr.strip().splitlines() or ["?"])[-1]
        raise MediaError(f"the long-shot benchmark's {what} run failed: {tail}")
    return json.loads(lines[-1])


def retrieval_features(testdata: Path, frames: int, progress: Progress | None = None,
                       performances=None) -> tuple[np.ndarray, np.ndarray]:
    """``(P_T, P_S)`` of ``frames`` frames each, built as ``bench retrieval`` builds them."""
    from vdub_studio.bench.retrieval import build_sequence, load_performances
    from vdub_studio.synthesis.retrieval import mouth_features

    targets, sources = performances or load_performances(Path(testdata), progress)
    pca = mouth_features(build_sequence(targets, frames))
    return pca.features, pca.project(build_sequence(sources, frames))


def retrieval_figures(testdata: Path, tmp: Path, progress: Progress | None = None) -> dict:
    """The long retrieval in a fresh process, and exact against windowed where both run."""
    from vdub_studio.bench.retrieval import load_performances
    from vdub_studio.synthesis.retrieval import solve_retrieval, solve_windowed

    progress = progress or null_progress()
    perf = load_performances(Path(testdata), progress.sub(0.0, 0.1, "tracking the clips"))
    P_T, P_S = retrieval_features(testdata, LONG_FRAMES, performances=perf)
    np.savez(tmp / "features.npz", P_T=P_T, P_S=P_S)
    fig = _child(_RETRIEVAL_CHILD, str(tmp / "features.npz"), what="retrieval", timeout=7200)
    progress.update(0.7, message="15000 frames retrieved")
    T, S = retrieval_features(testdata, BOTH_FRAMES, performances=perf)
    exact = solve_retrieval(T, S)
    windowed = solve_windowed(T, S)
    progress.update(1.0, message="exact against windowed")
    return {
        "retrieval_s_15000": round(fig["seconds"], 2), "retrieval_cpu_s_15000": round(fig["cpu_s"], 2),
        "retrieval_peak_mb_15000": round(fig["peak_mb"], 1), "retrieval_start_mb_15000": round(fig["start_mb"], 1),
        "retrieval_gap_15000": fig["gap"], "retrieval_method_15000": fig["method"],
        "retrieval_certificate_15000": fig["certificate"],
        "exact_back_pointers_mb_15000": round(LONG_FRAMES * LONG_FRAMES * 2 / 2**20, 1),
        f"side_by_side_{BOTH_FRAMES}": {
            "exact_s": round(exact.seconds, 2), "windowed_s": round(windowed.seconds, 2),
            "exact_energy": exact.energy, "windowed_energy": windowed.energy,
            "windowed_lower_bound": windowed.lower_bound, "windowed_gap": windowed.gap,
            "windowed_excess": windowed.energy / exact.energy - 1.0,
            "excess_within_gap": bool(windowed.energy - exact.energy <= windowed.gap * windowed.energy + 1e-9),
            "same_indices_fraction": float(np.mean(windowed.indices == exact.indices)),
        },
    }


def _ffmpeg(*args: str) -> None:
    proc = subprocess.run(["ffmpeg", "-nostdin", "-hide_banner", "-loglevel", "error", "-y", *args],
                          capture_output=True, text=True, timeout=3600)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["?"])[-1]
        raise MediaError(f"ffmpeg could not make the long test shot: {tail}")


def _joined(parts: list[Path], out: Path, seconds: float) -> Path:
    """``parts`` joined in turn (``-f concat -c copy``) until ``seconds``, cut there."""
    listing = out.with_suffix(".txt")
    loops = int(np.ceil(seconds / 8.0)) + 1   # the clips are 8 s long
    listing.write_text("".join(f"file '{parts[k % len(parts)]}'\n" for k in range(loops)))
    _ffmpeg("-f", "concat", "-safe", "0", "-i", str(listing), "-t", f"{seconds:.3f}", "-c", "copy", str(out))
    return out


def long_shot(tmp: Path, target: Path, seconds: float) -> Path:
    """The ``bench picture`` 1080p shot of ``target``, looped to ``seconds``."""
    from vdub_studio.bench.placed import make_placed_clip

    shot = tmp / "shot1080.mp4"
    if not shot.exists():
        make_placed_clip(target, shot)
    return _joined([shot], tmp / f"shot_{seconds:g}s.mp4", seconds)


def long_take(tmp: Path, dubber: Path, seconds: float) -> Path:
    """The dubber clip played forward and backward in turn to ``seconds`` (no hard cut anywhere)."""
    forward, backward = tmp / "take_forward.mp4", tmp / "take_backward.mp4"
    if not backward.exists():
        enc = ["-c:v", "libx264", "-crf", "12", "-preset", "fast", "-pix_fmt", "yuv420p", "-c:a", "copy"]
        _ffmpeg("-i", str(dubber), *enc, str(forward))
        _ffmpeg("-i", str(dubber), "-vf", "reverse", *enc, str(backward))
    return _joined([forward, backward], tmp / f"take_{seconds:g}s.mp4", seconds)


def memory_figures(testdata: Path, tmp: Path, progress: Progress | None = None, *,
                   short_s: float = 10.0, long_s: float = 600.0) -> dict:
    """Peak memory of ``dub`` on the 10-second and the 10-minute shot, each in a fresh process."""
    from vdub_studio.bench.placed import DUBBER, TARGET

    progress = progress or null_progress()
    video = Path(testdata) / "video"
    out: dict = {}
    for name, seconds, (a, b) in (("10s", short_s, (0.0, 0.1)), ("10min", long_s, (0.1, 1.0))):
        shot, take = long_shot(tmp, video / TARGET, seconds), long_take(tmp, video / DUBBER, seconds)
        fig = _child(_DUB_CHILD, str(shot), str(take), str(tmp / f"dub_{name}.mp4"), what=f"{name} dub",
                     timeout=6 * 3600)
        if fig["code"] != 0:
            raise MediaError(f"the long-shot benchmark's {name} dub exited with {fig['code']}")
        out[f"peak_rss_mb_{name}"] = round(fig["peak_mb"], 1)
        out[f"dub_s_{name}"] = round(fig["seconds"], 1)
        for p in (shot, take, tmp / f"dub_{name}.mp4"):
            p.unlink(missing_ok=True)
        progress.update(b, message=f"{name} dub")
    out["peak_rss_ratio_10min"] = round(out["peak_rss_mb_10min"] / out["peak_rss_mb_10s"], 3)
    return out


def run(*, testdata: Path, progress: Progress | None = None, retrieval: bool = True, memory: bool = True) -> dict:
    """Run the benchmark (see the module docstring); returns JSON-ready figures."""
    progress = progress or null_progress()
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    out: dict = {"benchmark": "long-shot"}
    with tempfile.TemporaryDirectory(prefix="vdub-bench-long-") as tmp:
        tmp = Path(tmp)
        if retrieval:
            out.update(retrieval_figures(testdata, tmp, progress.sub(0.0, 0.2 if memory else 1.0, "retrieval")))
        if memory:
            out.update(memory_figures(testdata, tmp, progress.sub(0.2 if retrieval else 0.0, 1.0, "memory")))
    out["load_average_before_after"] = [round(load0[0], 2), round(os.getloadavg()[0], 2)]
    out["long_shot_seconds"] = round(time.perf_counter() - t0, 1)
    return out
