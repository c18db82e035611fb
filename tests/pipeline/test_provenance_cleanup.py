"""A failed signing removes the export this run wrote, and only that (``docs/safety.md``)."""

from __future__ import annotations

import pytest

from vdub_studio.core.errors import VdubError
from vdub_studio.pipeline import provenance


def _fail(*args, **kwargs):
    raise VdubError("cannot attach the content credentials: the test said no")


def test_failed_signing_of_a_sequence_keeps_the_users_folder(tmp_path, monkeypatch):
    out = tmp_path / "frames"               # the user's empty folder, named as the output
    out.mkdir()
    for i in range(3):                      # what this run published into it
        (out / f"frame_{i:06d}.png").write_bytes(b"png")
    (out / "audio.wav").write_bytes(b"wav")
    monkeypatch.setattr(provenance, "attach_provenance", _fail)
    with pytest.raises(VdubError, match="the test said no"):
        provenance.publish_provenance(None, out, "png")
    assert out.is_dir() and list(out.iterdir()) == []


def test_failed_signing_of_a_file_removes_that_file_only(tmp_path, monkeypatch):
    out, other = tmp_path / "dub.mp4", tmp_path / "notes.txt"
    out.write_bytes(b"mp4")
    other.write_text("mine")
    monkeypatch.setattr(provenance, "attach_provenance", _fail)
    with pytest.raises(VdubError):
        provenance.publish_provenance(None, out, "mp4")
    assert not out.exists() and other.read_text() == "mine"
