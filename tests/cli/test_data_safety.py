"""Nothing of the user's is ever lost: the command line in real processes, on real files.

Every case runs ``python -m vdub_studio`` in a subprocess inside a temporary
folder filled with the user's files, snapshots the folder before and after,
and checks the property the code guarantees (``docs/safety.md``): the paths a
command deleted or replaced are a subset of the paths it created in that run
plus the outputs it was asked to write. Bad input gives exit status 2 and one
line on stderr, never a traceback, and leaves nothing behind.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.core.project import Project
from vdub_studio.media import VideoWriter

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = "place white in j three please"


# ----------------------------------------------------------------------------- helpers


def run(*argv, cwd: Path, shell: str | None = None, timeout: float = 600) -> tuple[int, list[str], str]:
    """Run the command line in a real process; return (status, stderr lines, stdout)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    if shell is not None:
        cmd = ["bash", "-c", shell]
    else:
        cmd = [sys.executable, "-m", "vdub_studio", *map(str, argv)]
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    err = [line for line in proc.stderr.splitlines() if line.strip()]
    return proc.returncode, err, proc.stdout


def snapshot(root: Path) -> dict[str, str]:
    """Every path under ``root`` with its content hash ("dir" for folders)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for d in dirnames:
            out[os.path.relpath(os.path.join(dirpath, d), root)] = "dir"
        for f in filenames:
            p = os.path.join(dirpath, f)
            if not os.path.isfile(p) or os.path.islink(p):  # a pipe would block, a link is compared by target
                out[os.path.relpath(p, root)] = f"special:{os.readlink(p) if os.path.islink(p) else 'node'}"
                continue
            try:
                out[os.path.relpath(p, root)] = hashlib.sha256(Path(p).read_bytes()).hexdigest()
            except OSError:
                out[os.path.relpath(p, root)] = "unreadable"
    return out


def assert_only(before: dict[str, str], after: dict[str, str], *, may_change: tuple[str, ...] = (),
                may_add: tuple[str, ...] = ()) -> None:
    """The property: pre-existing paths are untouched unless they are declared outputs; nothing else appears."""
    def declared(path: str, prefixes) -> bool:
        return any(path == p or path.startswith(p.rstrip("/") + "/") for p in prefixes)

    for path, digest in before.items():
        if declared(path, may_change):
            continue
        assert path in after, f"{path} was deleted"
        assert after[path] == digest, f"{path} was replaced"
    added = [p for p in after if p not in before and not declared(p, may_add + may_change)]
    assert added == [], f"left behind: {added}"


def one_line_error(code: int, err: list[str], *words: str) -> None:
    assert code == 2, (code, err)
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and err[0].startswith("vdub-studio: error:"), err
    for w in words:
        assert w.lower() in err[0].lower(), (w, err[0])


def _noise_clip(path: Path, *, frames: int = 10, width: int = 64, height: int = 48, audio: bool = True) -> Path:
    rng = np.random.default_rng(0)
    snd = (0.1 * np.sin(np.arange(int(16000 * frames / 25)) * 0.05)).astype(np.float32) if audio else None
    with VideoWriter(path, fps=Fraction(25), width=width, height=height, audio=(snd, 16000) if audio else None) as w:
        for _ in range(frames):
            w.write(rng.integers(0, 255, (height, width, 3), dtype=np.uint8))
    return path


@pytest.fixture
def home(tmp_path: Path) -> Path:
    """A user's folder: a clip, a text file, an earlier output, a sub-folder of notes."""
    (tmp_path / "media").mkdir()
    _noise_clip(tmp_path / "media" / "noface.mp4")
    (tmp_path / "keep.txt").write_text("precious\n")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "n.txt").write_text("notes\n")
    (tmp_path / "earlier.mp4").write_bytes(b"an earlier render")
    return tmp_path


@pytest.fixture(scope="module")
def grid_home(tmp_path_factory, testdata) -> Path:
    """A real dub of the GRID pair, run exactly as the README shows it (the script from a process substitution)."""
    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    dubber = require(testdata / "video" / "grid_pwij3p.mpg")
    home = tmp_path_factory.mktemp("grid-home")
    (home / "keep.txt").write_text("precious\n")
    code, err, out = run(cwd=home, shell=(
        f'{sys.executable} -m vdub_studio dub "{target}" "{dubber}" --script <(echo "{SCRIPT}") '
        f"-o out/dub.mp4 --quiet"))
    assert code == 0, err
    assert not any("Traceback" in e for e in err)
    assert (home / "out" / "dub.mp4").is_file() and (home / "out" / "dub.vdub" / "project.json").is_file()
    assert Project.load(home / "out" / "dub.vdub").script == SCRIPT
    return home


# ----------------------------------------------------------------------------- critical: folders deleted


def test_dub_into_a_folder_of_the_users_keeps_it(home):
    (home / "sb1").mkdir()
    shutil.copy(home / "media" / "noface.mp4", home / "sb1" / "noface.mp4")
    (home / "sb1" / "keep.txt").write_text("precious\n")
    before = snapshot(home)
    code, err, _ = run("dub", "sb1/noface.mp4", "media/noface.mp4", "-o", "o/out.mp4", "--project", "sb1",
                       "--quiet", cwd=home)
    one_line_error(code, err, "sb1", "other files")
    assert_only(before, snapshot(home))


def test_dub_with_the_working_folder_as_project_keeps_it(home):
    before = snapshot(home)
    code, err, _ = run("dub", "media/noface.mp4", "media/noface.mp4", "-o", "o/out.mp4", "--project", ".",
                       "--quiet", cwd=home)
    one_line_error(code, err)
    assert_only(before, snapshot(home))


def test_failed_dub_in_an_empty_folder_keeps_the_folder_and_removes_only_its_own(home):
    (home / "empty").mkdir()
    before = snapshot(home)
    code, err, _ = run("dub", "media/noface.mp4", "media/noface.mp4", "-o", "deep/er/out.mp4", "--project", "empty",
                       "--quiet", cwd=home)
    one_line_error(code, err, "no face")
    assert_only(before, snapshot(home))  # "empty" is still there, empty; deep/er/ (made by the run) is gone
    assert (home / "empty").is_dir() and not any((home / "empty").iterdir())


def test_render_review_burn_in_on_a_real_project(grid_home, tmp_path):
    """``render --review --burn-in`` draws the timecode and frame number at the foot of each panel, nothing else."""
    import cv2

    from vdub_studio.pipeline.burnin import band_rows

    proj = grid_home / "out" / "dub.vdub"
    for name, extra in (("burnt", ["--burn-in"]), ("plain", [])):
        code, err, out = run("render", proj, "-o", tmp_path / name, "--format", "png", "--review", "--range", "0:30",
                             "--quiet", *extra, cwd=grid_home)
        assert code == 0, err
        assert "wrote" in out and "(30 frames)" in out
    read = {k: [cv2.imread(str(tmp_path / k / f"frame_{i:06d}.png")) for i in (0, 25)] for k in ("burnt", "plain")}
    h = read["plain"][0].shape[0]
    y0, _ = band_rows(h)
    for burnt, plain in zip(read["burnt"], read["plain"]):
        assert burnt.shape == plain.shape
        assert np.array_equal(burnt[:y0], plain[:y0])          # lossless PNG: only the band changed
        changed = (burnt != plain).any(axis=2)
        third = burnt.shape[1] // 3
        assert all(changed[y0:, x:x + third].sum() > 100 for x in (0, third, 2 * third))   # each panel's label
    # frames 0 and 25 (one second apart at 25 fps) carry different text: the label's footprints differ
    drawn = [(b[y0:] != p[y0:]).any(axis=2) for b, p in zip(read["burnt"], read["plain"])]
    assert (drawn[0] != drawn[1]).sum() > 30


def test_png_export_never_replaces_a_folder_with_other_content(grid_home):
    proj = grid_home / "out" / "dub.vdub"
    before = snapshot(grid_home)
    code, err, _ = run("render", proj, "-o", grid_home / "out", "--format", "png", "--quiet", cwd=grid_home)
    one_line_error(code, err, "project")
    code, err, _ = run("render", proj, "-o", grid_home, "--format", "png", "--quiet", cwd=grid_home)
    one_line_error(code, err)
    (grid_home / "folder.mp4").mkdir()
    (grid_home / "folder.mp4" / "mine.txt").write_text("mine")
    (grid_home / "mine").mkdir()
    (grid_home / "mine" / "mine.txt").write_text("mine")
    before = snapshot(grid_home)
    code, err, _ = run("render", proj, "-o", grid_home / "folder.mp4", "--quiet", cwd=grid_home)
    one_line_error(code, err, "is a folder")
    code, err, _ = run("render", proj, "-o", grid_home / "mine", "--quiet", cwd=grid_home)
    one_line_error(code, err, "other files")
    code, err, _ = run("render", proj, "-o", grid_home / "mine", "--overwrite", "--quiet", cwd=grid_home)
    one_line_error(code, err, "other files")
    assert_only(before, snapshot(grid_home))
    shutil.rmtree(grid_home / "folder.mp4")
    shutil.rmtree(grid_home / "mine")


def test_png_sequence_into_an_empty_folder_and_over_its_own_sequence(grid_home):
    proj = grid_home / "out" / "dub.vdub"
    seq = grid_home / "seq"
    seq.mkdir()
    before = snapshot(grid_home)
    code, err, _ = run("render", proj, "-o", seq, "--range", "0:5", "--quiet", cwd=grid_home)
    assert code == 0, err
    assert sorted(p.name for p in seq.iterdir()) == (["audio.wav"] + [f"frame_{i:06d}.png" for i in range(5)]
                                                     + ["manifest.c2pa", "manifest.json"])  # docs/provenance.md
    assert_only(before, snapshot(grid_home), may_change=("seq", "out/dub.vdub/cache"))
    code, err, _ = run("render", proj, "-o", seq, "--range", "0:3", "--quiet", cwd=grid_home)
    one_line_error(code, err, "--overwrite")
    code, err, _ = run("render", proj, "-o", seq, "--range", "0:3", "--overwrite", "--quiet", cwd=grid_home)
    assert code == 0, err
    assert len(list(seq.glob("frame_*.png"))) == 3
    shutil.rmtree(seq)


# ----------------------------------------------------------------------------- high: outputs onto the project


def test_no_command_writes_onto_an_input_or_the_project(grid_home):
    proj = grid_home / "out" / "dub.vdub"
    project = Project.load(proj)
    target, dubber = project.target_path(), project.dubber_path()
    (grid_home / "s.txt").write_text(SCRIPT)
    (grid_home / "t.mpg").symlink_to(target)  # the target by another name; a bug would replace only the link
    before = snapshot(grid_home)
    cases = [
        (("contact-sheet", proj, "-o", grid_home / "t.mpg"), "target clip"),
        (("render", proj, "-o", grid_home / "t.mpg", "--format", "mp4"), "target clip"),
        (("contact-sheet", proj, "-o", proj / "project.json"), "project"),
        (("render", proj, "-o", proj / "project.json"), ""),
        (("render", proj, "-o", proj / "cache" / "x.mp4"), "part of the project"),
        (("events", proj, "--export", proj / "project.json"), ""),
        (("events", proj, "--export", grid_home / "t.mpg"), "target clip"),
        (("events", proj, "--import", grid_home / "s.txt", "--export", grid_home / "s.txt"), ""),
        (("dub", target, dubber, "--script", grid_home / "s.txt", "-o", grid_home / "s.txt"), ""),
        (("dub", target, dubber, "-o", grid_home / "x.mp4", "--review", grid_home / "x.mp4"), "same place"),
        (("dub", target, dubber, "-o", grid_home / "x.mp4", "--project", grid_home / "out"), "other files"),
    ]
    for argv, word in cases:
        code, err, _ = run(*argv, "--quiet" if argv[0] in ("dub", "render", "contact-sheet") else "--overwrite",
                           cwd=grid_home)
        one_line_error(code, err, word)
    assert_only(before, snapshot(grid_home))
    (grid_home / "t.mpg").unlink()
    (grid_home / "s.txt").unlink()


def test_an_existing_output_is_replaced_only_when_told(grid_home):
    proj = grid_home / "out" / "dub.vdub"
    out = grid_home / "events.TextGrid"
    out.write_text("mine")
    code, err, _ = run("events", proj, "--export", out, cwd=grid_home)
    one_line_error(code, err, "--overwrite")
    assert out.read_text() == "mine"
    code, err, _ = run("events", proj, "--export", out, "--overwrite", cwd=grid_home)
    assert code == 0, err
    assert out.read_text().startswith('File type = "ooTextFile"')
    out.unlink()


# ----------------------------------------------------------------------------- medium: one line, not a traceback


@pytest.mark.parametrize("content", ["null", "[]", '{"schema_version": 1, "media": {"target": {"path": 3, '
                                     '"size": 1, "sha256": "x"}, "dubber": {"path": "d", "size": 1, "sha256": "x"}}}',
                                     '{"schema_version": 1, "media": []}', "{",
                                     # the choices of the schema-2 layout (in "extra") and of schema 3, damaged
                                     '{"schema_version": 2, "media": {"target": {"path": "t", "size": 1, "sha256": '
                                     '"x"}, "dubber": null, "dub_audio": {"path": "d", "size": 1, "sha256": "x"}}, '
                                     '"extra": {"gains": {"jawOpen": "loud"}}}',
                                     '{"schema_version": 3, "media": {"target": {"path": "t", "size": 1, "sha256": '
                                     '"x"}, "dubber": {"path": "d", "size": 1, "sha256": "x"}}, '
                                     '"faces": {"target": true}}'])
def test_damaged_project_json(home, content):
    p = home / "p.vdub"
    p.mkdir()
    (p / "project.json").write_text(content)
    before = snapshot(home)
    for argv in (("info", p), ("render", p, "-o", "r.mp4"), ("events", p)):
        code, err, _ = run(*argv, cwd=home)
        one_line_error(code, err, "project.json")
    assert_only(before, snapshot(home))


@pytest.mark.parametrize("param", [("w_m", -1.0), ("feather_radius", float("nan")), ("w_f", float("inf")),
                                   ("closure_window", 2.5), ("interior_mode", "auto")])
def test_bad_parameters_are_named(grid_home, param):
    src = grid_home / "out" / "dub.vdub" / "project.json"
    data = json.loads(src.read_text())
    data["params"][param[0]] = param[1]
    p = grid_home / f"bad-{param[0]}.vdub"
    p.mkdir()
    orig = Project.load(src.parent)
    data["media"]["target"]["path"] = os.path.relpath(orig.target_path(), p)  # the copy lives elsewhere
    data["media"]["dubber"]["path"] = os.path.relpath(orig.dubber_path(), p)
    (p / "project.json").write_text(json.dumps(data))  # json writes NaN/Infinity as Python's json reads them
    code, err, _ = run("render", p, "-o", grid_home / "never.mp4", "--quiet", cwd=grid_home)
    one_line_error(code, err, param[0])
    assert not (grid_home / "never.mp4").exists()
    shutil.rmtree(p)


def test_truncated_track_array_is_captured_again(grid_home, tmp_path):
    work = tmp_path / "copy.vdub"
    shutil.copytree(grid_home / "out" / "dub.vdub", work)
    data = json.loads((work / "project.json").read_text())
    orig = Project.load(grid_home / "out" / "dub.vdub")
    data["media"]["target"]["path"] = os.path.relpath(orig.target_path(), work)
    data["media"]["dubber"]["path"] = os.path.relpath(orig.dubber_path(), work)
    (work / "project.json").write_text(json.dumps(data))
    track = next((work / "arrays").glob("target_track.*.npz"))
    track.write_bytes(track.read_bytes()[:500])
    dub_track = next((work / "arrays").glob("dubber_track.*.npz"))
    shutil.copy(next((grid_home / "out" / "dub.vdub" / "arrays").glob("target_track.*.npz")), dub_track)
    code, err, out = run("info", work, "--json", cwd=tmp_path)
    assert code == 0, err
    info = json.loads(out)
    assert info["target"]["tracked"] is False  # damaged: not used
    assert info["dubber"]["tracked"] is False  # the target's arrays under the dubber's name: refused
    code, err, _ = run("contact-sheet", work, "-o", tmp_path / "sheet.png", "--max-events", "1", "--quiet",
                       cwd=tmp_path)
    assert code == 0 and not any("Traceback" in e for e in err), err


def test_contact_sheet_numbers_are_bounded(grid_home):
    proj = grid_home / "out" / "dub.vdub"
    before = snapshot(grid_home)
    for flag, value in (("--columns", 0), ("--cell", 0), ("--cell", 100000), ("--max-events", -1)):
        code, err, _ = run("contact-sheet", proj, "-o", grid_home / "sheet.png", flag, value, cwd=grid_home)
        one_line_error(code, err, flag)
    assert_only(before, snapshot(grid_home))


def test_names_too_long_and_just_long_enough(grid_home):
    proj = grid_home / "out" / "dub.vdub"
    code, err, _ = run("events", proj, "--export", grid_home / ("x" * 300 + ".TextGrid"), cwd=grid_home)
    one_line_error(code, err, "longer than 255 bytes")
    name = "y" * (249 - len(".TextGrid")) + ".TextGrid"
    assert len(name.encode()) == 249
    code, err, _ = run("events", proj, "--export", grid_home / name, cwd=grid_home)
    assert code == 0, err
    assert (grid_home / name).is_file()
    assert not [p for p in grid_home.iterdir() if ".part" in p.name]
    (grid_home / name).unlink()


def test_bad_text_inputs(home):
    (home / "latin1.txt").write_bytes("caf\xe9 au lait".encode("latin-1"))
    before = snapshot(home)
    code, err, _ = run("dub", "media/noface.mp4", "media/noface.mp4", "--script", "latin1.txt", "-o", "o.mp4",
                       "--quiet", cwd=home)
    one_line_error(code, err, "UTF-8")
    code, err, _ = run("dub", "media/noface.mp4", "media/noface.mp4", "--script", "notes", "-o", "o.mp4",
                       "--quiet", cwd=home)
    one_line_error(code, err, "folder")
    assert_only(before, snapshot(home))


def test_outputs_that_cannot_be_written(home):
    before = snapshot(home)
    for argv, word in (
        (("dub", "media/noface.mp4", "media/noface.mp4", "-o", "."), ""),
        (("dub", "media/noface.mp4", "media/noface.mp4", "-o", "out.xyz"), ".xyz"),
        (("dub", "media/noface.mp4", "media/noface.mp4", "-o", "out.avi"), ".avi"),
        (("dub", "media/noface.mp4", "media/noface.mp4", "-o", "earlier.mp4"), "--overwrite"),
        (("dub", "media/noface.mp4", "media/noface.mp4", "-o", "keep.txt/out.mp4"), "not a folder"),
        (("dub", "media/noface.mp4", "media/noface.mp4", "-o", "x" * 300 + ".mp4"), "255"),
        (("dub", "media/noface.mp4", "media/noface.mp4", "-o", "out.mp4", "--format", "prores"), ".mp4"),
    ):
        code, err, _ = run(*argv, "--quiet", cwd=home)
        one_line_error(code, err, word)
    assert_only(before, snapshot(home))


def test_bad_media_inputs(home):
    os.mkfifo(home / "pipe.mp4")
    before = snapshot(home)
    for src, word in (("pipe.mp4", "pipe"), ("/dev/zero", "not a media file"), ("keep.txt", "keep.txt"),
                      ("absent.mp4", "not found")):
        code, err, _ = run("dub", src, "media/noface.mp4", "-o", "o.mp4", "--quiet", cwd=home, timeout=60)
        one_line_error(code, err, word)
    assert_only(before, snapshot(home))


def test_truncated_mp4_is_said(home, testdata):
    full = home / "full.mp4"
    from vdub_studio.media import transcode_passthrough

    transcode_passthrough(require(testdata / "video" / "grid_bbaf2n.mpg"), full)
    data = full.read_bytes()
    (home / "half.mp4").write_bytes(data[: len(data) // 2])
    before = snapshot(home)
    code, err, _ = run("dub", "half.mp4", "full.mp4", "-o", "o.mp4", "--quiet", cwd=home)
    one_line_error(code, err, "ends early")
    assert_only(before, snapshot(home))


def test_broken_pipe_is_quiet(grid_home):
    proj = grid_home / "out" / "dub.vdub"
    code, err, out = run(cwd=grid_home, shell=f"{sys.executable} -m vdub_studio info {proj} | head -1; "
                                               "exit ${PIPESTATUS[0]}")
    assert out.count("\n") == 1
    assert err == [] and code in (0, 141)


def test_textgrid_import_without_events_tier_is_refused(grid_home, testdata):
    proj = grid_home / "out" / "dub.vdub"
    n_before = len(Project.load(proj).events)
    assert n_before > 0
    words_only = require(testdata / "speech" / "praatio_bobby_words.TextGrid")
    before = snapshot(grid_home)
    code, err, _ = run("events", proj, "--import", words_only, cwd=grid_home)
    one_line_error(code, err, "no events interval tier")
    assert_only(before, snapshot(grid_home))
    assert len(Project.load(proj).events) == n_before


def test_stale_part_files_of_a_killed_run_are_cleaned(grid_home):
    proj = grid_home / "out" / "dub.vdub"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)  # a process that has ended
    stale = grid_home / f".ev.{pid}-abc123.part.TextGrid"
    stale.write_text("half")
    other = grid_home / f".other.{pid}-abc123.part.TextGrid"  # another output's: not ours to judge now
    other.write_text("half")
    code, err, _ = run("events", proj, "--export", grid_home / "ev.TextGrid", cwd=grid_home)
    assert code == 0, err
    assert not stale.exists() and other.exists()
    other.unlink()
    (grid_home / "ev.TextGrid").unlink()


def test_disk_full_is_one_line_and_leaves_nothing(grid_home, tmp_path):
    small = tmp_path / "small"
    small.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(small)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root and mount rights)")
    try:
        (small / "filler").write_bytes(b"\0" * (240 * 1024))
        before = snapshot(small)
        proj = grid_home / "out" / "dub.vdub"
        code, err, _ = run("render", proj, "-o", small / "r.mp4", "--quiet", cwd=tmp_path)
        one_line_error(code, err, "space")
        code, err, _ = run("contact-sheet", proj, "-o", small / "c.png", "--quiet", cwd=tmp_path)
        one_line_error(code, err, "space")
        assert_only(before, snapshot(small))
    finally:
        subprocess.run(["umount", str(small)], check=False)


def test_read_only_project_folder(grid_home, tmp_path):
    ro = tmp_path / "ro"
    shutil.copytree(grid_home / "out" / "dub.vdub", ro / "p.vdub")
    data = json.loads((ro / "p.vdub" / "project.json").read_text())
    orig = Project.load(grid_home / "out" / "dub.vdub")
    data["media"]["target"]["path"] = os.path.relpath(orig.target_path(), ro / "p.vdub")
    data["media"]["dubber"]["path"] = os.path.relpath(orig.dubber_path(), ro / "p.vdub")
    (ro / "p.vdub" / "project.json").write_text(json.dumps(data))
    if subprocess.run(["mount", "--bind", str(ro), str(ro)], capture_output=True).returncode != 0:
        pytest.skip("cannot bind-mount here (needs root and mount rights)")
    try:
        if subprocess.run(["mount", "-o", "remount,ro,bind", str(ro)], capture_output=True).returncode != 0:
            pytest.skip("cannot remount read-only here")
        before = snapshot(ro)
        code, err, _ = run("info", ro / "p.vdub", cwd=tmp_path)  # reading needs no writing
        assert code == 0, err
        code, err, _ = run("render", ro / "p.vdub", "-o", tmp_path / "from_ro.mp4", "--range", "0:3", "--quiet",
                           cwd=tmp_path)  # the disposable cache cannot be written: the render goes on
        assert code == 0, err
        code, err, _ = run("events", ro / "p.vdub", "--import", tmp_path / "none.TextGrid", cwd=tmp_path)
        one_line_error(code, err, "none.TextGrid")
        tg = tmp_path / "ev.TextGrid"
        code, err, _ = run("events", grid_home / "out" / "dub.vdub", "--export", tg, cwd=tmp_path)
        assert code == 0, err
        code, err, _ = run("events", ro / "p.vdub", "--import", tg, cwd=tmp_path)
        one_line_error(code, err, "read-only")
        assert_only(before, snapshot(ro))
    finally:
        subprocess.run(["umount", str(ro)], check=False)


def test_face_choices_are_checked_and_said(tmp_path, testdata):
    import av

    grid = require(testdata / "video" / "grid_bbaf2n.mpg")
    two = tmp_path / "two.mp4"
    subprocess.run(["ffmpeg", "-loglevel", "error", "-i", str(grid), "-i", str(grid), "-filter_complex",
                    "[0:v][1:v]hstack[v]", "-map", "[v]", "-map", "0:a", "-t", "1", str(two)], check=True)
    assert av.open(str(two)).streams.video[0].width == 720
    before = snapshot(tmp_path)
    code, err, _ = run("dub", two, grid, "--target-face", "2", "-o", "o.mp4", "--quiet", cwd=tmp_path)
    one_line_error(code, err, "face index 2", "count from 0")
    code, err, _ = run("dub", two, grid, "--target-face", "5000,10", "-o", "o.mp4", "--quiet", cwd=tmp_path)
    one_line_error(code, err, "outside")
    assert_only(before, snapshot(tmp_path))


# ----------------------------------------------------------------------------- found by a reviewer, kept fixed


def test_sigterm_cleans_up_like_ctrl_c_and_keeps_what_others_put_there(tmp_path, testdata):
    import signal
    import time

    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    dubber = require(testdata / "video" / "grid_pwij3p.mpg")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "vdub_studio", "dub", str(target), str(dubber), "-o",
                             "shared/a.mp4", "--quiet"], cwd=tmp_path, env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (tmp_path / "shared" / "a.vdub" / "project.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    (tmp_path / "shared" / "mine.txt").write_text("the user's, written while the dub ran")
    proc.send_signal(signal.SIGTERM)
    err = [line for line in proc.communicate(timeout=120)[1].splitlines() if line.strip()]
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert len(err) == 1 and "SIGTERM" in err[0] and "Traceback" not in err[0]
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == ["shared", "shared/mine.txt"]


def test_info_only_reads(grid_home):
    proj = grid_home / "out" / "dub.vdub"
    before = snapshot(proj)
    code, err, _ = run("info", proj, "--json", cwd=grid_home)
    assert code == 0, err
    assert_only(before, snapshot(proj))


def test_damaged_appearance_cache_is_estimated_again(grid_home, tmp_path):
    work = tmp_path / "copy.vdub"
    shutil.copytree(grid_home / "out" / "dub.vdub", work)
    data = json.loads((work / "project.json").read_text())
    orig = Project.load(grid_home / "out" / "dub.vdub")
    data["media"]["target"]["path"] = os.path.relpath(orig.target_path(), work)
    data["media"]["dubber"]["path"] = os.path.relpath(orig.dubber_path(), work)
    (work / "project.json").write_text(json.dumps(data))
    caches = list((work / "cache").glob("estimate_appearance-*.npz"))
    assert caches
    with np.load(caches[0]) as z:
        arrays = {k: np.array(z[k]) for k in z.files}
    arrays["albedo"][:] = np.nan
    np.savez(caches[0], **arrays)
    code, err, _ = run("render", work, "-o", tmp_path / "r.mp4", "--range", "20:24", "--quiet", cwd=tmp_path)
    assert code == 0, err
    np.savez(caches[0], only=np.zeros(2))  # the arrays it needs are missing
    code, err, _ = run("render", work, "-o", tmp_path / "r2.mp4", "--range", "0:2", "--quiet", cwd=tmp_path)
    assert code == 0, err


@pytest.mark.parametrize("content", [
    '{"schema_version": 1, "media": {"target": {"path": "t.mp4", "size": 1, "sha256": "x"}, "dubber": {"path": '
    '"t.mp4", "size": 1, "sha256": "x"}}, "curve_overrides": [{"x": "y"}]}',
    "[" * 100000 + "]" * 100000,
    '{"schema_version": "one"}',
])
def test_more_damaged_project_json(home, content):
    p = home / "p.vdub"
    p.mkdir()
    (p / "project.json").write_text(content)
    for argv in (("info", p), ("render", p, "-o", "r.mp4", "--range", "0:2")):
        code, err, _ = run(*argv, cwd=home)
        one_line_error(code, err, "project.json")


def test_import_that_would_wipe_every_event_is_refused(grid_home, tmp_path):
    from praatio import textgrid

    proj = grid_home / "out" / "dub.vdub"
    n_before = len(Project.load(proj).events)
    outside = textgrid.Textgrid()
    outside.addTier(textgrid.IntervalTier("events", [(10.0, 10.1, "bilabial")], 0, 11))
    outside.save(str(tmp_path / "outside.TextGrid"), format="long_textgrid", includeBlankSpaces=True)
    points = textgrid.Textgrid()
    points.addTier(textgrid.PointTier("events", [(1.0, "bilabial")], 0, 3))
    points.save(str(tmp_path / "points.TextGrid"), format="long_textgrid", includeBlankSpaces=True)
    before = snapshot(grid_home)
    for tg, word in (("outside", "outside"), ("points", "no events interval tier")):
        code, err, _ = run("events", proj, "--import", tmp_path / f"{tg}.TextGrid", cwd=grid_home)
        one_line_error(code, err, word)
    assert_only(before, snapshot(grid_home))
    assert len(Project.load(proj).events) == n_before


def test_textgrid_from_a_pipe_and_one_line_usage_errors(grid_home, tmp_path):
    proj = grid_home / "out" / "dub.vdub"
    tg = tmp_path / "ev.TextGrid"
    code, err, _ = run("events", proj, "--export", tg, cwd=tmp_path)
    assert code == 0, err
    code, err, out = run(cwd=tmp_path, shell=f'{sys.executable} -m vdub_studio events "{proj}" --import <(cat "{tg}")')
    assert code == 0, err
    assert "imported" in out
    code, err, _ = run("render", proj, cwd=tmp_path)  # no -o
    one_line_error(code, err, "-o")
    code, err, _ = run("contact-sheet", proj, "-o", "s.png", "--columns", "abc", cwd=tmp_path)
    one_line_error(code, err, "--columns")
