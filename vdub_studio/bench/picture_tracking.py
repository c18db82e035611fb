"""Tracking speed of the ``picture`` benchmark: the shared 512 x 512 clip, and the same clip at 1080p and 2160p.

The 2160p shot is the clip scaled up to 1400 x 1400 and centred in a black
3840 x 2160 frame (``ffmpeg`` ``libx264`` crf 12, as the 1080p shot,
:func:`~vdub_studio.bench.picture.make_placed_clip`). Per clip, one run of the
capture stage as :func:`~vdub_studio.capture.track_clip` runs it (frames
decoded in their own pixel format, region tracking) is timed, and the time
spent inside the decoder is timed apart (best of two rounds after a warm-up):

``tracking_fps_<size>``
    Frames per second of the tracker: frames over (the whole run's wall time
    minus the decoder's). This is the figure the region tracking keeps
    independent of the frame; ``tracking_ratio_2160p`` is the 2160p figure over
    the 512 x 512 one (aim at least 0.8).
``track_clip_fps_<size>``
    Frames per second of the whole run, decoding included (``track_clip_ratio_2160p``
    likewise): decoding H.264 grows with the frame for any program, ffmpeg's
    transcode included.
``decode_fps_<size>``
    Frames per second of the decoder alone, in that run.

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
    """``{"tracking_fps", "track_clip_fps", "decode_fps", "frames"}`` of one capture of ``clip``."""
    from vdub_studio.capture import track_faces
    from vdub_studio.media import iter_frames, probe
    from vdub_studio.media.decode import iter_video_frames

    info = probe(clip)
    width, height = info.display_size
    decoding = [0.0]

    def timed(frames: Iterator) -> Iterator:
        while True:
            t0 = time.perf_counter()
            try:
                item = next(frames)
            except StopIteration:
                return
            finally:
                decoding[0] += time.perf_counter() - t0
            yield item

    frames = iter_video_frames(clip) if regions else iter_frames(clip)
    t0 = time.perf_counter()
    track = track_faces(timed(frames), fps=float(info.fps), width=width, height=height,
                        n_frames=info.timeline_frames, source=clip.name, regions=regions)
    total = time.perf_counter() - t0
    n = track.n_frames
    return {"tracking_fps": n / max(total - decoding[0], 1e-9), "track_clip_fps": n / total,
            "decode_fps": n / max(decoding[0], 1e-9), "frames": n}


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
                for key in ("tracking_fps", "track_clip_fps", "decode_fps"):
                    name = f"{key}_{size}{suffix}"
                    out[name] = max(out.get(name, 0.0), round(rates[key], 2))
        for key in ("tracking", "track_clip"):
            for size in ("1080p", "2160p"):
                out[f"{key}_ratio_{size}{suffix}"] = round(out[f"{key}_fps_{size}{suffix}"]
                                                           / out[f"{key}_fps_512{suffix}"], 3)
    return out
