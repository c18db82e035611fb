"""Real-footage policies end to end (docs/user_guide.md, "Real footage"): a head turn and a hand in front of the mouth.

One clip shows both: the first 75 frames of the HDTF talker, who turns her head
about 20 degrees at frames 33-60 (the head-turn limit is lowered to 15 degrees so
that this real turn crosses it), with a textured occluder (a piece of the flag
of the other HDTF clip) pasted over the right half of her mouth in frames 8-22.
The result is rendered as a PNG sequence (lossless) and compared with the decoded input.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.bench.footage import FLAG, TALKER, with_occluder
from vdub_studio.media import AudioSource, VideoWriter, iter_frames

pytestmark = [pytest.mark.integration, pytest.mark.slow]

OCCLUDED = range(8, 23)


@pytest.fixture(scope="module")
def rendered(testdata, tracked, tmp_path_factory):
    from vdub_studio.core.project import MethodParams, Project
    from vdub_studio.pipeline.dub import analyse, build_renderer, render_project

    require(testdata / "video" / TALKER)
    d = tmp_path_factory.mktemp("footage")
    masks = with_occluder(d / "target.mp4", testdata, tracked(TALKER), frames=OCCLUDED)
    flag = require(testdata / "video" / FLAG)
    with VideoWriter(d / "dubber.mp4", fps=25, width=512, height=512, audio=AudioSource.from_file(flag)) as w:
        for _, rgb in iter_frames(flag, stop=75):
            w.write(rgb)
    proj = Project.create(d / "p.vdub", d / "target.mp4", d / "dubber.mp4", params=MethodParams(max_yaw_deg=15.0))
    res = analyse(proj)
    renderer = build_renderer(proj, target=res["target_track"], motion=res["motion"])
    try:
        render_project(proj, d / "out", fmt="png", renderer=renderer, provenance=False)
        policy = renderer.footage.policy(proj.params)
        from vdub_studio.pipeline.metrics import footage_figures

        figures = footage_figures(proj, renderer)
    finally:
        renderer.close()
    inputs = dict(iter_frames(d / "target.mp4"))
    outputs = {t: cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB)
               for t, p in enumerate(sorted((d / "out").glob("frame_*.png")))}
    return proj, policy, figures, masks, inputs, outputs


def test_the_occluder_stays_in_front_pixel_for_pixel(rendered):
    proj, policy, figures, masks, inputs, outputs = rendered
    assert policy.occluded.tolist() == [t in OCCLUDED for t in range(75)]   # found where it is, nowhere else
    for t in OCCLUDED:
        m = masks[t]
        assert np.array_equal(outputs[t][m], inputs[t][m]), f"frame {t}: the occluder changed"
        # the rest of the mouth is dubbed
        assert np.count_nonzero(np.any(outputs[t] != inputs[t], axis=2)) > 2000
    assert figures["kept_original_frames"] == int(policy.turned.sum()) and figures["head_turn_frames"] > 20
    assert figures["occluded_frames"] == len(OCCLUDED) and figures["edge_frames"] == 0


def test_a_turned_head_keeps_the_original_and_the_synthesis_fades(rendered):
    proj, policy, figures, masks, inputs, outputs = rendered
    turned = np.flatnonzero(policy.turned)
    assert turned.size > 20 and 30 < turned[0] < 40 and 55 < turned[-1] < 70   # the real turn at frames 33-60
    for t in turned:
        assert np.array_equal(outputs[t], inputs[t]), f"frame {t} is beyond the limit but changed"

    def change(t):
        return float(np.abs(outputs[t].astype(int) - inputs[t].astype(int)).sum())

    out_ramp = list(range(turned[0] - 4, turned[0]))          # the weight falls over 4 frames
    back_ramp = list(range(turned[-1] + 1, turned[-1] + 5))   # and rises again
    assert all(0 < policy.weight[t] < 1 for t in out_ramp + back_ramp)
    # weights 0.9, 0.65, 0.35, 0.1: the change shrinks (it also follows how far the dub's mouth is from the actor's)
    assert change(out_ramp[0] - 1) > change(out_ramp[0]) > change(out_ramp[-1]) > 0
    assert change(out_ramp[-1]) < 0.25 * change(out_ramp[0] - 1)   # the interior shrinks with the lips too
    assert change(back_ramp[-1]) > change(back_ramp[0]) > 0


def test_info_reports_the_policies(rendered, capsys):
    from vdub_studio.cli.main import main

    proj = rendered[0]
    capsys.readouterr()
    assert main(["info", str(proj.folder), "--json"]) == 0
    footage = json.loads(capsys.readouterr().out)["footage"]
    assert footage["max_yaw_deg"] == 15.0 and footage["turned_frames"] == int(rendered[1].turned.sum())
    assert footage["occluded_frames"] == len(OCCLUDED) and footage["covered_frames"] == 0


def test_a_face_leaving_the_frame_is_left_original(testdata, tmp_path):
    """The talker's first 50 frames sliding down out of the frame (black rows on top): her chin, then her mouth, leave."""
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.dub import analyse, build_renderer

    clip, flag = require(testdata / "video" / TALKER), require(testdata / "video" / FLAG)
    n = 50
    with VideoWriter(tmp_path / "pan.mp4", fps=25, width=512, height=512, audio=AudioSource.from_file(clip)) as w:
        for t, rgb in iter_frames(clip, stop=n):
            pad = int(round(140 * t / (n - 1)))
            w.write(np.concatenate([np.zeros((pad, 512, 3), np.uint8), rgb[:512 - pad]]))
    with VideoWriter(tmp_path / "dubber.mp4", fps=25, width=512, height=512, audio=AudioSource.from_file(flag)) as w:
        for _, rgb in iter_frames(flag, stop=n):
            w.write(rgb)
    proj = Project.create(tmp_path / "p.vdub", tmp_path / "pan.mp4", tmp_path / "dubber.mp4")
    res = analyse(proj)
    renderer = build_renderer(proj, target=res["target_track"], motion=res["motion"])
    try:
        edge = renderer.footage.policy(proj.params).at_edge
        valid = res["target_track"].valid
        assert 0 < edge.sum() < n and not edge[:10].any() and (edge | ~valid)[-5:].all()
        changed = {}
        for t, rgb in iter_frames(tmp_path / "pan.mp4"):
            out = renderer.render(t, rgb).frame
            changed[t] = int(np.count_nonzero(np.any(out != rgb, axis=2)))
            if edge[t]:
                assert changed[t] == 0, f"frame {t}: the face is cut by the edge but was changed"
        assert sum(changed[t] > 1000 for t in range(10)) >= 8   # the whole face is dubbed before
    finally:
        renderer.close()
