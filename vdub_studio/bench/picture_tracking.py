"""Tracking speed of the ``picture`` benchmark: the shared 512 x 512 clip, and the same clip at 1080p and 2160p.

The 2160p shot is the clip scaled up to 1400 x 1400 and centred in a black
3840 x 2160 frame (``ffmpeg`` ``libx264`` crf 12, as the 1080p shot,
:func:`~vdub_studio.bench.placed.make_placed_clip`). Per clip, after a
warm-up capture, the best of ``repeats`` rounds (sizes in turn):

``tracking_fps_<size>``
    Frames per second of the tracker alone: the capture stage
    (:func:`~vdub_studio.capture.track_faces` on the decoded frames, region
    tracking) with the decoder on one thread, so that its work happens only
    while the tracker waits for the next frame; that wait is timed and taken
    out. (A threaded decoder decodes ahead while the tracker runs, and its
    work would be counted as tracking on a two-core machine.)
    ``tracking_ratio_2160p`` is the 2160p figure over the 512 x 512 one (aim at
    least 0.8): this is what region tracking keeps independent of the frame.
``tracking_cpu_ms_<size>``, ``tracking_cpu_ratio_<size>``
    The tracker's CPU per frame (the process's, MediaPipe's threads included,
    less the decoder's thread time), and the 512 x 512 figure over it: the
    same ratio in CPU, which moves less than the wall-clock one when other
    jobs share the machine.
``decode_fps_<size>``
    Frames per second of that single-threaded decode.
``track_clip_fps_<size>``
    Frames per second of the capture as ``dub`` runs it:
    :func:`~vdub_studio.capture.track_clip` with the threaded decoder running
    ahead on a thread of its own (``decode_ahead=prefetch``), decoding
    included. Decoding H.264 grows with the frame for any program, ffmpeg's
    transcode included (``track_clip_ratio_2160p``).

With ``whole_frame=True`` the same is measured for whole-frame tracking
(``regions=False``: frames converted to RGB and given whole to MediaPipe, the
capture stage before region tracking), under ``*_whole_frame`` names.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

#: Side of the face clip inside the 2160p frame, and the frame.
PLACED_2160P = 1400
FRAME_2160P = (3840, 2160)


def tracking_rates(clip: Path, *, regions: bool = True) -> dict:
    """``{"tracking_fps", "decode_fps", "frames"}`` of one capture of ``clip`` with a single-threaded decoder."""
    from vdub_studio.capture import track_faces
    from vdub_studio.media import iter_frames, probe
    from vdub_studio.media.decode import iter_video_frames

    info = probe(clip)
    width, height = info.display_size
    decoding = [0.0, 0.0]

    def timed(frames: Iterator) -> Iterator:
        while True:
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                item = next(frames)
            except StopIteration:
                return
            finally:
                decoding[0] += time.perf_counter() - t0
                decoding[1] += time.thread_time() - c0
            yield item

    frames = iter_video_frames(clip, threads=1) if regions else iter_frames(clip, threads=1)
    t0, c0 = time.perf_counter(), time.process_time()
    track = track_faces(timed(frames), fps=float(info.fps), width=width, height=height,
                        n_frames=info.timeline_frames, source=clip.name, regions=regions)
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    n = track.n_frames
    return {"tracking_fps": n / max(total - decoding[0], 1e-9), "decode_fps": n / max(decoding[0], 1e-9),
            "tracking_cpu_ms": 1e3 * (cpu - decoding[1]) / max(n, 1), "frames": n}


def track_clip_fps(clip: Path, *, regions: bool = True) -> float:
    """Frames per second of :func:`~vdub_studio.capture.track_clip` as the capture stage runs it."""
    from vdub_studio.capture import track_clip
    from vdub_studio.pipeline.streams import prefetch

    t0 = time.perf_counter()
    track = track_clip(clip, regions=regions, decode_ahead=prefetch)
    return track.n_frames / (time.perf_counter() - t0)


def run(target: Path, shot_1080p: Path, shot_2160p: Path, *, whole_frame: bool = False, repeats: int = 2) -> dict:
    """Tracking figures at 512 x 512 (``target``), 1080p and 2160p (the shots made from it).

    After a warm-up capture (imports, MediaPipe's first graph), the sizes are
    measured in turn, ``repeats`` rounds; each figure is the best round's.
    """
    tracking_rates(target)   # warm-up: not counted
    out: dict = {}
    modes = [(True, "")] + ([(False, "_whole_frame")] if whole_frame else [])
    for regions, suffix in modes:
        for _ in range(max(int(repeats), 1)):
            for size, clip in (("512", target), ("1080p", shot_1080p), ("2160p", shot_2160p)):
                rates = tracking_rates(clip, regions=regions)
                rates["track_clip_fps"] = track_clip_fps(clip, regions=regions)
                for key in ("tracking_fps", "track_clip_fps", "decode_fps"):
                    name = f"{key}_{size}{suffix}"
                    out[name] = max(out.get(name, 0.0), round(rates[key], 2))
                name = f"tracking_cpu_ms_{size}{suffix}"
                out[name] = min(out.get(name, float("inf")), round(rates["tracking_cpu_ms"], 3))
        for key in ("tracking", "track_clip"):
            for size in ("1080p", "2160p"):
                out[f"{key}_ratio_{size}{suffix}"] = round(out[f"{key}_fps_{size}{suffix}"]
                                                           / out[f"{key}_fps_512{suffix}"], 3)
        for size in ("1080p", "2160p"):   # the same ratio in CPU per frame: steadier on a shared machine
            out[f"tracking_cpu_ratio_{size}{suffix}"] = round(out[f"tracking_cpu_ms_512{suffix}"]
                                                              / out[f"tracking_cpu_ms_{size}{suffix}"], 3)
    return out
