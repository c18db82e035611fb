"""Contact sheets: original, dubber and composite frames around every closure, in one PNG.

A sheet has one block per bilabial event: three rows (original target,
dubber as mapped onto the target timeline, composite) by a few columns (frames
before, inside and after the closure), each cell labelled with its frame
number, so that a reviewer can check every closure at a glance.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from vdub_studio.core.atomic import atomic_path
from vdub_studio.core.errors import VdubError
from vdub_studio.core.events import EventKind
from vdub_studio.core.progress import Progress, null_progress


def draw_label(img: np.ndarray, text: str, origin: tuple[int, int] = (4, 14), scale: float = 0.4) -> np.ndarray:
    """``img`` (made contiguous, drawn on in place) with white text outlined in black at ``origin``.

    The outline is the text's own coverage grown by one pixel, so it sits
    exactly around the letters (OpenCV's advance widths grow with the stroke
    thickness, so a second, thicker ``putText`` drifts to the right).
    """
    out = np.ascontiguousarray(img)
    font, pad = cv2.FONT_HERSHEY_SIMPLEX, 2
    (tw, th), base = cv2.getTextSize(text, font, scale, 1)
    x0, y0 = max(origin[0] - pad, 0), max(origin[1] - th - pad, 0)
    x1, y1 = min(origin[0] + tw + pad, out.shape[1]), min(origin[1] + base + pad, out.shape[0])
    if x1 <= x0 or y1 <= y0:
        return out
    ink = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.putText(ink, text, (origin[0] - x0, origin[1] - y0), font, scale, 255, 1, cv2.LINE_AA)
    ring = cv2.dilate(ink, np.ones((3, 3), np.uint8)).astype(np.float32)[..., None] / 255.0
    a = ink.astype(np.float32)[..., None] / 255.0
    box = out[y0:y1, x0:x1].astype(np.float32)
    box = box * (1.0 - ring)                       # black outline
    box = box * (1.0 - a) + 255.0 * a              # white letters
    out[y0:y1, x0:x1] = np.clip(box + 0.5, 0, 255).astype(out.dtype)
    return out


def _crop_box(session, t: int, role: str = "target") -> tuple[int, int, int, int]:
    """A square around the lower face in frame ``t`` of ``role`` (the centre square without a track)."""
    info = session.target_info if role == "target" else (session.dubber_info or session.target_info)  # audio-driven: none
    h, w = info.height, info.width
    tr = session.target_track if role == "target" else session.dubber_track
    if tr is None or not (0 <= t < tr.n_frames) or not tr.valid[t]:
        s = min(h, w)
        return (w - s) // 2, (h - s) // 2, s, s
    lm = np.asarray(tr.landmarks[t, :468, :2])
    face = lm.max(axis=0) - lm.min(axis=0)
    side = int(min(max(face.max() * 1.1, 32), min(h, w)))
    cx, cy = lm[:, 0].mean(), np.percentile(lm[:, 1], 70)
    x0 = int(np.clip(cx - side / 2, 0, w - side))
    y0 = int(np.clip(cy - side / 2, 0, h - side))
    return x0, y0, side, side


def contact_sheet(session, output: str | Path, *, columns: int = 5, cell: int = 160,
                  max_events: int = 12, progress: Progress | None = None, overwrite: bool = True) -> Path:
    """Write a contact sheet PNG of the closures of ``session`` to ``output``.

    Parameters
    ----------
    session : Session
        An analysed editing session.
    output : path
        The PNG to write (atomically).
    columns : int
        Frames per event, centred on the event's middle frame.
    cell : int
        Size in pixels of each (square) cell.
    max_events : int
        At most this many events (the first ones).
    progress : Progress, optional

    Returns
    -------
    Path
    """
    progress = progress or null_progress()
    fps = float(session.timebase.fps)
    n = session.timebase.n_frames
    events = [e for e in session.project.events if e.kind == EventKind.BILABIAL][:max_events]
    if not events:
        mid = n // 2
        centres = [mid]
        titles = ["no closures: middle of the shot"]
    else:
        centres = [int(np.clip(round((e.start + e.end) / 2 * fps - 0.5), 0, n - 1)) for e in events]
        titles = [f"{e.label or e.kind.value} {e.start:.2f}-{e.end:.2f}s ({e.source.value}, {e.status.value})"
                  for e in events]
    blocks = []
    for b, (c, title) in enumerate(zip(centres, titles)):
        frames = [int(np.clip(c + k, 0, n - 1)) for k in range(-(columns // 2), columns - columns // 2)]
        x0, y0, s, _ = _crop_box(session, c)
        rows = []
        for role in ("target", "dubber", "composite"):
            cells = []
            for t in frames:
                if role == "composite":
                    img = session.composite_frame(t)
                    img = img[y0:y0 + s, x0:x0 + s]
                elif role == "target":
                    img = session.source_frame("target", t)[y0:y0 + s, x0:x0 + s]
                else:
                    dx, dy, ds, _ = _crop_box(session, session.dubber_index(t), "dubber")
                    img = session.source_frame("dubber", t)[dy:dy + ds, dx:dx + ds]
                img = cv2.resize(np.ascontiguousarray(img), (cell, cell), interpolation=cv2.INTER_AREA)
                cells.append(draw_label(img, f"{role[0].upper()} {t}"))
            rows.append(np.concatenate(cells, axis=1))
        header = np.full((20, rows[0].shape[1], 3), 32, np.uint8)
        header = draw_label(header, title)
        blocks.append(np.concatenate([header, *rows], axis=0))
        progress.update(b + 1, len(centres), message=f"closure {b + 1}/{len(centres)}")
    sheet = np.concatenate(blocks, axis=0)
    output = Path(output)
    ok, png = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    if not ok:
        raise VdubError(f"cannot encode the contact sheet for {output}")
    with atomic_path(output, suffix=".png", replace=overwrite) as tmp:
        tmp.write_bytes(png.tobytes())  # Python's write says why it failed (disk full), imwrite only "False"
    return output
