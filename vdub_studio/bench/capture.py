"""Benchmark ``capture``: decode + face tracking throughput on the real clips.

For every clip, a plain decode of the clip (``vdub_studio.media.iter_frames``,
frames consumed and dropped) and the full capture (:func:`track_clip`) run
side by side, ``repeats`` times each in alternation; the best run of each
counts. Figures per clip:

- ``tracking_fps``: frames/s of decode + tracking in the steady state, from the
  first tracked frame to the last (model loading excluded);
- ``end_to_end_fps``: frames/s of the whole :func:`track_clip` call, model
  loading and post-processing included;
- ``startup_s``: time from the call to the first tracked frame;
- ``decode_fps`` and ``ratio_vs_decode`` (``tracking_fps / decode_fps``);
- ``valid_fraction`` and ``interpolated`` frames.

``tracking_fps_min`` and ``valid_fraction_min`` summarise the clips.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from vdub_studio.bench import CLIPS
from vdub_studio.core.progress import Progress, null_progress



def _decode(path: Path) -> tuple[int, float]:
    from vdub_studio.media import iter_frames

    t0 = time.perf_counter()
    n = 0
    for _ in iter_frames(path):
        n += 1
    return n, time.perf_counter() - t0


def _track(path: Path, model: Path):
    from vdub_studio.capture import track_clip

    stamps: list[float] = []
    prog = Progress(lambda f, m: stamps.append(time.perf_counter()))
    t0 = time.perf_counter()
    track = track_clip(path, model_path=model, progress=prog)
    total = time.perf_counter() - t0
    steady = stamps[-1] - stamps[0] if len(stamps) > 1 else total
    return track, total, steady, (stamps[0] - t0) if stamps else 0.0, len(stamps)


def run(*, testdata: Path, progress: Progress | None = None, repeats: int = 3,
        clips: tuple[str, ...] = CLIPS) -> dict:
    """Measure capture throughput; see the module docstring for the figures.

    Parameters
    ----------
    testdata : Path
        The folder holding ``video/<clip>``.
    progress : Progress, optional
    repeats : int
        Runs of each measurement per clip (the best counts).
    clips : tuple of str
        Clip file names under ``testdata/video``; missing ones are listed in ``missing``.

    Returns
    -------
    dict
        JSON-ready figures.
    """
    import mediapipe

    from vdub_studio.capture.landmarker import VideoLandmarker
    from vdub_studio.capture.models import MODEL_SHA256, face_landmarker_path

    progress = progress or null_progress()
    model = face_landmarker_path(progress=progress.sub(0.0, 0.05, "face model"))
    with VideoLandmarker(model) as lm:  # warm the library and file caches once
        fast = lm.uses_fast_path
    per_clip: dict[str, dict] = {}
    missing = []
    todo = [c for c in clips if (Path(testdata) / "video" / c).is_file()]
    missing = [c for c in clips if c not in todo]
    for i, name in enumerate(todo):
        progress.update(0.05 + 0.95 * i / max(len(todo), 1), None, f"capture bench: {name}")
        path = Path(testdata) / "video" / name
        best_dec = best_steady = best_total = float("inf")
        startup = float("inf")
        track = None
        for _ in range(max(1, repeats)):
            n_dec, t_dec = _decode(path)
            best_dec = min(best_dec, t_dec)
            track, total, steady, start, n_updates = _track(path, model)
            steady_rate_t = steady * (track.n_frames / max(n_updates - 1, 1))
            best_steady = min(best_steady, steady_rate_t)
            best_total = min(best_total, total)
            startup = min(startup, start)
        n = track.n_frames
        tracking_fps = n / best_steady
        decode_fps = n_dec / best_dec
        per_clip[name] = {
            "frames": n,
            "size": [track.width, track.height],
            "tracking_fps": round(tracking_fps, 1),
            "end_to_end_fps": round(n / best_total, 1),
            "startup_s": round(startup, 3),
            "decode_fps": round(decode_fps, 1),
            "ratio_vs_decode": round(tracking_fps / decode_fps, 4),
            "valid_fraction": round(track.valid_fraction, 4),
            "interpolated": int(track.interpolated.sum()),
        }
    progress.update(1.0, None, "capture bench done")
    figures = [c["tracking_fps"] for c in per_clip.values()]
    valid = [c["valid_fraction"] for c in per_clip.values()]
    return {
        "benchmark": "capture",
        "clips": per_clip,
        "missing": missing,
        "tracking_fps_min": min(figures) if figures else None,
        "end_to_end_fps_min": min((c["end_to_end_fps"] for c in per_clip.values()), default=None),
        "ratio_vs_decode_min": min((c["ratio_vs_decode"] for c in per_clip.values()), default=None),
        "valid_fraction_min": min(valid) if valid else None,
        "repeats": repeats,
        "cpu_count": os.cpu_count(),
        "mediapipe": getattr(mediapipe, "__version__", "?"),
        "model_sha256": MODEL_SHA256[:12],
        "fast_result_path": fast,
    }
