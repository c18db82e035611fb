"""A 10-bit source is rendered at its depth: the mouth is not quantised to 8 bits, the rest is left as decoded.

The material is made in ``tmp_path`` from the shared HDTF clip: 10-bit 4:2:2
ProRes 422 HQ tagged BT.709, its luma scaled by 0.9 and a smooth ramp added at
10 bits, so that its samples use the levels between the 8-bit ones.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.core.project import Project
from vdub_studio.media import planes
from vdub_studio.media.decode import iter_video_frames
from vdub_studio.pipeline.dub import analyse, build_renderer
from vdub_studio.pipeline.frame_edit import _BoxReader, render_into
from vdub_studio.render.composite import from_unit

pytestmark = [pytest.mark.integration, pytest.mark.slow]

KATIE = "sadtalker_WDA_KatieHill_000.mp4"
OCASIO = "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4"


def _ffmpeg(*args: str) -> None:
    proc = subprocess.run(["ffmpeg", "-nostdin", "-hide_banner", "-loglevel", "error", "-y", *args],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_a_ten_bit_source_gets_a_ten_bit_mouth_and_keeps_every_other_sample(testdata, tmp_path):
    clip = require(testdata / "video" / KATIE)
    dubber = require(testdata / "video" / OCASIO)
    src = tmp_path / "deep.mov"
    _ffmpeg("-i", str(clip), "-t", "1.2", "-vf",
            "scale=320:320,format=yuv422p10le,geq=lum='clip(0.9*lum(X\\,Y)+40+0.37*X+0.21*Y\\,64\\,940)'"
            ":cb='cb(X\\,Y)':cr='cr(X\\,Y)',"
            "setparams=color_primaries=bt709:color_trc=bt709:colorspace=bt709:range=tv",
            "-c:v", "prores_ks", "-profile:v", "3", "-pix_fmt", "yuv422p10le", "-color_primaries", "bt709",
            "-color_trc", "bt709", "-colorspace", "bt709", "-color_range", "tv", "-c:a", "pcm_s16le", str(src))
    short_dubber = tmp_path / "dubber.mp4"
    _ffmpeg("-i", str(dubber), "-t", "1.2", "-c:v", "libx264", "-crf", "12", "-c:a", "aac", str(short_dubber))
    proj = Project.create(tmp_path / "deep.vdub", src, short_dubber)
    res = analyse(proj)
    renderer = build_renderer(proj, target=res["target_track"], motion=res["motion"])
    rendered, worst, levels = 0, 0, 0
    try:
        renderer.prepare()
        for t, frame in iter_video_frames(src):
            assert frame.format.name == "yuv422p10le"
            before = [p.copy() for p in planes.plane_arrays(frame)]
            # the float reference: the same render fed the box as float (no integer step anywhere)
            ref_reader = _BoxReader(frame)
            ref = renderer.render_patch(
                t, ref_reader, (frame.height, frame.width),
                deep=lambda b: ref_reader.deep(b).astype(np.float32) / np.float32(65535.0))
            changed = render_into(renderer, t, frame)
            after = planes.plane_arrays(frame)
            if ref is None:
                assert not changed
                continue
            p = ref[0]
            x0, y0, x1, y1 = p.roi
            moved = after[0] != before[0]
            # nothing outside the render's region was written: luma and chroma as decoded
            outside = np.ones_like(moved)
            outside[y0:y1, x0:x1] = ~p.roi_region
            assert not (moved & outside).any()
            for k in (1, 2):
                cx = np.zeros(after[k].shape, bool)
                cx[:, :] = True
                cx[y0:y1, x0 // 2:(x1 + 1) // 2] = False
                np.testing.assert_array_equal(after[k][cx], before[k][cx])
            if not changed:
                continue
            rendered += 1
            # the float render, rounded once to 16 bits and converted by the same writer: the reference
            reference = planes.copy_frame(frame)
            for dst, orig in zip(planes.plane_arrays(reference), before):
                dst[...] = orig
            abox = planes.aligned_box(p.roi, frame.format.name, frame.width, frame.height)
            full = ref_reader.deep(abox).copy()
            full[y0 - abox[1]:y1 - abox[1], x0 - abox[0]:x1 - abox[0]] = from_unit(p.patch, np.uint16)
            mask = np.zeros(full.shape[:2], bool)
            mask[y0 - abox[1]:y1 - abox[1], x0 - abox[0]:x1 - abox[0]] = p.roi_region
            planes.write_box(reference, abox, full, mask)
            want = planes.plane_arrays(reference)[0][y0:y1, x0:x1].astype(np.int64)
            box = after[0][y0:y1, x0:x1].astype(np.int64)
            inside = p.roi_region & (box != before[0][y0:y1, x0:x1])
            assert inside.sum() > 200
            worst = max(worst, int(np.abs(box - want)[inside].max()))
            # the face's levels are 10-bit ones: more than an 8-bit picture could hold
            levels = max(levels, len(np.unique(box[inside])))
    finally:
        renderer.close()
    assert rendered > 10
    assert worst <= 1  # within one 10-bit step of the float render (through 8 bits: several)
    assert levels > 256
