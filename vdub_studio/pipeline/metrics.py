"""Quality figures of a dub (docs/method.md section 7), computed on the composite.

The composite is re-tracked with the same tracker as the input, and its
mouth is measured the same way as the synthesised mesh and the dubber's lips:
the inner-lip gap as a fraction of the mouth width
(:func:`vdub_studio.core.face_geometry.track_lip_gap`), judged closed by
:func:`vdub_studio.core.face_geometry.is_closed`.
Every figure is also computed for the untouched target under the same dubbed
audio, so that each number has its baseline beside it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import cv2
import numpy as np

from vdub_studio.capture import track_faces
from vdub_studio.core.events import EventKind, LipEvent
from vdub_studio.core.face_geometry import (EYE_CORNERS, INNER_LIPS, OUTER_LOWER, OUTER_UPPER, TRACKED_CLOSED_RATIO,
                                            is_closed, track_lip_gap)
from vdub_studio.core.progress import null_progress
from vdub_studio.media import iter_frames, probe, read_audio
from vdub_studio.pipeline.audio_motion import samples_on_frames
from vdub_studio.render.interior_warp import luma
from vdub_studio.synthesis.stem_acoustics import loudness
from vdub_studio.synthesis.enforce import event_frames
from vdub_studio.synthesis.timeline import map_to_target, voice_activity


def closure_hit_rate(opening: np.ndarray, events: Iterable[LipEvent], fps: float, *,
                     threshold: float = TRACKED_CLOSED_RATIO, tolerance: int = 1) -> tuple[float, list[bool]]:
    """Fraction of bilabial events in which the mouth closes.

    Parameters
    ----------
    opening : ndarray, shape (f,)
        Gap over mouth width per frame (NaN: unknown).
    events : iterable of LipEvent
        Only bilabial events count.
    fps : float
    threshold : float
        Gap at or below which the lips count as closed
        (:func:`~vdub_studio.core.face_geometry.is_closed`); by default the
        tracker's noise floor, since the composite is judged re-tracked.
    tolerance : int
        Frames of slack on each side of an event.

    Returns
    -------
    rate : float
        NaN when there is no bilabial event.
    hits : list of bool

    Examples
    --------
    >>> from vdub_studio.core.events import LipEvent
    >>> gap = np.array([0.3, 0.3, 0.01, 0.3, 0.3, 0.3, 0.3, 0.3])
    >>> closure_hit_rate(gap, [LipEvent(0.08, 0.12), LipEvent(0.22, 0.26)], fps=25.0, tolerance=0)
    (0.5, [True, False])
    """
    n = len(opening)
    hits = []
    for e in events:
        if e.kind != EventKind.BILABIAL:
            continue
        fr = event_frames(e, fps, n)
        if fr.size == 0:  # outside the shot
            continue
        lo, hi = max(fr[0] - tolerance, 0), min(fr[-1] + tolerance + 1, n)
        seg = opening[lo:hi]
        hits.append(bool(np.any(is_closed(seg, threshold))))
    return (float(np.mean(hits)) if hits else float("nan")), hits


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation over the frames where both curves are known (NaN if undefined)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    m = min(len(a), len(b))
    a, b = a[:m], b[:m]
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3 or np.std(a[ok]) == 0 or np.std(b[ok]) == 0:
        return float("nan")
    return float(np.corrcoef(a[ok], b[ok])[0, 1])


def silences(samples: np.ndarray, rate: int, *, min_s: float = 0.3, level: float = 0.15) -> list[tuple[float, float]]:
    """Stretches of at least ``min_s`` seconds where the voice-activity envelope stays below ``level``."""
    hop = 0.01
    env = voice_activity(samples, rate, hop_s=hop)
    quiet = env < level
    out, start = [], None
    for i, q in enumerate(np.append(quiet, False)):
        if q and start is None:
            start = i
        elif not q and start is not None:
            if (i - start) * hop >= min_s:
                out.append((start * hop, i * hop))
            start = None
    return out


def silence_motion(opening: np.ndarray, intervals: Sequence[tuple[float, float]], fps: float) -> float:
    """Mean frame-to-frame change of the mouth opening inside silences (lower is stiller)."""
    steps = []
    for s, e in intervals:
        a, b = int(np.ceil(s * fps)), int(np.floor(e * fps))
        seg = opening[a:b]
        d = np.abs(np.diff(seg))
        steps.extend(d[np.isfinite(d)].tolist())
    return float(np.mean(steps)) if steps else float("nan")


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Peak signal-to-noise ratio in dB of two uint8 images, inside ``mask`` if given.

    Examples
    --------
    >>> x = np.zeros((4, 4, 3), np.uint8); y = x.copy(); y[0, 0, 0] = 255
    >>> round(psnr(x, y), 2)
    16.81
    """
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    if mask is not None:
        m = np.asarray(mask, bool)
        a, b = a[m], b[m]
    mse = float(np.mean((a - b) ** 2)) if a.size else 0.0
    return float("inf") if mse == 0 else float(10 * np.log10(255.0 ** 2 / mse))


#: Reach (px) of the seam figure's profiles on each side of the inner-lip contour: it holds the 1-2 px
#: seam and the tracker's error of about 1 px (docs/benchmarks.md) and as little of the teeth as it can.
SEAM_HALF_WIDTH_PX = 1.5


def seam_step(frame: np.ndarray, contour_px: np.ndarray, *, half_width_px: float = SEAM_HALF_WIDTH_PX,
              spacing_px: float = 0.5) -> float:
    """Mean absolute intensity step across a closed contour (the inner lips), in luma levels.

    At points every ``spacing_px`` along the contour, the luma profile along
    the contour's normal is sampled every ``spacing_px`` over
    ``+-half_width_px`` (bilinear); the step at a point is the profile's total
    variation (the sum of absolute differences of neighbouring samples). For a clean edge that is
    the intensity difference across it; a dark or light line along the edge
    adds twice its depth. The seam figure divides this on the composite (its
    rendered contour) by the same on the original frames (their tracked
    contour): above 1, the composite's inner-lip edge is harsher than the
    original's.

    Parameters
    ----------
    frame : ndarray, shape (h, w, 3), uint8
    contour_px : ndarray, shape (n, 2)
        The contour's vertices in pixels, in loop order.
    half_width_px : float, default :data:`SEAM_HALF_WIDTH_PX`
        Reach of the profile on each side of the contour.
    spacing_px : float, default 0.5
        Distance between contour points and between profile samples.

    Returns
    -------
    float
        NaN when the contour has no length or lies outside the frame.

    Examples
    --------
    >>> img = np.zeros((40, 40, 3), np.uint8); img[10:30, 10:30] = 200
    >>> sq = np.array([[9.5, 9.5], [29.5, 9.5], [29.5, 29.5], [9.5, 29.5]])
    >>> abs(seam_step(img, sq) - 200.0) < 5  # a step of 200 (the corners cut it a little)
    True
    """
    img = np.asarray(frame)
    p = np.asarray(contour_px, np.float64)[:, :2]
    if p.ndim != 2 or len(p) < 2 or not np.all(np.isfinite(p)):
        return float("nan")
    r = float(half_width_px)
    if not (r > 0 and spacing_px > 0):
        raise ValueError(f"half_width_px and spacing_px must be positive, got {half_width_px} and {spacing_px}")
    a, b = p, np.roll(p, -1, axis=0)
    seg = b - a
    length = np.linalg.norm(seg, axis=1)
    keep = length > 1e-6
    if not keep.any():
        return float("nan")
    a, seg, length = a[keep], seg[keep], length[keep]
    n = np.stack([-seg[:, 1], seg[:, 0]], axis=1) / length[:, None]
    k = np.maximum(np.ceil(length / float(spacing_px)).astype(int), 1)
    e = np.repeat(np.arange(len(a)), k)
    u = (np.arange(int(k.sum())) - np.repeat(np.cumsum(k) - k, k) + 0.5) / np.repeat(k, k)
    pts = a[e] + u[:, None] * seg[e]
    m = int(np.floor(r / float(spacing_px) + 1e-9))
    offs = np.arange(-m, m + 1) * float(spacing_px)
    xy = pts[:, None, :] + offs[None, :, None] * n[e][:, None, :]
    h, w = img.shape[:2]
    inside = np.all((xy[..., 0] >= 0) & (xy[..., 0] <= w - 1) & (xy[..., 1] >= 0) & (xy[..., 1] <= h - 1), axis=1)
    if not inside.any():
        return float("nan")
    xy = xy[inside].astype(np.float32)
    lum = luma(img[..., :3]).astype(np.float32)
    prof = cv2.remap(lum, np.ascontiguousarray(xy[..., 0]), np.ascontiguousarray(xy[..., 1]), cv2.INTER_LINEAR)
    return float(np.abs(np.diff(prof, axis=1)).sum(axis=1).mean())


class SeamMeter:
    """:func:`seam_step` of the composite and of the original, accumulated frame by frame."""

    def __init__(self) -> None:
        self.composite: list[float] = []
        self.original: list[float] = []

    def add(self, composite: np.ndarray, composite_contour: np.ndarray | None, original: np.ndarray,
            original_contour: np.ndarray | None) -> None:
        """Add one rendered frame (skipped unless both contours are known and measurable)."""
        if composite_contour is None or original_contour is None:
            return
        c, o = seam_step(composite, composite_contour), seam_step(original, original_contour)
        if np.isfinite(c) and np.isfinite(o):
            self.composite.append(c)
            self.original.append(o)

    @property
    def ratio(self) -> float:
        """Mean step of the composite over the original's (NaN before a frame)."""
        if not self.original or np.mean(self.original) <= 0:
            return float("nan")
        return float(np.mean(self.composite) / np.mean(self.original))


class FlickerMeter:
    """Mean absolute frame-to-frame change inside a box, accumulated frame by frame."""

    def __init__(self) -> None:
        self._prev: np.ndarray | None = None
        self.total = 0.0
        self.count = 0

    def add(self, frame: np.ndarray, box: tuple[int, int, int, int] | None) -> None:
        """Add ``frame``; ``box`` is ``(x0, y0, x1, y1)`` of the mouth region (None: skip)."""
        if box is None:
            self._prev = None
            return
        x0, y0, x1, y1 = box
        crop = np.asarray(frame[y0:y1, x0:x1], np.float32)
        if self._prev is not None and self._prev.shape == crop.shape:
            self.total += float(np.mean(np.abs(crop - self._prev)))
            self.count += 1
        self._prev = crop

    @property
    def value(self) -> float:
        """Mean absolute change per pixel and frame (NaN before two frames)."""
        return self.total / self.count if self.count else float("nan")


def mouth_box(track, t: int, margin: float = 0.25):
    """Pixel box ``(x0, y0, x1, y1)`` around the lips of frame ``t`` (None where the face is invalid)."""
    if not track.valid[t]:
        return None
    p = np.asarray(track.landmarks[t, list(OUTER_UPPER + OUTER_LOWER), :2])
    x0, y0 = p.min(axis=0)
    x1, y1 = p.max(axis=0)
    mx, my = (x1 - x0) * margin, (y1 - y0) * margin + 2
    return (int(max(x0 - mx, 0)), int(max(y0 - my, 0)), int(x1 + mx), int(y1 + my))


def render_and_retrack(proj, track, renderer, progress=None) -> dict:
    """Render every frame, check bit-identity outside the change region, and re-track the composite."""
    progress = progress or null_progress()
    info = probe(proj.target_path())
    state = {"identical": True, "below_eyes": True, "psnr_sq": [], "changed_frames": 0}
    flick_in, flick_out = FlickerMeter(), FlickerMeter()
    seam = SeamMeter()

    def frames():
        for t, rgb in iter_frames(proj.target_path()):
            out = renderer.render(t, rgb)
            region = out.change_region
            if region is not None:
                state["changed_frames"] += 1
                if not np.array_equal(out.frame[~region], rgb[~region]):
                    state["identical"] = False
                rows = np.flatnonzero(region.any(axis=1))
                eyes = float(np.nanmax(track.landmarks[t, list(EYE_CORNERS), 1]))
                if rows.size and rows.min() < eyes:
                    state["below_eyes"] = False
                if region.any():
                    state["psnr_sq"].append(psnr(out.frame, rgb, region))
            elif not np.array_equal(out.frame, rgb):
                state["identical"] = False
            if region is not None and track.valid[t]:
                seam.add(out.frame, out.inner_lip_px, rgb, track.landmarks[t, list(INNER_LIPS), :2])
            box = mouth_box(track, t)
            flick_in.add(rgb, box)
            flick_out.add(out.frame, box)
            yield t, out.frame

    retracked = track_faces(frames(), fps=float(info.fps), width=info.width, height=info.height,
                            n_frames=info.timeline_frames, source="the composite", progress=progress)
    state["retracked"] = retracked
    state["flicker_ratio"] = flick_out.value / flick_in.value if flick_in.value > 0 else float("nan")
    state["seam_contrast_ratio"] = seam.ratio
    return state


def composite_quality(project, target_track, dubber_track, motion, renderer, *, dubber_fps: float | None,
                      progress=None) -> dict:
    """The quality figures of the current composite against the untouched target (docs/method.md section 7).

    Renders every frame (before encoding), re-tracks it, and measures closure
    hits, opening correlation with the dubber, stillness in silences, bit-identity
    outside the change region and flicker (see :mod:`vdub_studio.bench.quality`).

    Without a ``dubber_track`` (an audio-driven project: no dubber video) there
    is no dubber mouth to follow: ``open_corr`` is left out and
    ``open_corr_loudness`` correlates the opening with the stem's loudness
    instead (:func:`~vdub_studio.synthesis.stem_acoustics.loudness`), beside the
    untouched shot's; the other figures are the same.
    """
    st = render_and_retrack(project, target_track, renderer, progress)
    fps = float(probe(project.target_path()).fps)
    events = list(project.events)
    open_comp = track_lip_gap(st["retracked"])
    open_orig = track_lip_gap(target_track)
    if dubber_track is not None:
        open_dub, _ = map_to_target(track_lip_gap(dubber_track)[:, None], dubber_fps=dubber_fps, target_fps=fps,
                                    n_target=len(open_orig), offset_s=motion.offset_s, policy="hold")
        opening = {"open_corr": correlation(open_comp, open_dub[:, 0]),
                   "open_corr_untouched": correlation(open_orig, open_dub[:, 0])}
    else:
        stem, stem_rate = samples_on_frames(project.dub_audio_path(), len(open_orig), fps, motion.dub_start_s)
        loud = loudness(stem, stem_rate, len(open_orig), fps)
        opening = {"motion_source": "audio", "open_corr_loudness": correlation(open_comp, loud),
                   "open_corr_loudness_untouched": correlation(open_orig, loud)}
    hit, _ = closure_hit_rate(open_comp, events, fps)
    hit0, _ = closure_hit_rate(open_orig, events, fps)
    audio, rate = read_audio(project.dub_audio_path(), rate=16000)
    start = motion.dub_start_s   # silences are on the dub's own clock
    quiet = [(s + start, e + start) for s, e in silences(audio, rate)]
    finite = [p for p in st["psnr_sq"] if np.isfinite(p)]
    return {
        "bilabial_events": sum(e.kind == EventKind.BILABIAL for e in events),
        "closure_hit_rate": hit, "closure_hit_rate_untouched": hit0,
        **opening,
        "silences": len(quiet),
        "silence_motion": silence_motion(open_comp, quiet, fps),
        "silence_motion_untouched": silence_motion(open_orig, quiet, fps),
        "changed_region_psnr": float(np.mean(finite)) if finite else float("inf"),
        "outside_mask_identical": bool(st["identical"]),
        "region_below_eyes": bool(st["below_eyes"]),
        "changed_frames": st["changed_frames"], "frames": len(open_orig),
        "retracked_valid_fraction": float(st["retracked"].valid_fraction),
        "flicker_ratio": st["flicker_ratio"],
        "seam_contrast_ratio": st["seam_contrast_ratio"],
        **footage_figures(project, renderer),
    }


def footage_figures(project, renderer) -> dict:
    """The real-footage policies' figures of the composite (pipeline/footage.py): frames each kept original."""
    footage = getattr(renderer, "footage", None)
    if footage is None:
        return {}
    s = footage.policy(project.params).summary()
    return {"head_turn_frames": s["turned_frames"], "edge_frames": s["edge_frames"] or 0,
            "occluded_frames": s["occluded_frames"] or 0, "kept_original_frames": s["kept_original_frames"],
            "faded_frames": s["faded_frames"]}
