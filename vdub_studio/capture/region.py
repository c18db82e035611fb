"""Tracking faces on a square region around each face instead of the whole frame.

Given the whole frame, MediaPipe's FaceLandmarker works on all of it: the
frame is converted to RGB and copied, and with fewer faces than it may report
(three here) its face detector looks at the whole frame on every frame. At
1080p and above that work grows with the frame, not with the face.
:class:`RegionTracker` keeps the work per frame independent of the frame size
(docs/architecture.md, "Face capture"):

- **Search**: the whole frame, halved until its longer side is at most
  :data:`SEARCH_SIDE` (MediaPipe's detector looks at 128 px anyway), on the first frame, whenever a followed face is lost,
  and every :data:`SEARCH_EVERY` frames while fewer faces than ``max_faces``
  are followed (so a face that walks in is found within that many frames).
  Each face found that no region follows yet gets a region. A region that
  is the whole frame is a search in itself: the faces it shows get
  regions, and no separate search is made.
  Regions with the same square share one look per frame.
- **Region**, one per followed face: a square of :data:`MARGIN` times the
  face's landmark box (moved inside the frame, at most the frame's shorter
  side), halved until it is at most :data:`CROP_SIDE` pixels (so a picture of
  half that to that; the square is trimmed by a few pixels to a whole
  multiple, :func:`picture_square`, so that its planes are averaged 2 x 2 and
  converted with no swscale pass, which at 2160p costs a third of scaling to
  exactly :data:`CROP_SIDE`); a frame no larger
  than :data:`CROP_SIDE` on its longer side is given whole (nothing would be
  saved, and MediaPipe sees exactly what whole-frame tracking gave it). Only that square is
  converted (from the decoder's own pixel format, :mod:`vdub_studio.media.analysis`)
  and given to the landmarker. The square stays put while the face's box keeps
  :data:`KEEP_BORDER` of its side clear of each edge and the face's size
  stays within :data:`KEEP_SIZE` of the one it was made for; otherwise it is
  placed again around the face's last landmarks.
- A region in which the landmarker finds no face is *lost*: it is dropped and
  the same frame is searched at once. Two regions that end on the same face
  are merged.

The landmarker runs in IMAGE mode. With more faces allowed than it follows,
MediaPipe's VIDEO mode detects afresh on every frame and gives exactly the
IMAGE-mode result (checked on the shared clips), so nothing of its
frame-to-frame state is lost, and one stateless landmarker serves the search
and every region. (With a single face allowed, VIDEO mode would instead smooth
the landmarks over time in the picture's own coordinates, which a square that
moves would turn into lag.)

Landmarks come back normalised to the picture given: ``x`` and ``y`` in
``[0, 1]`` of its width and height, ``z`` in units of its width. A square of
side ``side`` at ``(x0, y0)`` maps them to frame pixels as
``(x0 + x * side, y0 + y * side, z * side)``, the convention of the
whole-frame path (``z`` scaled by the frame's width). MediaPipe's facial
transformation matrix places the face in a virtual camera whose field of view
spans the picture it was given; :func:`frame_transform` moves it into the
whole frame's camera (same rotation; the face's origin at the same pixel and
at the same scale), as :func:`~vdub_studio.capture.camera.project_tracker`
expects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vdub_studio.capture.camera import TRACKER_VERTICAL_FOV_DEG
from vdub_studio.capture.landmarker import N_BLENDSHAPES, N_LANDMARKS, Detections, VideoLandmarker
from vdub_studio.core.face_geometry import N_VERTICES
from vdub_studio.media.analysis import frame_size, halved, resized, square_crop

#: Side of a region's square around a face, in face sizes (the longer side of the landmarks' box).
MARGIN = 2.2
#: Largest side (pixels) of the picture a region's landmarker is given (the model's input is 256); the
#: square is halved until it is no larger.
CROP_SIDE = 512
#: Longer side (pixels) of the shrunk whole frame a search looks at, at most (the frame is halved until it is).
SEARCH_SIDE = 640
#: With fewer faces followed than asked for, the whole frame is searched this often (frames).
SEARCH_EVERY = 25
#: A square stays while the face's box keeps this fraction of its side clear of each edge ...
KEEP_BORDER = 0.1
#: ... and the face's size is within this factor of the one the square was made for.
KEEP_SIZE = 1.15
#: Regions whose faces' boxes overlap more than this (intersection over union) are merged.
SAME_FACE_IOU = 0.5


def _box(points: np.ndarray) -> np.ndarray:
    p = points[:N_VERTICES, :2]
    return np.concatenate([p.min(axis=0), p.max(axis=0)]).astype(np.float64)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def place_square(box: np.ndarray, width: int, height: int, margin: float = MARGIN) -> tuple[int, int, int]:
    """``(x0, y0, side)`` of the square a region gives the face with landmark box ``box``.

    The square is ``margin`` face sizes wide, centred on the box, moved inside
    the frame and no larger than it; ``x0``, ``y0`` and ``side`` are even (whole
    chroma samples of a subsampled frame).

    Examples
    --------
    >>> place_square(np.array([900.0, 400.0, 1200.0, 750.0]), 1920, 1080)
    (664, 190, 770)
    >>> place_square(np.array([100.0, 100.0, 400.0, 400.0]), 512, 512)
    (0, 0, 512)
    """
    size = max(box[2] - box[0], box[3] - box[1], 1.0)
    limit = min(width, height) & ~1
    side = min(max(int(round(margin * size)) & ~1, 16), limit)
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    x0 = int(round(cx - side / 2)) & ~1
    y0 = int(round(cy - side / 2)) & ~1
    x0 = min(max(x0, 0), (width - side) & ~1)
    y0 = min(max(y0, 0), (height - side) & ~1)
    return x0, y0, side


def picture_side(side: int, crop_side: int = CROP_SIDE) -> int:
    """Side of the picture the landmarker is given for a square of ``side``: ``side`` halved until it is at
    most ``crop_side`` (so between half of ``crop_side`` and ``crop_side``, or ``side`` itself when small).

    Examples
    --------
    >>> picture_side(1536), picture_side(768), picture_side(400)
    (384, 384, 400)
    """
    out = int(side)
    while out > crop_side:
        out //= 2
    return out


def picture_square(x0: int, y0: int, side: int, width: int, height: int,
                   crop_side: int = CROP_SIDE) -> tuple[int, int, int]:
    """``(x0, y0, side)`` trimmed (by less than one picture pixel on each side, and kept centred and even) to a
    whole power-of-two multiple of its picture's side, so that the picture is the square's planes halved
    and converted with no other scaling (:func:`~vdub_studio.media.analysis.square_crop`).

    Examples
    --------
    >>> picture_square(664, 40, 1030, 1920, 1080)
    (664, 40, 1028)
    >>> picture_square(1150, 310, 1542, 3840, 2160)
    (1150, 310, 1540)
    >>> picture_square(100, 100, 400, 1920, 1080)
    (100, 100, 400)
    """
    steps, out = 0, int(side)
    while out > crop_side:
        out, steps = out // 2, steps + 1
    if not steps:
        return int(x0), int(y0), int(side)
    trimmed = out << steps
    shift = ((side - trimmed) // 2) & ~1
    x0 = min(max(int(x0) + shift, 0), (width - trimmed) & ~1)
    y0 = min(max(int(y0) + shift, 0), (height - trimmed) & ~1)
    return x0, y0, trimmed


def frame_transform(m: np.ndarray, x0: float, y0: float, side: float, width: int, height: int) -> np.ndarray:
    """A facial transformation matrix from a square crop's virtual camera moved into the whole frame's.

    The rotation is kept; the translation is chosen so that the face's origin
    projects to the same frame pixel and at the same scale (pixels per cm)
    through the frame's camera (vertical field of view
    :data:`~vdub_studio.capture.camera.TRACKER_VERTICAL_FOV_DEG` over the
    frame's height, principal point at its centre) as it did through the
    crop's (the same field of view over the crop's side).
    """
    out = np.array(m, np.float64, copy=True)
    tx, ty, tz = out[:3, 3]
    depth = -tz
    if not depth > 0:
        return out.astype(np.float32)
    focal = 1.0 / math.tan(math.radians(TRACKER_VERTICAL_FOV_DEG) / 2)
    u = (focal * tx / depth + 1) / 2 * side + x0          # frame pixel of the origin
    v = (1 - focal * ty / depth) / 2 * side + y0
    depth_f = depth * height / side                      # same pixels per cm with the frame's focal length
    x_ndc, y_ndc = 2 * u / width - 1, 1 - 2 * v / height
    out[:3, 3] = (x_ndc * depth_f * width / (height * focal), y_ndc * depth_f / focal, -depth_f)
    return out.astype(np.float32)


def refit_translation(m: np.ndarray, pixels: np.ndarray, vertices: np.ndarray, weights: np.ndarray, width: int,
                      height: int) -> np.ndarray:
    """``m`` with its translation re-fitted so that ``vertices`` project onto ``pixels`` in the frame's camera.

    The rotation block is kept. With the frame's camera of
    :func:`~vdub_studio.capture.camera.project_tracker` (focal length
    ``F = f * height / 2`` pixels, principal point at the frame centre), a
    point ``q = R p + t`` projects to ``u = width / 2 + F q_x / -q_z`` and
    ``v = height / 2 - F q_y / -q_z``; multiplied out by the depth, both are
    linear in ``t``, so the weighted least-squares translation is one 3 x 3
    solve. :func:`frame_transform`'s estimate is kept when the fit is
    degenerate or puts the face behind the camera.

    Parameters
    ----------
    m : ndarray, shape (4, 4)
        A transformation matrix in the frame's camera (:func:`frame_transform`).
    pixels : ndarray, shape (n, >=2)
        Frame pixels of the points.
    vertices : ndarray, shape (n, 3)
        The same points on the canonical face (cm).
    weights : ndarray, shape (n,)
    width, height : int
        Frame size.
    """
    focal = 1.0 / math.tan(math.radians(TRACKER_VERTICAL_FOV_DEG) / 2) * height / 2
    rp = np.asarray(vertices, np.float64) @ np.asarray(m, np.float64)[:3, :3].T
    du = np.asarray(pixels[:, 0], np.float64) - width / 2
    dv = np.asarray(pixels[:, 1], np.float64) - height / 2
    # u: du * (-(rp_z + t_z)) = F (rp_x + t_x)  ->  F t_x + du t_z = -F rp_x - du rp_z
    # v: dv * (-(rp_z + t_z)) = -F (rp_y + t_y) ->  -F t_y + dv t_z = F rp_y - dv rp_z
    n = len(rp)
    a = np.zeros((2 * n, 3))
    a[:n, 0], a[:n, 2] = focal, du
    a[n:, 1], a[n:, 2] = -focal, dv
    b = np.concatenate([-focal * rp[:, 0] - du * rp[:, 2], focal * rp[:, 1] - dv * rp[:, 2]])
    w = np.sqrt(np.concatenate([weights, weights]).astype(np.float64))
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        return np.asarray(m, np.float32)
    t, *_ = np.linalg.lstsq(a * w[:, None], b * w, rcond=None)
    if not (np.isfinite(t).all() and t[2] < 0):
        return np.asarray(m, np.float32)
    out = np.array(m, np.float64, copy=True)
    out[:3, 3] = t
    return out.astype(np.float32)


@dataclass
class _Region:
    square: tuple[int, int, int, int]     # (x0, y0, width, height): a square, or the whole frame
    made_for: float                       # the face size the square was made for
    last: np.ndarray | None = None        # the face's last pixel landmarks
    box: np.ndarray = field(default_factory=lambda: np.zeros(4))
    blend: np.ndarray | None = None       # ... and its blendshapes and matrix (whole-frame camera)
    matrix: np.ndarray | None = None


class RegionTracker:
    """Follows up to ``max_faces`` faces through a clip, each on a square around it (see the module docstring).

    Parameters
    ----------
    model_path : path
        The FaceLandmarker bundle.
    max_faces : int
        Most faces followed at once.
    crop_side, search_side, search_every, margin :
        See :data:`CROP_SIDE`, :data:`SEARCH_SIDE`, :data:`SEARCH_EVERY`, :data:`MARGIN`.
    mesh : CanonicalMesh, optional
        With it, each matrix's translation is re-fitted on the mesh's rigid
        points in the whole frame's camera (:func:`refit_translation`), which
        reprojects the canonical face onto the landmarks as closely as
        MediaPipe's whole-frame matrices do; without it, :func:`frame_transform` alone.

    Attributes
    ----------
    searches : int
        Whole-frame searches made so far.
    """

    def __init__(self, model_path, *, max_faces: int = 3, crop_side: int = CROP_SIDE,
                 search_side: int = SEARCH_SIDE, search_every: int = SEARCH_EVERY, margin: float = MARGIN,
                 mesh=None) -> None:
        if max_faces < 1:
            raise ValueError(f"max_faces must be at least 1, got {max_faces}")
        self._model = model_path
        self._max = int(max_faces)
        self._crop = int(crop_side)
        self._search_side = int(search_side)
        self._every = max(int(search_every), 1)
        self._margin = float(margin)
        self._mesh = mesh
        self._regions: list[_Region] = []
        self._lm: VideoLandmarker | None = None
        self._since_search = 0
        self.searches = 0

    def _landmarker(self) -> VideoLandmarker:
        if self._lm is None:
            self._lm = VideoLandmarker(self._model, max_faces=self._max, video=False)
        return self._lm

    def close(self) -> None:
        """Release the landmarker."""
        if self._lm is not None:
            self._lm.close()
        self._regions, self._lm = [], None

    def __enter__(self) -> "RegionTracker":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- per frame --------------------------------------------------------------------------------------------
    def _search(self, frame, width: int, height: int) -> list[np.ndarray]:
        """Landmark boxes (frame pixels) of the faces in the whole frame, shrunk."""
        small, _ = halved(frame, self._search_side)
        det = self._landmarker().detect(small, 0)
        self.searches += 1
        self._since_search = 0
        return [_box(p * np.float32([width, height, 1.0])) for p in det.landmarks]

    def _add_regions(self, boxes: list[np.ndarray], width: int, height: int) -> list[_Region]:
        added = []
        for b in boxes:
            if len(self._regions) >= self._max:
                break
            if any(_iou(b, r.box) > SAME_FACE_IOU * 0.6 for r in self._regions):
                continue
            r = _Region(self._place(b, width, height),
                        made_for=float(max(b[2] - b[0], b[3] - b[1])), box=b)
            self._regions.append(r)
            added.append(r)
        return added

    def _keep_or_move(self, r: _Region, width: int, height: int) -> None:
        """Keep the region's square while it still suits the face (see the module docstring), else place it again."""
        b = r.box
        if self._whole(r.square, width, height):
            return   # a frame no larger than the landmarker's picture is always given whole
        x0, y0, side, _ = r.square
        size = float(max(b[2] - b[0], b[3] - b[1]))
        border = KEEP_BORDER * side
        inside = (b[0] >= x0 + border or x0 == 0) and (b[1] >= y0 + border or y0 == 0) \
            and (b[2] <= x0 + side - border or x0 + side >= width - 1) \
            and (b[3] <= y0 + side - border or y0 + side >= height - 1)
        capped = side >= (min(width, height) & ~1) and size * self._margin >= side
        sized = capped or (r.made_for / KEEP_SIZE <= size <= r.made_for * KEEP_SIZE)
        if not (inside and sized):
            r.square = self._place(b, width, height)
            r.made_for = size

    def _place(self, box: np.ndarray, width: int, height: int) -> tuple[int, int, int, int]:
        """The region for a face with landmark box ``box``: the whole frame when it is no larger than the
        landmarker's picture (nothing to save, and MediaPipe sees what it always saw), else its square,
        trimmed to a whole number of its picture's pixels (:func:`picture_square`)."""
        if max(width, height) <= self._crop:
            return 0, 0, width, height
        x0, y0, side = picture_square(*place_square(box, width, height, self._margin), width, height, self._crop)
        return x0, y0, side, side

    @staticmethod
    def _whole(square: tuple[int, int, int, int], width: int, height: int) -> bool:
        return tuple(square) == (0, 0, width, height)

    def _look(self, frame, square: tuple[int, int, int, int], width: int, height: int) -> Detections:
        """The landmarker's faces in one region of this frame (each region's picture looked at once per frame)."""
        det = self._seen.get(square)
        if det is None:
            x0, y0, bw, bh = square
            if bw == bh:
                picture = square_crop(frame, x0, y0, bw, picture_side(bw, self._crop))
            else:   # the whole frame, small enough already
                picture = resized(frame, bw, bh)
            det = self._landmarker().detect(picture, 0)
            self._seen[square] = det
            if self._whole(square, width, height):
                self._since_search = 0   # the picture was the whole frame: this look was a search too
        return det

    def _adopt(self, width: int, height: int) -> list[_Region]:
        """Regions for the faces a whole-frame square showed that no region follows yet."""
        boxes = []
        for square, det in self._seen.items():
            if self._whole(square, width, height):
                boxes += [_box(p * np.float32([width, height, width])) for p in det.landmarks]
        return self._add_regions(boxes, width, height) if boxes else []

    def _track(self, r: _Region, frame, width: int, height: int) -> bool:
        """Track region ``r`` in ``frame``; False when its face is lost."""
        x0, y0, bw, bh = r.square
        det = self._look(frame, r.square, width, height)
        if not det.count:
            return False
        k = det.landmarks.shape[0]
        px = det.landmarks * np.float32([bw, bh, bw]) + np.float32([x0, y0, 0.0])
        if k > 1:   # another face reaching into the square: keep the one nearest this region's
            want = (r.box[:2] + r.box[2:]) / 2
            centres = [(_box(p)[:2] + _box(p)[2:]) / 2 for p in px]
            j = int(np.argmin([np.hypot(*(c - want)) for c in centres]))
        else:
            j = 0
        r.last = px[j]
        r.box = _box(px[j])
        r.blend = det.blendshapes[j]
        if self._whole(r.square, width, height):   # the whole frame: MediaPipe's own matrix
            r.matrix = det.transforms[j]
            return True
        r.matrix = frame_transform(det.transforms[j], x0, y0, bw, width, height)
        if self._mesh is not None:
            ids = self._mesh.procrustes_ids
            r.matrix = refit_translation(r.matrix, r.last[ids], self._mesh.vertices[ids], self._mesh.procrustes_weights,
                                         width, height)
        return True

    def detect(self, frame, timestamp_ms: int) -> Detections:
        """The followed faces in one frame, in frame pixels.

        Parameters
        ----------
        frame : ndarray (h, w, 3) uint8 RGB, or av.VideoFrame
            The frame (a decoded frame is converted only where a region or a search looks).
        timestamp_ms : int
            The frame's time (kept for the whole-frame landmarker's interface; IMAGE mode needs none).

        Returns
        -------
        Detections
            ``landmarks`` in pixels (x, y, and z in the same pixel units), one
            entry per followed face, in no particular order; ``transforms`` in the
            whole frame's virtual camera.
        """
        width, height = frame_size(frame)
        self._since_search += 1
        self._seen: dict[tuple[int, int, int], Detections] = {}
        searched = adopted = False
        if not self._regions or (len(self._regions) < self._max and self._since_search > self._every):
            self._add_regions(self._search(frame, width, height), width, height)
            searched = True
        done: list[_Region] = []
        pending = list(self._regions)
        while pending:
            lost = False
            for r in pending:
                if r.last is not None:
                    self._keep_or_move(r, width, height)
                if self._track(r, frame, width, height):
                    if any(_iou(r.box, o.box) > SAME_FACE_IOU for o in done):
                        lost = True   # two regions on one face: keep the first
                        self._drop(r)
                    else:
                        done.append(r)
                else:
                    lost = True
                    self._drop(r)
            pending = []
            if lost and not searched:
                pending = self._add_regions(self._search(frame, width, height), width, height)
                searched = True
            if not pending and not adopted:
                pending, adopted = self._adopt(width, height), True
        if not done:
            return Detections(np.zeros((0, N_LANDMARKS, 3), np.float32), np.zeros((0, N_BLENDSHAPES), np.float32),
                              np.zeros((0, 4, 4), np.float32))
        return Detections(np.stack([r.last for r in done]).astype(np.float32),
                          np.stack([r.blend for r in done]).astype(np.float32),
                          np.stack([r.matrix for r in done]).astype(np.float32))

    def _drop(self, r: _Region) -> None:
        self._regions.remove(r)
