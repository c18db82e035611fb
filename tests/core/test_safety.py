"""core.safety: outputs checked before any work, and the ledger of what a run created."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from vdub_studio.core.atomic import atomic_path, atomic_write_text
from vdub_studio.core.safety import (NAME_MAX, CreatedPaths, Output, OutputError, check_outputs, is_within, part_name,
                                     read_text_input, remove_stale_parts, same_path)

ROOT = Path(__file__).resolve().parents[2]


def test_same_path_sees_links_and_dots(tmp_path):
    f = tmp_path / "a.mp4"
    f.write_bytes(b"x")
    (tmp_path / "hard.mp4").hardlink_to(f)
    (tmp_path / "soft.mp4").symlink_to(f)
    assert same_path(f, tmp_path / "sub" / ".." / "a.mp4")
    assert same_path(f, tmp_path / "hard.mp4") and same_path(f, tmp_path / "soft.mp4")
    assert not same_path(f, tmp_path / "b.mp4")
    assert is_within(tmp_path / "x" / "y", tmp_path) and not is_within(tmp_path, tmp_path / "x")


def test_check_outputs_refuses_what_would_destroy(tmp_path):
    clip = tmp_path / "media" / "clip.mp4"
    clip.parent.mkdir()
    clip.write_bytes(b"x")
    proj = tmp_path / "p.vdub"
    (proj / "arrays").mkdir(parents=True)
    (proj / "project.json").write_text("{}")
    inputs = [("target clip", clip)]

    def refused(out, word, **kw):
        with pytest.raises(OutputError, match=word):
            check_outputs([out], inputs=inputs, projects=[proj], **kw)

    refused(Output(clip, "-o"), "it is the target clip")
    refused(Output(tmp_path / "media", "-o", folder=True), "holds the target clip")
    refused(Output(tmp_path, "-o", folder=True), "holds")
    refused(Output(proj / "project.json", "-o"), "part of the project")
    refused(Output(proj / "arrays" / "x.npz", "-o"), "part of the project")
    refused(Output(proj, "-o", folder=True), "project p.vdub")
    refused(Output(tmp_path / "x.avi", "-o", suffixes=(".mp4",)), r"\.avi is not a format")
    refused(Output(tmp_path / ("n" * (NAME_MAX + 1)), "-o"), "longer than 255 bytes")
    (tmp_path / "old.mp4").write_bytes(b"old")
    refused(Output(tmp_path / "old.mp4", "-o"), "--overwrite")
    check_outputs([Output(tmp_path / "old.mp4", "-o")], inputs=inputs, overwrite=True)
    (tmp_path / "dir.mp4").mkdir()
    refused(Output(tmp_path / "dir.mp4", "-o"), "is a folder", overwrite=True)
    with pytest.raises(OutputError, match="same place"):
        check_outputs([Output(tmp_path / "a.mp4", "-o"), Output(tmp_path / "a.mp4", "--review")])
    assert clip.read_bytes() == b"x" and (proj / "project.json").read_text() == "{}"


def test_png_sequence_folder_rules(tmp_path):
    seq = tmp_path / "seq"
    check_outputs([Output(seq, folder=True)])  # new
    seq.mkdir()
    check_outputs([Output(seq, folder=True)])  # empty
    (seq / "frame_000000.png").write_bytes(b"png")
    (seq / "audio.wav").write_bytes(b"wav")
    with pytest.raises(OutputError, match="--overwrite"):
        check_outputs([Output(seq, folder=True)])
    check_outputs([Output(seq, folder=True)], overwrite=True)  # only an earlier sequence: may go
    (seq / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="other files"):
        check_outputs([Output(seq, folder=True)], overwrite=True)
    web = tmp_path / "webapp"  # names a sequence may hold, but no frame: not an earlier sequence
    web.mkdir()
    (web / "manifest.json").write_text("{}")
    (web / "audio.wav").write_text("a recording")
    with pytest.raises(OutputError, match="other files"):
        check_outputs([Output(web, folder=True)], overwrite=True)


def test_publish_without_replace_keeps_a_file_that_appeared(tmp_path):
    from vdub_studio.core.atomic import publish_file

    target = tmp_path / "out.mp4"
    with pytest.raises(OutputError, match="appeared while this run was writing"):
        with atomic_path(target, replace=False) as tmp:
            tmp.write_text("ours")
            target.write_text("another run's")
    assert target.read_text() == "another run's" and [p.name for p in tmp_path.iterdir()] == ["out.mp4"]
    t2 = tmp_path / "t.part"
    t2.write_text("x")
    publish_file(t2, tmp_path / "new.mp4", replace=False)
    assert (tmp_path / "new.mp4").read_text() == "x" and not t2.exists()


def test_png_writer_never_replaces_a_folder_with_other_content(tmp_path):
    import numpy as np

    from vdub_studio.core.errors import MediaError
    from vdub_studio.media import VideoWriter

    out = tmp_path / "seq"
    out.mkdir()
    (out / "mine.txt").write_text("mine")
    with pytest.raises(MediaError, match="other files"):
        with VideoWriter(out, fps=25, width=9, height=7, format="png") as w:
            w.write(np.zeros((7, 9, 3), np.uint8))
    assert sorted(p.name for p in out.iterdir()) == ["mine.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["seq"]  # its temporary folder is gone too
    (out / "mine.txt").unlink()
    with VideoWriter(out, fps=25, width=9, height=7, format="png") as w:  # empty: used, odd size kept
        w.write(np.zeros((7, 9, 3), np.uint8))
    from vdub_studio.media import probe

    assert probe(out / "frame_000000.png").display_size == (9, 7)


def test_ledger_removes_only_what_it_created(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "keep.txt").write_text("keep")
    ledger = CreatedPaths()
    ledger.mkdir(tmp_path / "mine" / "new" / "deeper")
    before = os.listdir(tmp_path / "mine")
    (tmp_path / "mine" / "made").mkdir()
    (tmp_path / "mine" / "made" / "x.npz").write_text("made by the run")
    ledger.add_new_entries(tmp_path / "mine", before)
    assert (tmp_path / "mine" / "new") in ledger and (tmp_path / "mine") not in ledger
    ledger.remove()
    assert sorted(os.listdir(tmp_path / "mine")) == ["keep.txt"]


def test_ledger_keeps_what_others_put_into_a_folder_it_made(tmp_path):
    ledger = CreatedPaths()
    proj = ledger.mkdir(tmp_path / "shared" / "p.vdub")
    ledger.add_project_entries(proj)
    (proj / "arrays").mkdir()
    (proj / "arrays" / "t.npz").write_text("ours")
    (proj / "project.json").write_text("{}")
    (tmp_path / "shared" / "theirs.mp4").write_text("another run's output")
    ledger.remove()
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["shared", "theirs.mp4"]
    ledger = CreatedPaths()
    proj = ledger.mkdir(tmp_path / "alone" / "p.vdub")
    ledger.add_project_entries(proj)
    (proj / "cache").mkdir()
    (proj / "cache" / "k.npz").write_text("ours")
    (proj / "notes.txt").write_text("the user's, written during the run")
    ledger.remove()
    assert sorted(p.relative_to(tmp_path).as_posix() for p in (tmp_path / "alone").rglob("*")) == [
        "alone/p.vdub", "alone/p.vdub/notes.txt"]


def test_atomic_path_failure_removes_its_temporary_file_and_new_folders(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic_path(tmp_path / "a" / "b" / "out.txt") as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_temporary_names_stay_within_255_bytes(tmp_path):
    name = "é" * 120 + ".TextGrid"  # 249 bytes of UTF-8
    assert len(name.encode()) == 249
    assert len((part_name(tmp_path / name, ".TextGrid") + "abcdefgh.part.TextGrid").encode()) <= NAME_MAX
    atomic_write_text(tmp_path / name, "x")
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_stale_parts_of_dead_processes_are_removed(tmp_path):
    dead = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                              capture_output=True, text=True).stdout)
    stale = tmp_path / f".out.{dead}-x1y2.part.mp4"
    live = tmp_path / f".out.{os.getpid()}-x1y2.part.mp4"  # a run still going: never touched
    foreign = tmp_path / ".out.mp4.mine"
    for p in (stale, live, foreign):
        p.write_bytes(b"x")
    assert remove_stale_parts(tmp_path / "out.mp4", ".mp4") == [stale]
    assert live.exists() and foreign.exists()


def test_read_text_input_reads_pipes_and_refuses_non_utf8(tmp_path):
    r, w = os.pipe()
    os.write(w, "place white\n".encode())
    os.close(w)
    assert read_text_input(f"/dev/fd/{r}", "script").strip() == "place white"
    os.close(r)
    (tmp_path / "l1.txt").write_bytes("caf\xe9".encode("latin-1"))
    with pytest.raises(Exception, match="not UTF-8"):
        read_text_input(tmp_path / "l1.txt", "script")


#: Every place in the code that deletes or renames a file, with what it removes. A new one must be
#: reviewed against the rule (only what this run created, or the program's own disposable results).
DELETION_SITES = {
    "vdub_studio/core/safety.py": 6,        # the ledger and stale temporary files of dead processes
    "vdub_studio/core/atomic.py": 3,        # the rename (or link) of a finished temporary file onto its target
    "vdub_studio/core/project.py": 1,       # the autosave, replaced by the save the user asked for
    "vdub_studio/media/encode.py": 6,       # the PNG sequence's temporary folder, an earlier sequence (checked)
    "vdub_studio/pipeline/cache.py": 3,     # damaged or cleared stage-cache entries (cache/ is disposable)
    "vdub_studio/pipeline/motion.py": 2,    # damaged face-model and alignment cache entries
    "vdub_studio/pipeline/stages.py": 1,    # an older capture of the same role in arrays/
    "vdub_studio/capture/models.py": 5,     # the model cache's own temporary and corrupt files
    "vdub_studio/pipeline/frame_store.py": 1,  # the prepared-frame store's own temporary file, unlinked once open
    "vdub_studio/gui/main_window.py": 1,    # the autosave, after the user discards or saves
    "vdub_studio/pipeline/provenance.py": 3,  # an export of this run whose signing failed; its half-written index
    "vdub_studio/pipeline/reel.py": 6,      # the reel built under a pid-tagged temporary name, renamed into place;
                                            # a replaced reel (--overwrite, reel files only: checked) goes last
    "vdub_studio/pipeline/signing.py": 2,   # the local certificate's own temporary folder, renamed into place
    "vdub_studio/pipeline/reel_review.py": 1,  # an older thumbnail of the same shot (NAME.<16 hex>.png) in the
                                               # reel's disposable cache/thumbnails/
    "vdub_studio/bench/picture.py": 1,      # the bench's own 2160p clip, in its own temporary folder, once measured
    "vdub_studio/bench/picture_long.py": 1,  # the bench's own long shots and dubs, in its own temporary folder
}


def test_every_deletion_site_is_reviewed():
    pattern = re.compile(r"rmtree\(|\.unlink\(|os\.remove\(|\.rmdir\(|os\.replace\(|shutil\.move\(|os\.rename\(")
    found = {}
    for p in sorted((ROOT / "vdub_studio").rglob("*.py")):
        n = len(pattern.findall(p.read_text(encoding="utf-8")))
        if n:
            found[p.relative_to(ROOT).as_posix()] = n
    assert found == DELETION_SITES
