"""A reel batch's rules: where Ray cannot run the shots run here; each task's thread budget, order and end."""

import os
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


def test_each_worker_keeps_its_share_of_the_cores():
    from vdub_studio.pipeline.reel_batch import run_threads, thread_budget

    assert [thread_budget(w, 2) for w in (1, 2, 3)] == [2, 1, 1]
    assert [thread_budget(w, 8) for w in (1, 2, 3, 8, 16)] == [8, 4, 2, 1, 1]
    assert thread_budget(0, 4) == 4          # no parallel tasks: the whole machine
    assert run_threads(2, "10.0.0.5:6379") == 1   # a cluster runs one task per CPU of a node


def test_a_worker_environment_limits_the_libraries_and_the_decoders(monkeypatch):
    from vdub_studio.media._container import THREADS_ENV, decode_threads
    from vdub_studio.pipeline.reel_batch import LIBRARY_THREADS_ENV, worker_env

    env = worker_env(3)
    assert env[THREADS_ENV] == "3" and all(env[k] == "3" for k in LIBRARY_THREADS_ENV)
    assert "OMP_NUM_THREADS" in env and "OPENBLAS_NUM_THREADS" in env
    assert worker_env(0)[THREADS_ENV] == "1"
    monkeypatch.delenv(THREADS_ENV, raising=False)
    assert decode_threads() == 0             # this process: FFmpeg's own choice, one per core
    for value, expect in (("2", 2), ("nonsense", 0), ("-4", 0)):
        monkeypatch.setenv(THREADS_ENV, value)
        assert decode_threads() == expect


def test_a_decoder_opened_under_a_budget_uses_it(monkeypatch, tmp_path):
    """The budget reaches the decoder FFmpeg opens (and a caller's explicit count still wins)."""
    import numpy as np

    from vdub_studio.media import VideoWriter
    from vdub_studio.media._container import THREADS_ENV, open_input, set_threads, video_stream

    path = tmp_path / "clip.mp4"
    with VideoWriter(path, fps=25, width=64, height=48) as writer:
        for i in range(3):
            writer.write(np.full((48, 64, 3), 40 * i, np.uint8))
    monkeypatch.setenv(THREADS_ENV, "1")
    with open_input(path) as c:
        stream = video_stream(c, path)
        set_threads(stream, None)
        assert stream.codec_context.thread_count == 1
        set_threads(stream, 3)
        assert stream.codec_context.thread_count == 3


def test_the_longest_shots_go_first():
    from vdub_studio.pipeline.reel_batch import ShotJob, longest_first

    jobs = [ShotJob(n, f"/{n}") for n in ("s1", "s2", "s3", "s4", "s5")]
    work = {"s1": 150, "s2": 190, "s3": 150, "s4": 190, "s5": 0}
    assert [j.shot for j in longest_first(jobs, work)] == ["s2", "s4", "s1", "s3", "s5"]
    assert [j.shot for j in longest_first(jobs, {})] == ["s1", "s2", "s3", "s4", "s5"]   # unknown: as listed


def test_a_jobs_work_is_the_frames_it_tracks(tmp_path):
    """An analysis tracks the actor's and the dubber's clips; a render draws the actor's frames."""
    import numpy as np

    from vdub_studio.core.project import Project
    from vdub_studio.media import VideoWriter
    from vdub_studio.pipeline.reel_batch import ShotJob, job_work

    clips = {}
    for name, n in (("target", 7), ("dubber", 5)):
        clips[name] = tmp_path / f"{name}.mp4"
        with VideoWriter(clips[name], fps=25, width=32, height=32) as writer:
            for i in range(n):
                writer.write(np.full((32, 32, 3), 30 * i, np.uint8))
    folder = tmp_path / "shot.vdub"
    Project.create(folder, clips["target"], clips["dubber"])
    assert job_work(ShotJob("s", str(folder))) == 12
    assert job_work(ShotJob("s", str(folder), "render", str(tmp_path / "out"))) == 7
    (folder / "project.json").write_text("{damaged")
    assert job_work(ShotJob("s", str(folder))) == 0    # its task says what is wrong


def test_a_task_yields_its_outcome_last(tmp_path):
    """The Ray task body (a generator) run here: a shot whose project is damaged ends with its outcome."""
    from vdub_studio.core.reel import ShotStatus
    from vdub_studio.pipeline.reel_batch import ShotJob, ShotOutcome, _remote_run

    folder = tmp_path / "shot.vdub"
    folder.mkdir()
    (folder / "project.json").write_text("{damaged")
    items = list(_remote_run(ShotJob("shot_01", str(folder))))
    outcome = items[-1]
    assert isinstance(outcome, ShotOutcome) and all(not isinstance(i, ShotOutcome) for i in items[:-1])
    assert outcome.shot == "shot_01" and not outcome.ok and outcome.status is ShotStatus.NEEDS_REVIEW
    assert "damaged" in outcome.error and outcome.pid == os.getpid()
