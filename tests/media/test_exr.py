"""The OpenEXR sequence: half-float scene-linear frames, their names, header tags, and refusals that leave nothing."""

from __future__ import annotations

from fractions import Fraction

import av
import numpy as np
import pytest

from vdub_studio.core.errors import MediaError
from vdub_studio.media import VideoWriter
from vdub_studio.media import planes
from vdub_studio.media.exr import delinearise, linearise, read_exr
from vdub_studio.media.probe import ColourTags


def _ten_bit_frame(w: int = 48, h: int = 32, shift: int = 0) -> av.VideoFrame:
    """A 10-bit 4:2:2 BT.709 frame with a smooth luma ramp and chroma that varies (in gamut)."""
    f = av.VideoFrame(w, h, "yuv422p10le")
    y, u, v = planes.plane_arrays(f)
    yy, xx = np.mgrid[0:h, 0:w]
    y[...] = 100 + (xx * 13 + yy * 7 + shift) % 800
    u[...] = 512 + (np.mgrid[0:h, 0:w // 2][1] * 3) % 60 - 30
    v[...] = 480 + np.mgrid[0:h, 0:w // 2][0] % 50
    f.colorspace, f.color_range, f.color_primaries, f.color_trc = 1, 1, 1, 1
    return f


def test_exr_frames_are_half_float_linear_light_with_names_rate_primaries_and_timecode(tmp_path):
    out = tmp_path / "plates"
    tags = ColourTags(primaries=1, transfer=1, matrix=1, range=1)
    frames = [_ten_bit_frame(shift=k) for k in range(3)]
    with VideoWriter(out, fps=Fraction(30000, 1001), width=48, height=32, format="exr", colour=tags,
                     timecode="00:00:59;29") as w:
        for f in frames:
            w.write_frame(f)
    assert sorted(p.name for p in out.iterdir()) == [f"frame_{k:06d}.exr" for k in range(3)]
    assert not list(tmp_path.glob("*.part"))
    labels = []
    for k, f in enumerate(frames):
        rgb, header = read_exr(out / f"frame_{k:06d}.exr")
        want16 = f.to_ndarray(format="rgb48le", src_colorspace=1)
        lin = linearise(want16.astype(np.float32) / 65535.0, "bt709")
        assert rgb.shape == (32, 48, 3)
        # within half-float precision (11-bit mantissa; subnormals near black)
        assert np.all(np.abs(rgb - lin) <= np.abs(lin) * 2.0 ** -11 + 2.0 ** -24)
        # and back through the curve the picture is the 10-bit source's to a fraction of one of its steps
        assert np.abs(delinearise(rgb, "bt709") - want16 / 65535.0).max() < 0.5 / 1023
        assert header["framesPerSecond"] == Fraction(30000, 1001)
        assert np.allclose(header["chromaticities"], (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290))
        tc = header["timeCode"]
        labels.append((tc.hours, tc.minutes, tc.seconds, tc.frame, tc.dropFrame))
    # drop-frame counting: 00:00:59;29 is followed by 00:01:00;02
    assert labels == [(0, 0, 59, 29, True), (0, 1, 0, 2, True), (0, 1, 0, 3, True)]


def test_exr_of_an_untagged_source_states_no_primaries(tmp_path):
    out = tmp_path / "plates"
    f = _ten_bit_frame()
    f.colorspace, f.color_primaries, f.color_trc = 2, 2, 2
    with VideoWriter(out, fps=25, width=48, height=32, format="exr", colour=ColourTags(range=1)) as w:
        w.write_frame(f)
    _, header = read_exr(out / "frame_000000.exr")
    # absent chromaticities mean BT.709 in OpenEXR, the assumption made for an unstated source; no timecode invented
    assert "chromaticities" not in header and "timeCode" not in header


def test_exr_refusals_say_one_sentence_and_leave_nothing(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    with pytest.raises(MediaError, match="is not a folder|it is a file"):
        VideoWriter(blocker / "plates", fps=25, width=8, height=8, format="exr")
    with pytest.raises(MediaError, match="it is a file"):
        VideoWriter(blocker, fps=25, width=8, height=8, format="exr")
    pq = ColourTags(primaries=9, transfer=16, matrix=9, range=1)
    with pytest.raises(MediaError, match="transfer curve") as err:
        VideoWriter(tmp_path / "hdr", fps=25, width=8, height=8, format="exr", colour=pq)
    assert "\n" not in str(err.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"] and blocker.read_text() == "x"


def test_cli_exr_to_a_bad_path_gives_one_sentence_exit_2_and_nothing(tmp_path, capsys):
    from vdub_studio.cli.main import main
    from vdub_studio.core.project import Project

    clip = tmp_path / "c.mp4"
    with VideoWriter(clip, fps=25, width=32, height=32) as w:
        for _ in range(3):
            w.write(np.zeros((32, 32, 3), np.uint8))
    Project.create(tmp_path / "p.vdub", clip, clip)
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main(["render", str(tmp_path / "p.vdub"), "-o", str(blocker / "plates"), "--format", "exr", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cannot write" in err[0].lower()
    assert sorted(p.name for p in tmp_path.iterdir()) == before and blocker.read_text() == "x"
