"""``vdub-studio --version``: the version, the source commit and the model hashes."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pocketsphinx
import pytest

from vdub_studio import __version__
from vdub_studio.capture.models import MODEL_SHA256
from vdub_studio.cli.main import main
from vdub_studio.pipeline.about import SPEECH_FILES, speech_model_sha256


def test_version_names_the_commit_and_both_models(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"vdub-studio {__version__}"
    head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert lines[1].startswith(f"commit: {head}")
    assert lines[2].startswith(f"face model: face_landmarker.task sha256 {MODEL_SHA256} (")
    assert lines[3] == f"speech model: pocketsphinx en-us sha256 {speech_model_sha256()}"
    assert lines[4].startswith("content credentials: c2pa-python 0.38")


def test_speech_model_hash_covers_each_file(tmp_path, monkeypatch):
    copy = tmp_path / "model"
    for name in SPEECH_FILES:
        (copy / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(Path(pocketsphinx.get_model_path()) / name, copy / name)
    monkeypatch.setattr(pocketsphinx, "get_model_path", lambda *a: str(copy))
    same = speech_model_sha256()
    assert same == speech_model_sha256() and len(same) == 64
    with open(copy / "en-us/en-us/noisedict", "ab") as fh:
        fh.write(b"\n")
    assert speech_model_sha256() != same
