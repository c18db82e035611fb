"""Rendering on the real clips: self-reenactment and the bit-identity guarantee (docs/method.md section 6)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from vdub_studio.capture import canonical_mesh
from vdub_studio.media import iter_frames
from vdub_studio.render.lighting import estimate_albedo_lighting
from vdub_studio.render.mouth import (
    camera_normals,
    default_mouth_weight,
    detail_ratio,
    project,
    render_mouth,
    track_observations,
)
from vdub_studio.render.texture import TextureSpace

pytestmark = pytest.mark.integration


def psnr(a, b):
    err = np.asarray(a, float) - np.asarray(b, float)
    return 10 * np.log10(255.0 ** 2 / np.mean(err ** 2))


@pytest.mark.parametrize("name", ["grid_bbaf2n.mpg", "sadtalker_WDA_KatieHill_000.mp4"])
def test_self_reenactment_reproduces_the_mouth_region(testdata, tracked, name):
    clip = testdata / "video" / name
    track = tracked(name)
    mesh = canonical_mesh()
    ts = TextureSpace.build(mesh.uv, mesh.triangles, size=256)
    # appearance from every second frame, streamed
    res = estimate_albedo_lighting(lambda: track_observations(itertools.islice(iter_frames(clip), 0, None, 2),
                                                              track, ts))
    assert res.rms < 0.1  # Lambertian + SH fits the whole face to ~5-6 % of full scale
    weight = default_mouth_weight(mesh.vertices)
    scores_model, scores_detail = [], []
    for t, rgb in itertools.islice(iter_frames(clip), 1, None, 10):
        if not track.valid[t]:
            continue
        sv = project(track.canonical[t], track.rotation[t], track.scale[t], track.translation[t])
        sn = camera_normals(track.canonical[t], mesh.triangles, track.rotation[t])
        tex, valid, nrm = next(track_observations([(t, rgb)], track, ts))
        detail = detail_ratio(tex, valid, res.albedo, nrm, res.sh)
        for d, scores in ((None, scores_model), (detail, scores_detail)):
            out = render_mouth(rgb, original_vertices_px=track.landmarks[t, :468], synth_vertices_px=sv,
                               synth_normals=sn, texture_space=ts, albedo=res.albedo, sh=res.sh,
                               mouth_weight=weight, detail=d)
            outside = ~out.change_region
            assert np.array_equal(out.frame[outside], rgb[outside])
            # the region covers the lower face only: nothing above the eyes changes
            eyes_y = track.landmarks[t, [33, 263], 1].min()
            assert not out.change_region[: int(eyes_y)].any()
            inside = out.alpha > 0
            assert inside.sum() > 500
            scores.append(psnr(out.frame[inside], rgb[inside]))
    assert len(scores_detail) >= 5
    # the actor's own geometry and own detail reproduce the frame (only resampling differs)
    assert np.mean(scores_detail) >= 30
    # albedo x SH shading alone already explains most of the mouth region
    assert np.mean(scores_model) >= 25


def _product_renderer(tmp_path, clip, track, synth, *, indices=None, coverage=None, stop=None):
    """The product's :class:`ShotRenderer` over a given synthesised mesh and retrieval (no dubber analysis)."""
    from types import SimpleNamespace

    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.appearance import ShotRenderer
    from vdub_studio.render.shot import estimate_appearance

    mesh = canonical_mesh()
    app = estimate_appearance(lambda: iter_frames(clip, stop=stop), track, uv=mesh.uv, triangles=mesh.triangles,
                              rest_vertices=mesh.vertices, frame_step=2)
    n = track.n_frames
    project = Project.create(tmp_path / "p.vdub", clip, clip)
    motion = SimpleNamespace(
        target_model=None,
        retrieval=SimpleNamespace(indices=np.arange(n) if indices is None else np.asarray(indices)),
        transfer=SimpleNamespace(coverage=np.ones(n, bool) if coverage is None else np.asarray(coverage, bool)),
        enforcement=SimpleNamespace(enforced=np.zeros(n, bool)),
        synthesised_geometry=lambda sl: np.asarray(synth[sl], np.float64))
    return ShotRenderer(project.snapshot(), track, motion, app, target=clip, geometry_detail=False)


def test_the_renderer_streams_and_passes_untouched_frames_through(testdata, tracked, tmp_path):
    name = "grid_bbaf2n.mpg"
    clip = testdata / "video" / name
    track = tracked(name)
    # the jaw drops by 0.6 cm in the odd frames; the even frames are not driven
    synth = track.canonical[:, :468].astype(np.float64).copy()
    below = synth[:, :, 1] < synth[:, 14:15, 1]
    synth[:, :, 1] -= 0.6 * below
    r = _product_renderer(tmp_path, clip, track, synth, coverage=np.arange(track.n_frames) % 2 == 1, stop=40)
    n = 0
    try:
        for t, rgb in iter_frames(clip, stop=12):
            out = r.render(t, rgb).frame
            n += 1
            if t % 2 == 0:
                assert np.array_equal(out, rgb)
            else:
                changed = np.any(out != rgb, axis=2)
                assert changed.sum() > 300
                rows = np.flatnonzero(changed.any(axis=1))
                # lower face and neck only
                assert rows.min() > track.landmarks[t, [33, 263], 1].min()
    finally:
        r.close()
    assert n == 12


def test_opening_a_closed_mouth_shows_a_dark_cavity_not_the_old_lips(testdata, tracked):
    from vdub_studio.core.face_geometry import INNER_LIPS
    from vdub_studio.render.mouth import _polygon_mask

    name = "sadtalker_WDA_KatieHill_000.mp4"
    clip = testdata / "video" / name
    track = tracked(name)
    mesh = canonical_mesh()
    ts = TextureSpace.build(mesh.uv, mesh.triangles, size=256)
    res = estimate_albedo_lighting(lambda: track_observations(itertools.islice(iter_frames(clip), 0, None, 8),
                                                              track, ts))
    gap = np.linalg.norm(track.canonical[:, 13] - track.canonical[:, 14], axis=1)
    closed, opened = int(np.argmin(gap)), int(np.argmax(gap))
    rgb = next(f for t, f in iter_frames(clip, start=closed, stop=closed + 1))
    x = track.canonical[opened]
    sv = project(x, track.rotation[closed], track.scale[closed], track.translation[closed])
    out = render_mouth(rgb, original_vertices_px=track.landmarks[closed, :468], synth_vertices_px=sv,
                       synth_normals=camera_normals(x, mesh.triangles, track.rotation[closed]), texture_space=ts,
                       albedo=res.albedo, sh=res.sh, mouth_weight=default_mouth_weight(mesh.vertices))
    h, w = rgb.shape[:2]
    hole = _polygon_mask(sv[list(INNER_LIPS), :2], w, h)
    core = hole & (out.alpha > 0.99)
    assert core.sum() > 200
    # the old (closed) lips were red and bright there; now it is a dark opening
    assert out.frame[core].mean() < 0.5 * rgb[core].mean()
    np.testing.assert_array_equal(out.frame[~out.change_region], rgb[~out.change_region])


@pytest.mark.parametrize("name", ["grid_bbaf2n.mpg", "sadtalker_WDA_KatieHill_000.mp4"])
def test_self_reenactment_with_smoothed_retrieved_detail(testdata, tracked, tmp_path, name):
    """Identity retrieval i(t) = t through the product's renderer: its detail window and retrieved interior."""
    clip = testdata / "video" / name
    track = tracked(name)
    stop = 60
    r = _product_renderer(tmp_path, clip, track, track.canonical[:, :468], stop=stop)
    scores = []
    try:
        assert r.prepare(0, stop) > 0
        for t, rgb in iter_frames(clip, stop=stop):
            out = r.render(t, rgb).frame
            changed = np.any(out != rgb, axis=2)
            assert changed.any()
            scores.append(psnr(out[changed], rgb[changed]))
    finally:
        r.close()
    assert np.mean(scores) >= 30


def _jaw_drop(track):
    """The actor's own mesh with the jaw dropped by 0.6 cm: a visible synthesis on every frame."""
    synth = track.canonical[:, :468].astype(np.float64).copy()
    synth[:, :, 1] -= 0.6 * (synth[:, :, 1] < synth[:, 14:15, 1])
    return synth


def test_an_edit_made_while_a_render_job_runs_does_not_change_its_frames(testdata, tracked, tmp_path):
    """A job renders the snapshot taken when it was asked for; the next job sees the edit (issue 12)."""
    import threading
    from fractions import Fraction

    from vdub_studio.core.commands import Document, SetParamCommand
    from vdub_studio.core.project import Project
    from vdub_studio.core.timebase import Timebase

    name = "grid_bbaf2n.mpg"
    clip = testdata / "video" / name
    track = tracked(name)
    r = _product_renderer(tmp_path, clip, track, _jaw_drop(track), stop=12)
    live = Project.of(tmp_path / "p.vdub", r.project)          # the editor's project
    doc = Document(live, Timebase(Fraction(25), track.n_frames))
    frames = list(iter_frames(clip, stop=6))
    try:
        reference = [r.with_document(live.snapshot()).render(t, rgb).frame for t, rgb in frames]
        job = r.with_document(live.snapshot())                 # asked for before the edit
        out, first, edited = [], threading.Event(), threading.Event()

        def run():
            for t, rgb in frames:
                out.append(job.render(t, rgb).frame)
                first.set()
                edited.wait(30)

        worker = threading.Thread(target=run)
        worker.start()
        assert first.wait(60)
        SetParamCommand("interpolation", 0.25).do(doc)          # the edit, while the job runs
        edited.set()
        worker.join(120)
        assert not worker.is_alive() and len(out) == len(frames)
        assert all(np.array_equal(a, b) for a, b in zip(out, reference))
        after = [r.with_document(live.snapshot()).render(t, rgb).frame for t, rgb in frames]
        changed = [not np.array_equal(a, b) for a, b in zip(after, reference)]
        assert all(changed)                                     # the next job draws the new mix
    finally:
        r.close()


def test_an_export_writes_the_document_of_when_it_was_asked_for(testdata, tracked, tmp_path):
    """``Session.export(doc=...)``: an edit during the export leaves its frames alone; the next export has it."""
    import cv2

    from vdub_studio.core.commands import SetParamCommand
    from vdub_studio.core.progress import Progress
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.session import Session

    name = "grid_bbaf2n.mpg"
    clip = testdata / "video" / name
    track = tracked(name)
    r = _product_renderer(tmp_path, clip, track, _jaw_drop(track), stop=12)
    session = Session(Project.load(tmp_path / "p.vdub"))
    session.target_track = session.dubber_track = track        # analysed: the renderer above draws the shot
    session._renderer = r
    try:
        def export(folder, doc, progress=None):
            session.export(tmp_path / folder, "png", progress, frame_range=(0, 4), provenance=False, doc=doc)
            found = sorted((tmp_path / folder).glob("*.png"))
            assert len(found) == 4, found
            return [cv2.imread(str(f)) for f in found]

        before = export("before", session.project.snapshot())
        asked = session.project.snapshot()

        def edit_once(fraction, message):
            if "frame" in message and session.project.params.interpolation == 1.0:
                session.edit(SetParamCommand("interpolation", 0.25))    # the user edits while it runs

        during = export("during", asked, Progress(edit_once))
        assert session.project.params.interpolation == 0.25
        assert all(np.array_equal(a, b) for a, b in zip(during, before))
        after = export("after", session.project.snapshot())
        assert [np.array_equal(a, b) for a, b in zip(after, before)] == [False] * 4, [int((a != b).sum()) for a, b in zip(after, before)]
    finally:
        session.close()
