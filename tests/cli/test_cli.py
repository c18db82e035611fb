"""The command line on small clips made here: bad input gives one line, exit 2, no output."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from vdub_studio.cli.main import main
from vdub_studio.media import VideoWriter


def _clip(path, *, frames=10, width=64, height=48, audio=True):
    rng = np.random.default_rng(0)
    snd = (0.1 * np.sin(np.arange(int(16000 * frames / 25)) * 0.05)).astype(np.float32) if audio else None
    with VideoWriter(path, fps=Fraction(25), width=width, height=height,
                     audio=(snd, 16000) if audio else None) as w:
        for _ in range(frames):
            w.write(rng.integers(0, 255, (height, width, 3), dtype=np.uint8))
    return path


@pytest.fixture
def clips(tmp_path):
    return {
        "noface": _clip(tmp_path / "noface.mp4"),
        "silent": _clip(tmp_path / "silent.mp4", audio=False),
    }


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


def test_missing_file(tmp_path, capsys, clips):
    code, err = _run(capsys, "dub", tmp_path / "absent.mp4", clips["noface"], "-o", tmp_path / "out.mp4", "--quiet")
    assert code == 2 and len(err) == 1 and "absent.mp4" in err[0]
    assert not (tmp_path / "out.mp4").exists() and not (tmp_path / "out.vdub").exists()


def test_not_media(tmp_path, capsys, clips):
    bad = tmp_path / "notes.mp4"
    bad.write_text("this is not a video")
    code, err = _run(capsys, "dub", bad, clips["noface"], "-o", tmp_path / "out.mp4", "--quiet")
    assert code == 2 and len(err) == 1 and "notes.mp4" in err[0]


def test_dubber_without_audio(tmp_path, capsys, clips):
    code, err = _run(capsys, "dub", clips["noface"], clips["silent"], "-o", tmp_path / "out.mp4", "--quiet")
    assert code == 2 and len(err) == 1 and "no audio" in err[0]
    assert not (tmp_path / "out.mp4").exists()


def test_no_face_leaves_no_partial_output(tmp_path, capsys, clips):
    out = tmp_path / "res" / "out.mp4"
    code, err = _run(capsys, "dub", clips["noface"], clips["noface"], "-o", out, "--quiet")
    assert code == 2 and len(err) == 1 and "no face" in err[0].lower()
    assert not out.exists() and not (tmp_path / "res" / "out.vdub").exists()
    leftovers = list((tmp_path / "res").glob("*")) if (tmp_path / "res").exists() else []
    assert leftovers == []


def test_unwritable_output(tmp_path, capsys, clips):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    code, err = _run(capsys, "dub", clips["noface"], clips["noface"], "-o", blocker / "out.mp4", "--quiet")
    assert code == 2 and len(err) == 1 and "cannot write" in err[0]


def test_output_that_is_an_input_is_refused(tmp_path, capsys, clips):
    target = clips["noface"]
    before = target.read_bytes()
    code, err = _run(capsys, "dub", target, target, "-o", target, "--quiet")
    assert code == 2 and len(err) == 1 and "target clip" in err[0]
    code, err = _run(capsys, "dub", target, target, "-o", tmp_path / "o.mp4", "--review", target, "--quiet")
    assert code == 2 and len(err) == 1 and "target clip" in err[0]
    assert target.read_bytes() == before and not (tmp_path / "o.mp4").exists()
    from vdub_studio.core.project import Project

    Project.create(tmp_path / "p.vdub", target, target)
    code, err = _run(capsys, "render", tmp_path / "p.vdub", "-o", target, "--quiet")
    assert code == 2 and len(err) == 1 and "it is the target clip" in err[0]
    assert target.read_bytes() == before


def test_script_missing(tmp_path, capsys, clips):
    code, err = _run(capsys, "dub", clips["noface"], clips["noface"], "--script", tmp_path / "s.txt",
                     "-o", tmp_path / "o.mp4", "--quiet")
    assert code == 2 and "script" in err[0]


def test_bad_range_and_project(tmp_path, capsys):
    code, err = _run(capsys, "render", tmp_path, "-o", tmp_path / "o.mp4", "--range", "9:3")
    assert code == 2 and "range" in err[0]
    code, err = _run(capsys, "info", tmp_path / "none.vdub")
    assert code == 2 and "not a VDub Studio project" in err[0]


def test_unknown_benchmark(capsys):
    code, err = _run(capsys, "bench", "no-such-bench")
    assert code == 2 and "unknown benchmark" in err[0]


def test_long_figures_only_where_a_benchmark_has_them(capsys):
    code, err = _run(capsys, "bench", "retrieval", "--long")
    assert code == 2 and err == ["vdub-studio: error: benchmark retrieval has no --long figures"]


def test_a_benchmark_part_is_checked(capsys, tmp_path):
    code, err = _run(capsys, "bench", "picture", "--only", "tracking,nothing", "--testdata", tmp_path)
    assert code == 2 and "no part 'nothing'" in err[0] and "tracking, render, dub" in err[0]
    code, err = _run(capsys, "bench", "motion", "--only", "tracking", "--testdata", tmp_path)
    assert code == 2 and "has no parts" in err[0]


def test_face_choice_is_checked(tmp_path, capsys, clips):
    code, err = _run(capsys, "dub", clips["noface"], clips["noface"], "--target-face", "left",
                     "-o", tmp_path / "o.mp4", "--quiet")
    assert code == 2 and "face is chosen by N or X,Y" in err[0]
