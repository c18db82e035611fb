"""The mouth interior on the real clips: teeth proxies against the interior of a retrieved frame.

Self-reenactment: the inner mouth of frame ``t`` (inside its own inner-lip
polygon) is filled (a) from the teeth proxies of the shot's teeth frame, posed
and opened as frame ``t``, and (b) from another frame with the nearest
inner-lip gap (at least ``MIN_SEPARATION`` frames away), and compared with the
true interior of frame ``t`` (PSNR). docs/method.md section 6, paper 6.3.
"""

from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from vdub_studio.media import VideoReader
from vdub_studio.render.interior import (
    DEFAULT_MODE,
    best_teeth_frame,
    build_teeth_model,
    draw_cavity,
    inner_lip_polygon,
    render_interior,
)
from vdub_studio.render.interior_warp import polygon_mask, warp_polygon
from vdub_studio.core.face_geometry import INNER_LIPS
from vdub_studio.core.face_geometry import inner_lip_gap

pytestmark = pytest.mark.integration

#: The retrieved frame is at least this far from t (its neighbours are near-copies of it).
MIN_SEPARATION = 3
#: Frames with a smaller inner-lip gap are not scored (too little interior to measure).
MIN_OPENING = 0.05


def psnr(a, b):
    err = np.asarray(a, float) - np.asarray(b, float)
    return float(10 * np.log10(255.0 ** 2 / max(np.mean(err ** 2), 1e-12)))


def blurred(img, sigma):
    return cv2.GaussianBlur(np.asarray(img, np.float32), (0, 0), sigma)


def compare_modes(clip, track, *, max_frames: int = 40) -> dict:
    """Mean PSNR (dB) of each way of filling the inner mouth, over the open frames of a clip.

    ``<mode>`` is the PSNR inside the inner-lip polygon; ``<mode>_lowpass`` the
    same after a Gaussian blur of 3 % of the mouth width on both images (less
    sensitive to a pixel of misregistration of the teeth edges).
    """
    ok = track.valid & ~track.interpolated
    gap = np.where(ok, inner_lip_gap(np.nan_to_num(track.canonical)), -1.0)
    with VideoReader(clip, cache_size=4) as reader:
        teeth_t = best_teeth_frame(track, reader)
        teeth = build_teeth_model(track, reader.frame(teeth_t), teeth_t)
        frames = np.flatnonzero(ok & (gap > MIN_OPENING) & (np.abs(np.arange(track.n_frames) - teeth_t)
                                                                >= MIN_SEPARATION))
        frames = frames[np.linspace(0, len(frames) - 1, min(max_frames, len(frames))).astype(int)]
        keys = ("proxies", "retrieved", "retrieved_shape", "cavity_only")
        scores: dict[str, list[float]] = {k + s: [] for k in keys for s in ("", "_lowpass")}
        # inner-lip shape in the canonical frame (what the retrieval of docs/method.md section 5 matches)
        shape = np.nan_to_num(track.canonical[:, list(INNER_LIPS), :2]).reshape(track.n_frames, -1)
        for t in frames:
            rgb = np.array(reader.frame(t))
            poly = inner_lip_polygon(track.landmarks[t])
            inside = polygon_mask(poly, rgb.shape[:2])
            if inside.sum() < 20:
                continue
            far = ok & (np.abs(np.arange(track.n_frames) - t) >= MIN_SEPARATION)
            j = int(np.flatnonzero(far)[np.argmin(np.abs(gap[far] - gap[t]))])
            src = np.array(reader.frame(j))
            d = np.linalg.norm(shape[far] - shape[t], axis=1)
            k = int(np.flatnonzero(far)[np.argmin(d)])
            src_k = np.array(reader.frame(k))
            a = render_interior(rgb, synth_inner_lip_px=poly, opening=gap[t], mode="proxies", teeth=teeth,
                                synth_canonical=track.canonical[t], rotation=track.rotation[t],
                                scale=track.scale[t], translation=track.translation[t])
            b = render_interior(rgb, synth_inner_lip_px=poly, opening=gap[t], mode="retrieved",
                                retrieved_frame=src, retrieved_inner_lip_px=inner_lip_polygon(track.landmarks[j]),
                                retrieved_opening=gap[j])
            c = render_interior(rgb, synth_inner_lip_px=poly, opening=gap[t], mode="retrieved",
                                retrieved_frame=src_k, retrieved_inner_lip_px=inner_lip_polygon(track.landmarks[k]),
                                retrieved_opening=gap[k])
            cav, m = draw_cavity(rgb.shape[:2], poly, teeth.cavity_colour, rim_colour=teeth.rim_colour)
            flat = rgb.copy()
            flat[m] = np.rint(cav[m] * 255)
            sigma = 0.03 * np.ptp(track.landmarks[t, [61, 291], 0])
            truth_lp = blurred(rgb, sigma)[inside]
            for out, key in ((a.frame, "proxies"), (b.frame, "retrieved"), (c.frame, "retrieved_shape"),
                             (flat, "cavity_only")):
                scores[key].append(psnr(out[inside], rgb[inside]))
                scores[key + "_lowpass"].append(psnr(blurred(out, sigma)[inside], truth_lp))
            for out in (a, b):
                assert out.mask[inside].all()
                assert np.array_equal(out.frame[~out.mask], rgb[~out.mask])
    res = {k: float(np.mean(v)) for k, v in scores.items()}
    res = {k: round(v, 2) for k, v in res.items()}
    res["frames"] = len(scores["proxies"])
    res["teeth_frame"] = int(teeth_t)
    return res


@pytest.mark.parametrize(("name", "teeth_gain_db"), [
    # a GRID mouth is about 40 px wide: its teeth are a few pixels, and add little over a plain cavity
    ("grid_bbaf2n.mpg", -1.0),
    ("sadtalker_WDA_KatieHill_000.mp4", 2.0),
])
def test_interior_modes_on_self_reenactment(testdata, tracked, name, teeth_gain_db):
    res = compare_modes(testdata / "video" / name, tracked(name))
    print(name, res)
    assert res["frames"] >= 8
    # the teeth frame shows an open mouth
    track = tracked(name)
    assert inner_lip_gap(track.canonical[res["teeth_frame"]]) > 0.1
    # the teeth proxies against a plain cavity gradient
    assert res["proxies_lowpass"] > res["cavity_only_lowpass"] + teeth_gain_db
    # the retrieved interior beats the plain cavity everywhere
    assert res["retrieved"] > res["cavity_only"] + 1.0
    assert res["retrieved_lowpass"] > res["cavity_only_lowpass"] + 1.0
    # a frame of the same inner-lip shape does at least as well as one of the same gap
    assert res["retrieved_shape"] > res["retrieved"] - 0.5
    # the default mode is the better one on these clips
    other = "proxies" if DEFAULT_MODE == "retrieved" else "retrieved"
    assert res[DEFAULT_MODE] > res[other]
    assert res[DEFAULT_MODE + "_lowpass"] > res[other + "_lowpass"]


def test_render_mouth_with_the_interior_fills_a_newly_opened_mouth(testdata, tracked, tmp_path):
    """A closed target mouth driven wide open: teeth appear inside the opening, nothing changes outside."""
    import itertools

    from vdub_studio.capture import canonical_mesh
    from vdub_studio.media import iter_frames
    from vdub_studio.render.interior import interior_fill
    from vdub_studio.render.lighting import estimate_albedo_lighting
    from vdub_studio.render.mouth import camera_normals, default_mouth_weight, project, render_mouth, track_observations
    from vdub_studio.render.texture import TextureSpace

    name = "sadtalker_WDA_KatieHill_000.mp4"
    clip = testdata / "video" / name
    track = tracked(name)
    mesh = canonical_mesh()
    ts = TextureSpace.build(mesh.uv, mesh.triangles, size=128)
    res = estimate_albedo_lighting(lambda: track_observations(itertools.islice(iter_frames(clip, stop=80), 0, None, 8),
                                                              track, ts))
    gap = inner_lip_gap(track.canonical)
    t = int(np.argmin(np.where(track.valid, np.abs(gap), np.inf)))  # a closed frame
    src = int(np.argmax(gap))                                       # the widest opening drives it
    assert gap[t] < 0.03 and gap[src] > 0.2
    x = track.canonical[src]
    shape = track.canonical[:, list(INNER_LIPS), :2].reshape(track.n_frames, -1)
    d = np.linalg.norm(shape - shape[src], axis=1)
    d[np.abs(np.arange(track.n_frames) - src) < MIN_SEPARATION] = np.inf
    j = int(np.argmin(d))                                           # the retrieved frame, not src itself
    with VideoReader(clip, cache_size=2) as reader:
        rgb, rgb_j = np.array(reader.frame(t)), np.array(reader.frame(j))
    sv = project(x, track.rotation[t], track.scale[t], track.translation[t])
    common = dict(original_vertices_px=track.landmarks[t, :468], synth_vertices_px=sv,
                  synth_normals=camera_normals(x, mesh.triangles, track.rotation[t]), texture_space=ts,
                  albedo=res.albedo, sh=res.sh, mouth_weight=default_mouth_weight(mesh.vertices))
    poly = inner_lip_polygon(sv)
    fill = interior_fill(synth_inner_lip_px=poly, opening=gap[src], retrieved_frame=rgb_j,
                         retrieved_inner_lip_px=inner_lip_polygon(track.landmarks[j]), retrieved_opening=gap[j])
    plain = render_mouth(rgb, **common, interior="auto")
    filled = render_mouth(rgb, **common, interior=fill)
    outside = ~filled.change_region
    assert np.array_equal(filled.frame[outside], rgb[outside])
    opening = polygon_mask(poly, rgb.shape[:2])
    core = cv2.erode(opening.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert core.sum() > 500
    luma = filled.frame[core].astype(float) @ [0.299, 0.587, 0.114]
    luma_plain = plain.frame[core].astype(float) @ [0.299, 0.587, 0.114]
    # teeth: a bright part of the opening, where the stand-in cavity is dark throughout
    assert np.percentile(luma, 75) > np.percentile(luma_plain, 75) + 60
    # the interior resembles the true interior of a frame with that opening
    with VideoReader(clip, cache_size=2) as reader:
        rgb_src = np.array(reader.frame(src))
    truth = warp_polygon(rgb_src, inner_lip_polygon(track.landmarks[src]), poly, shape=rgb.shape[:2])[0]
    assert psnr(filled.frame[core], truth[core]) > psnr(plain.frame[core], truth[core]) + 3
    if os.environ.get("VDUB_INTERIOR_PNG"):  # for looking at it
        c = poly.mean(axis=0).astype(int)
        crops = [im[c[1] - 60:c[1] + 60, c[0] - 90:c[0] + 90] for im in (rgb, plain.frame, filled.frame)]
        cv2.imwrite(os.environ["VDUB_INTERIOR_PNG"], np.concatenate(crops, axis=1)[..., ::-1])
