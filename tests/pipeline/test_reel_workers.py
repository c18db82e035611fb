"""Where Ray cannot run (a frozen build, or Ray missing), a reel runs its shots in this process."""

import sys

import pytest

from vdub_studio.core.errors import VdubError
from vdub_studio.pipeline import reel_batch
from vdub_studio.pipeline.reel_batch import local_workers, ray_available


def test_ray_is_available_in_the_development_environment():
    assert ray_available()
    assert local_workers(2, None) == (2, None)
    assert local_workers(0, None) == (0, None)


def test_a_frozen_build_runs_the_shots_one_after_another(monkeypatch):
    monkeypatch.setattr(sys, "frozen", True, raising=False)
    assert not ray_available()
    workers, note = local_workers(3, None)
    assert workers == 0 and "one after another" in note
    assert local_workers(0, None) == (0, None)   # asked for in-process: nothing to say


def test_joining_a_cluster_without_ray_is_one_sentence(monkeypatch):
    monkeypatch.setattr(reel_batch, "ray_available", lambda: False)
    with pytest.raises(VdubError, match="needs Ray"):
        local_workers(2, "10.0.0.5:6379")


def test_the_cli_says_so_and_exits_2(monkeypatch, tmp_path, capsys):
    from vdub_studio.cli.main import main

    monkeypatch.setattr(reel_batch, "ray_available", lambda: False)
    missing = tmp_path / "none.vdubreel"
    code = main(["reel", "analyse", str(missing), "--address", "10.0.0.5:6379"])
    err = capsys.readouterr().err
    assert code == 2 and "needs Ray" in err and "Traceback" not in err
    assert not missing.exists()
