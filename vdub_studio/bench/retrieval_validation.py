"""Benchmark ``retrieval-validation``: the paper's retrieval validation (section 7.2).

The same man speaks two GRID sentences: ``grid_id2_vcd_swwp2s`` ("set white
with p two soon") and ``grid_pwij3p`` ("place white in j three please"). One is
the *target* (its frames are the candidates), the other the *control*: its own
mouth geometry plays the synthesised sequence, so the ideal retrieval shows the
control's mouth. For every control frame a target frame is retrieved with four
strategies (:func:`~vdub_studio.synthesis.retrieval.validation.retrieve_strategies`):
closest in time, PCA distance alone, + motion (``w_f = 0``), + frame distance
(the full energy, ``w_b, w_m, w_f = 1, 10, 1000``). Features are the target's
mouth PCA (:func:`~vdub_studio.synthesis.retrieval.mouth_features` on the
canonical mouth region) with the control projected into the same basis and unit.

The retrieved target frame and the control frame are compared after warping
both to a common pose, in two ways (the PSNR of 8-bit RGB, averaged over frames):

- ``crop`` (**primary**): the frame warped by the 2-D similarity that takes the
  frame's pose of the canonical mouth region (the rest mesh's mouth vertices
  placed by the track's rotation, scale and translation; independent of the
  mouth's own shape) onto a fixed frontal layout, then a fixed box around the
  lips, jaw-drop room below. It contains the inner-lip opening: teeth, tongue
  and a wrongly opened mouth all count.
- ``uv``: both frames unwrapped into the canonical mesh's texture space
  (:func:`~vdub_studio.render.texture.unwrap`), compared over the texels of the
  mouth region (triangles with all corners within 1.2 cm of a lip landmark).
  The mesh closes the mouth with a strip of triangles of almost no UV area, so
  this measure excludes the opening; it compares the lips and skin surface
  point for point.

Each measure is reported raw and with a per-clip colour normalisation: the
target's mouth-region pixels are mapped by one per-channel affine (mean / std
over the whole target clip) onto the control's statistics over the whole
control clip, never per frame (which would hide errors). ``oracle`` is the best
target frame per control frame under the same measure (an upper bound no
retrieval can beat).

Both directions run (each clip once as target); the top-level figures
``psnr_closest_in_time``, ``psnr_pca``, ``psnr_pca_motion``, ``psnr_full`` and
``psnr_oracle`` are the mean of the two for the primary measure,
colour-normalised; ``secondary`` holds the same for ``uv``,
``without_colour_normalisation`` the raw primary measure, ``summaries`` all four
combinations, and ``repeat_fraction`` / ``jump_fraction`` the step statistics of
each strategy. ``w_f_sweep`` re-solves with other frame-term weights; scaling
the feature unit by ``c`` equals dividing ``w_f`` by ``c``, so each row also
names the equivalent ``motion_unit`` of the full energy: the check of the unit
calibration that ``docs/retrieval.md`` asks for. Per direction (``directions``): the
number of frames and candidates, the PCA components, ``paired`` (mean and
block standard error of the per-frame PSNR difference of ``full`` against each
other strategy, primary measure: how much of a difference is noise), ``flicker``
(mean absolute frame-to-frame change of the retrieved crops, and of the
control's own) and ``temporal_error`` (mean absolute difference of the retrieved
and the control's frame-to-frame changes: the image-space motion mismatch that
the motion and frame terms address, which per-frame PSNR cannot see), the energy of each
strategy's indices under the full energy, the repeat / advance / jump
fractions, the sweep and the retrieved frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from vdub_studio.core.errors import MediaError, VdubError
from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress

PAIR = ("grid_id2_vcd_swwp2s.mpg", "grid_pwij3p.mpg")
#: The paper's mean PSNR (dB) per strategy on its data (section 7.2).
PAPER_DB = {"closest_in_time": 22.0, "pca": 28.0, "pca_motion": 28.2, "full": 28.6}
PRIMARY = "crop"
MEASURES = ("crop", "uv")
VARIANTS = ("raw", "colour_matched")
#: Crop box margins around the rest lips, in cm: sides, above, below (room for the jaw).
CROP_MARGIN_CM = (0.6, 0.5, 1.3)
#: Mouth-region radius (cm) around the lip landmarks, for features and the UV mask.
REGION_RADIUS_CM = 1.2
UV_SIZE = 256
#: The full energy's weights (w_b, w_m, w_f), the paper's.
WEIGHTS = (1.0, 10.0, 1000.0)
#: Frame-term weights of the sweep (w_b = 1, w_m = 10): scaling the feature unit by ``c``
#: is the same as dividing ``w_f`` by ``c``, so this is also a sweep of the unit.
W_F_SWEEP = (0.0, 100.0, 300.0, 1000.0, 3000.0, 10000.0)


@dataclass(frozen=True)
class Layout:
    """The common frame of the comparison, fixed for a pair of clips.

    Attributes
    ----------
    region : ndarray of int
        Mouth-region vertex ids (features and UV mask).
    anchor_rest : ndarray, shape (a, 3)
        Rest positions (cm) of the vertices whose posed positions define each
        frame's similarity (the mouth region of the canonical mesh).
    anchor_ref : ndarray, shape (a, 2)
        Their positions in the crop (pixels).
    crop_size : (int, int)
        Width and height of the crop.
    texture_space : TextureSpace
    uv_box : (int, int, int, int)
        ``(x0, y0, x1, y1)`` of the mouth texels in texture space.
    uv_mask : ndarray of bool, shape (y1 - y0, x1 - x0)
        Mouth-region texels (the opening strip excluded).
    """

    region: np.ndarray
    anchor_rest: np.ndarray
    anchor_ref: np.ndarray
    crop_size: tuple[int, int]
    texture_space: object
    uv_box: tuple[int, int, int, int]
    uv_mask: np.ndarray


def make_layout(rest_vertices: np.ndarray, uv: np.ndarray, triangles: np.ndarray, *,
                px_per_cm: float, uv_size: int = UV_SIZE) -> Layout:
    """Build the common frame from the canonical mesh and the crop resolution.

    Parameters
    ----------
    rest_vertices : ndarray, shape (468, 3)
        Canonical mesh (cm, y up).
    uv, triangles : ndarray
        Its texture coordinates and triangles.
    px_per_cm : float
        Crop resolution (use about the clips' own, ``FaceTrack.scale``).
    uv_size : int
        Texture side in texels.

    Returns
    -------
    Layout
    """
    from vdub_studio.render.mouth import mouth_opening
    from vdub_studio.render.texture import TextureSpace
    from vdub_studio.core.face_geometry import LIP_INDICES
    from vdub_studio.synthesis.retrieval import mouth_region_indices

    if not (np.isfinite(px_per_cm) and px_per_cm > 0):
        raise VdubError(f"crop resolution must be a positive number of pixels per cm, got {px_per_cm}.")
    rest = np.asarray(rest_vertices, dtype=np.float64)
    region = mouth_region_indices(rest, radius=REGION_RADIUS_CM)
    lips = rest[list(LIP_INDICES)]
    sx, top, below = CROP_MARGIN_CM
    x0, x1 = lips[:, 0].min() - sx, lips[:, 0].max() + sx
    y_top, y_bot = lips[:, 1].max() + top, lips[:, 1].min() - below
    width = int(np.ceil((x1 - x0) * px_per_cm))
    height = int(np.ceil((y_top - y_bot) * px_per_cm))
    anchor_ref = np.stack([(rest[region, 0] - x0) * px_per_cm, (y_top - rest[region, 1]) * px_per_cm], axis=1)

    tris = np.asarray(triangles)
    ts = TextureSpace.build(uv, tris, size=uv_size)
    inside = np.isin(tris, region).all(axis=1) & ~mouth_opening(tris)
    texels = np.isin(ts.triangle, np.flatnonzero(inside)) & ts.mask
    rows, cols = np.nonzero(texels)
    if rows.size == 0:
        raise VdubError("the mouth region covers no texels of the texture space.")
    box = (int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1)
    return Layout(region=region, anchor_rest=rest[region], anchor_ref=anchor_ref, crop_size=(width, height),
                  texture_space=ts, uv_box=box, uv_mask=texels[box[1]:box[3], box[0]:box[2]].copy())


@dataclass(frozen=True)
class MouthViews:
    """Pose-normalised mouth images of one clip's valid frames (small, not whole frames).

    Attributes
    ----------
    frames : ndarray of int
        Timeline frame of each row.
    crop, crop_valid : ndarray, shape (f, h, w, 3) float32 in [0, 255]; (f, h, w) bool
    uv, uv_valid : ndarray, shape (f, hu, wu, 3) float32 in [0, 255]; (f, hu, wu) bool
    """

    frames: np.ndarray
    crop: np.ndarray
    crop_valid: np.ndarray
    uv: np.ndarray
    uv_valid: np.ndarray


def frame_similarity(track: FaceTrack, t: int, layout: Layout) -> np.ndarray:
    """The 2x3 similarity taking frame ``t`` of ``track`` to the crop.

    It depends on the frame's pose only (``track.rotation``, ``scale``,
    ``translation``), not on the shape of its mouth: the rest mouth region is
    placed by the pose, and the similarity maps those points onto the layout.
    """
    from vdub_studio.synthesis.retrieval.validation import fit_similarity_2d

    rest = np.asarray(layout.anchor_rest, dtype=np.float64)
    rot = np.asarray(track.rotation[t], np.float64)
    posed = float(track.scale[t]) * rest @ rot.T + np.asarray(track.translation[t], np.float64)
    return fit_similarity_2d(posed[:, :2], layout.anchor_ref)


def extract_views(path: Path, track: FaceTrack, layout: Layout, *, progress: Progress | None = None) -> MouthViews:
    """Stream the clip and keep, per valid frame, its pose-normalised mouth crop and UV patch.

    Parameters
    ----------
    path : Path
        The clip ``track`` was captured from.
    track : FaceTrack
    layout : Layout
    progress : Progress, optional

    Returns
    -------
    MouthViews
    """
    from vdub_studio.media import iter_frames
    from vdub_studio.render.raster import rasterise
    from vdub_studio.render.texture import unwrap

    progress = progress or null_progress()
    w, h = layout.crop_size
    x0, y0, x1, y1 = layout.uv_box
    ts = layout.texture_space
    frames, crops, crop_ok, uvs, uv_ok = [], [], [], [], []
    for t, rgb in iter_frames(path, progress=progress):
        if t >= track.n_frames or not track.valid[t]:
            continue
        M = frame_similarity(track, t, layout)
        crops.append(cv2.warpAffine(rgb, M, (w, h), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(np.float32))
        ones = np.full(rgb.shape[:2], 255, np.uint8)
        crop_ok.append(cv2.warpAffine(ones, M, (w, h), flags=cv2.INTER_LINEAR,
                                      borderMode=cv2.BORDER_CONSTANT, borderValue=0) == 255)
        v_px = np.asarray(track.landmarks[t, : len(ts.uv)], dtype=np.float32)
        raster = rasterise(v_px, ts.triangles, width=rgb.shape[1], height=rgb.shape[0])
        tex, ok = unwrap(rgb, v_px, ts, raster=raster)
        uvs.append(tex[y0:y1, x0:x1] * 255.0)
        uv_ok.append(ok[y0:y1, x0:x1])
        frames.append(t)
    if not frames:
        raise MediaError(f"{path} has no frame with a tracked face.")
    return MouthViews(frames=np.asarray(frames), crop=np.stack(crops), crop_valid=np.stack(crop_ok),
                      uv=np.stack(uvs), uv_valid=np.stack(uv_ok))


@dataclass(frozen=True)
class Clip:
    """One clip of the pair: its name, track and mouth views."""

    name: str
    track: FaceTrack
    views: MouthViews


def _mean(a: np.ndarray) -> float:
    return round(float(np.mean(a)), 3)


def _equivalent_unit(w_f: float, w_f_full: float) -> float | None:
    """The feature unit (``mouth_features(motion_unit=)``) at which ``w_f_full`` acts like ``w_f``.

    Scaling every feature by ``c`` scales the feature and motion terms by ``c``, so
    the optimum with weight ``w_f`` at the default unit equals the optimum with
    ``w_f_full`` at ``c = w_f_full / w_f`` times the unit. None for ``w_f = 0``.
    """
    from vdub_studio.synthesis.retrieval import MOTION_UNIT

    return None if w_f <= 0 else round(MOTION_UNIT * w_f_full / w_f, 1)


def _flicker(patches: np.ndarray, mask: np.ndarray) -> float:
    """Mean absolute frame-to-frame change (8-bit levels) of a patch sequence inside ``mask``."""
    if len(patches) < 2:
        return float("nan")
    return round(float(np.mean(np.abs(np.diff(patches[:, mask], axis=0)))), 3)


def _temporal_error(retrieved: np.ndarray, control: np.ndarray, mask: np.ndarray) -> float:
    """Mean ``|(R_t - R_t-1) - (C_t - C_t-1)|`` inside ``mask``: image-space motion mismatch (8-bit levels)."""
    if len(control) < 2:
        return float("nan")
    dr = np.diff(retrieved[:, mask], axis=0)
    dc = np.diff(control[:, mask], axis=0)
    return round(float(np.mean(np.abs(dr - dc))), 3)


def paired_difference(a: np.ndarray, b: np.ndarray, *, block: int = 5) -> dict:
    """Mean of the per-frame differences ``a - b`` (dB) and its standard error.

    Neighbouring frames are correlated, so the error is that of the means of
    consecutive blocks of ``block`` frames (a block bootstrap's normal
    approximation); NaN with fewer than two blocks.
    """
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    k = len(d) // block
    se = float("nan")
    if k >= 2:
        means = d[: k * block].reshape(k, block).mean(axis=1)
        se = float(means.std(ddof=1) / np.sqrt(k))
    return {"mean": round(float(d.mean()), 3), "se": round(se, 3)}


def compare(target: Clip, control: Clip, layout: Layout, *, weights=WEIGHTS,
            progress: Progress | None = None) -> dict:
    """Retrieve the control's frames from the target with every strategy and score them.

    Parameters
    ----------
    target, control : Clip
        Candidates and the sequence to reproduce (same person).
    layout : Layout
        The common frame both clips' views were extracted in.
    weights : (w_b, w_m, w_f)
        The full energy's weights.
    progress : Progress, optional

    Returns
    -------
    dict
        ``psnr[measure][variant][strategy]`` (mean dB), ``oracle[measure][variant]``,
        ``steps[strategy]`` (:func:`~vdub_studio.synthesis.retrieval.validation.step_fractions`),
        ``energy[strategy]`` (under the full energy), ``frames``, ``candidates``,
        ``pca_components``, ``indices[strategy]`` (timeline frames of the target), and on
        the primary measure, colour-normalised: ``paired`` (:func:`paired_difference` of
        ``full`` against each other strategy), ``flicker``, ``temporal_error`` and
        ``w_f_sweep`` (see the module docstring).
    """
    from vdub_studio.synthesis.retrieval import mouth_features, retrieval_energy, solve_retrieval
    from vdub_studio.synthesis.retrieval.validation import (
        STRATEGIES,
        colour_stats,
        match_colour,
        psnr_matrix,
        retrieve_strategies,
        step_fractions,
    )

    progress = progress or null_progress()
    tv, cv = target.views, control.views
    geo_t = np.asarray(target.track.canonical, np.float64)[tv.frames][:, layout.region]
    geo_c = np.asarray(control.track.canonical, np.float64)[cv.frames][:, layout.region]
    pca = mouth_features(geo_t)
    P_S = pca.project(geo_c)
    picks = retrieve_strategies(pca.features, P_S, weights=weights, progress=progress.sub(0.0, 0.6))

    psnr: dict = {}
    oracle: dict = {}
    scored = {}
    for measure in MEASURES:
        T = getattr(tv, measure)
        C = np.clip(getattr(cv, measure), 0, 255)
        base = layout.uv_mask if measure == "uv" else np.ones(C.shape[1:3], bool)
        mask = base & getattr(tv, f"{measure}_valid").all(0) & getattr(cv, f"{measure}_valid").all(0)
        if not mask.any():
            raise VdubError(f"no {measure} pixel of the mouth is visible in every frame of both clips.")
        psnr[measure], oracle[measure] = {}, {}
        for variant in VARIANTS:
            Tv = T if variant == "raw" else match_colour(T, colour_stats(T, mask), colour_stats(C, mask))
            Tv = np.clip(Tv, 0, 255)
            table = psnr_matrix(C, Tv, mask)
            rows = np.arange(table.shape[0])
            psnr[measure][variant] = {s: _mean(table[rows, picks[s]]) for s in STRATEGIES}
            oracle[measure][variant] = _mean(table.max(axis=1))
            scored[measure, variant] = (table, Tv, C, mask)

    # the primary measure: temporal figures, the w_f sweep and paired differences
    table, Tp, Cp, mask = scored[PRIMARY, "colour_matched"]
    rows = np.arange(table.shape[0])
    flicker = {s: _flicker(Tp[picks[s]], mask) for s in STRATEGIES}
    flicker["control"] = _flicker(Cp, mask)
    temporal = {s: _temporal_error(Tp[picks[s]], Cp, mask) for s in STRATEGIES}
    w_b, w_m, w_f = weights
    sweep = []
    for wf in W_F_SWEEP:
        idx = solve_retrieval(pca.features, P_S, w_b=w_b, w_m=w_m, w_f=wf).indices
        st = step_fractions(idx)
        sweep.append({"w_f": wf, "motion_unit": _equivalent_unit(wf, w_f),
                      "psnr": _mean(table[rows, idx]), "temporal_error": _temporal_error(Tp[idx], Cp, mask),
                      "repeat": st["repeat"], "jump": st["jump"]})
    per_frame = {s: table[rows, picks[s]] for s in STRATEGIES}
    paired = {f"full_minus_{s}": paired_difference(per_frame["full"], per_frame[s])
              for s in STRATEGIES if s != "full"}
    progress.update(1.0, 1.0, "retrieval validation: scored")
    return {
        "target": target.name,
        "control": control.name,
        "frames": int(P_S.shape[0]),
        "candidates": int(pca.features.shape[0]),
        "pca_components": pca.n_components,
        "psnr": psnr,
        "oracle": oracle,
        "steps": {s: step_fractions(picks[s]) for s in STRATEGIES},
        "paired": paired,
        "flicker": flicker,
        "temporal_error": temporal,
        "w_f_sweep": sweep,
        "energy": {s: round(retrieval_energy(pca.features, P_S, picks[s], w_b=w_b, w_m=w_m, w_f=w_f), 1)
                   for s in STRATEGIES},
        "indices": {s: [int(tv.frames[i]) for i in picks[s]] for s in STRATEGIES},
    }


def validate_pair(clip_a: tuple[str, Path, FaceTrack], clip_b: tuple[str, Path, FaceTrack], *,
                  progress: Progress | None = None) -> dict:
    """The validation in both directions on two tracked clips of the same person.

    Parameters
    ----------
    clip_a, clip_b : (name, path, FaceTrack)
        The two clips and their captures (e.g. from ``track_clip``).
    progress : Progress, optional

    Returns
    -------
    dict
        JSON-ready (see the module docstring): ``psnr_closest_in_time``,
        ``psnr_pca``, ``psnr_pca_motion``, ``psnr_full`` (primary measure,
        colour-normalised, mean of both directions), ``secondary`` and
        ``raw`` summaries, ``paper_db``, ``directions`` (per-direction details).
    """
    from vdub_studio.capture import canonical_mesh
    from vdub_studio.synthesis.retrieval.validation import STRATEGIES

    progress = progress or null_progress()
    mesh = canonical_mesh()
    for name, _, track in (clip_a, clip_b):
        if not np.asarray(track.valid).any():
            raise VdubError(f"{name} has no frame with a tracked face.")
    scales = [float(np.nanmedian(np.asarray(c[2].scale)[np.asarray(c[2].valid)])) for c in (clip_a, clip_b)]
    layout = make_layout(mesh.vertices, mesh.uv, mesh.triangles, px_per_cm=max(scales))
    clips = []
    for i, (name, path, track) in enumerate((clip_a, clip_b)):
        views = extract_views(Path(path), track, layout, progress=progress.sub(0.4 * i, 0.4 * (i + 1)))
        clips.append(Clip(name=name, track=track, views=views))
    a, b = clips
    directions = {
        f"{a.name} -> {b.name}": compare(a, b, layout, progress=progress.sub(0.8, 0.9)),
        f"{b.name} -> {a.name}": compare(b, a, layout, progress=progress.sub(0.9, 1.0)),
    }
    runs = list(directions.values())

    def summary(measure: str, variant: str) -> dict:
        out = {f"psnr_{s}": round(float(np.mean([r["psnr"][measure][variant][s] for r in runs])), 3)
               for s in STRATEGIES}
        out["psnr_oracle"] = round(float(np.mean([r["oracle"][measure][variant] for r in runs])), 3)
        return out

    result: dict = {"primary": f"{PRIMARY}, colour_matched", "weights": list(WEIGHTS)}
    result.update(summary(PRIMARY, "colour_matched"))
    result["frames"] = int(sum(r["frames"] for r in runs))
    result["secondary"] = {"measure": "uv, colour_matched", **summary("uv", "colour_matched")}
    result["without_colour_normalisation"] = {"measure": f"{PRIMARY}, raw", **summary(PRIMARY, "raw")}
    result["summaries"] = {f"{m}, {v}": summary(m, v) for m in MEASURES for v in VARIANTS}
    result["frames_per_direction"] = [r["frames"] for r in runs]
    result["flicker"] = {k: round(float(np.mean([r["flicker"][k] for r in runs])), 3)
                         for k in (*STRATEGIES, "control")}
    result["temporal_error"] = {s: round(float(np.mean([r["temporal_error"][s] for r in runs])), 3)
                                for s in STRATEGIES}
    result["w_f_sweep"] = [
        {"w_f": row[0]["w_f"], "motion_unit": row[0]["motion_unit"], "psnr": round(float(np.mean([r["psnr"] for r in row])), 3),
         "temporal_error": round(float(np.mean([r["temporal_error"] for r in row])), 3),
         "repeat": round(float(np.mean([r["repeat"] for r in row])), 4)}
        for row in zip(*(r["w_f_sweep"] for r in runs))
    ]
    result["repeat_fraction"] = {s: round(float(np.mean([r["steps"][s]["repeat"] for r in runs])), 4)
                                 for s in STRATEGIES}
    result["jump_fraction"] = {s: round(float(np.mean([r["steps"][s]["jump"] for r in runs])), 4)
                               for s in STRATEGIES}
    result["paper_db"] = dict(PAPER_DB)
    result["crop_size"] = list(layout.crop_size)
    result["uv_texels"] = int(layout.uv_mask.sum())
    result["directions"] = directions
    return result


def run(*, testdata: Path, progress: Progress | None = None, pair: tuple[str, str] = PAIR) -> dict:
    """Track the same-person pair and run :func:`validate_pair`; see the module docstring."""
    from vdub_studio.capture import track_clip

    progress = progress or null_progress()
    clips = []
    for i, name in enumerate(pair):
        path = Path(testdata) / "video" / name
        if not path.is_file():
            raise MediaError(f"benchmark clip {path} is missing.")
        clips.append((name, path, track_clip(path, progress=progress.sub(0.3 * i, 0.3 * (i + 1)))))
    out = validate_pair(clips[0], clips[1], progress=progress.sub(0.6, 1.0))
    progress.update(1.0, 1.0, "retrieval validation: done")
    return out
