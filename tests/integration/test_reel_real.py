"""A reel built from the real clips: shots, takes placed to the sample, the speaking face, batch on Ray.

The material (:func:`vdub_studio.bench.reel.build_material`) is made in a
temporary folder: five shots joined with hard cuts at one size (GRID speaker A,
the HDTF speaker, two GRID speakers side by side of whom the right one is
heard, a wall with speech over it, a face with no dub speech), the shots' own
dialogue on the picture's audio, a take per dubbed shot placed at a known
sample of the stem, and a take that belongs to no shot.

One Ray runtime serves the module (:func:`ray_runtime`); its finaliser shuts
it down and fails the run if any process it started is still alive.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.conftest import ROOT, require
from tests.pipeline.test_reel_timeline import write_timeline
from vdub_studio.bench.reel import build_material
from vdub_studio.cli.main import main
from vdub_studio.core.project import Project
from vdub_studio.core.reel import REEL_FILE, Reel, ShotStatus

pytestmark = pytest.mark.integration

SHOTS = [(0, 75), (75, 175), (175, 250), (250, 290), (290, 330)]


@pytest.fixture(scope="module")
def material(testdata, tmp_path_factory):
    require(testdata / "video" / "grid_bbaf2n.mpg")
    mat = build_material(testdata, tmp_path_factory.mktemp("reel"), dubbed=3)
    assert mat.shots == SHOTS
    return mat


def _new(mat, reel, *extra):
    return ["reel", "new", str(reel), "--picture", str(mat.picture), "--dub-audio", str(mat.stem),
            "--takes", *[str(t) for t in mat.takes], "--quiet", *extra]


@pytest.fixture(scope="module")
def made(material):
    """``reel new`` without a timeline (shots from the cuts), and what it printed."""
    import contextlib
    import io

    folder = material.picture.parent / "cuts.vdubreel"
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        assert main(_new(material, folder)) == 0
    return folder, out.getvalue(), err.getvalue()


def test_cuts_are_found_within_one_frame_and_takes_to_the_sample(material, made):
    folder, printed, warned = made
    reel = Reel.load(folder, check_media=True)
    assert len(reel.shots) == len(SHOTS)
    for s, (a, b) in zip(reel.shots, SHOTS):
        assert abs(s.start - a) <= 1 and abs(s.stop - b) <= 1
    placed = {Path(t.media.path).name: t for t in reel.takes}
    for name, lag in material.lags.items():
        assert placed[name].offset_samples == lag and placed[name].rate == 44100 and placed[name].confidence > 0.9
    # each dubbed shot got the take the material put there; the stray take is listed, not placed
    assert [s.take for s in reel.shots] == ["grid_pwij3p", "take_aoc1", "grid_id2_vcd_swwp2s", None, None]
    assert not placed[material.unrelated].placed
    assert f"take {Path(material.unrelated).stem} matches no shot: its audio is not in the stem" in warned
    assert "wrote" in printed and "3 of 4 takes placed" in printed


def test_skips_and_the_speaking_face(made):
    reel = Reel.load(made[0])
    wall, quiet = reel.shots[3], reel.shots[4]
    assert wall.status is ShotStatus.SKIPPED and wall.skip_reason == "no face in the shot"
    assert quiet.status is ShotStatus.SKIPPED and quiet.skip_reason.startswith("no dub speech in its range")
    two = reel.shots[2]
    assert two.faces_seen == 2 and two.face_auto
    assert two.face[1] > 180            # the right-hand speaker is the one heard
    assert [s.status for s in reel.shots[:3]] == [ShotStatus.PENDING] * 3
    # the shot projects are today's projects, placed on the reel's timeline, following the chosen face
    proj = Project.load(reel.shot_project(two))
    assert list(proj.target_face) == two.face
    take = reel.take(two.take)
    assert proj.shot.dubber_start_s == pytest.approx(take.offset_samples / 44100 - 175 / 25, abs=1e-9)
    assert proj.shot.stem_start_s == pytest.approx(-7.0)


def test_info_lists_shots_and_takes_and_set_face(made, capsys, tmp_path):
    folder = made[0].parent / "faces.vdubreel"   # beside the original: its media references are relative
    shutil.copytree(made[0], folder)
    capsys.readouterr()
    assert main(["reel", "info", str(folder), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["shots_by_status"] == {"pending": 3, "skipped": 2}
    stray = [t for t in info["takes"] if not t["placed"]]
    assert len(stray) == 1 and "not in the stem" in stray[0]["matches_no_shot"]
    assert info["shots"][2]["face_chosen"] == "automatically"
    assert main(["reel", "set-face", str(folder), "shot_03", "0"]) == 0
    reel = Reel.load(folder)
    assert reel.shot("shot_03").face == 0 and not reel.shot("shot_03").face_auto
    assert Project.load(reel.shot_project("shot_03")).target_face == 0
    assert main(["reel", "info", str(folder)]) == 0
    assert "shot_03: frames 175-249, 00:00:07:00, pending, take grid_id2_vcd_swwp2s, face 0 (by the editor)" in \
        capsys.readouterr().out
    assert main(["reel", "set-face", str(folder), "shot_09", "0"]) == 2
    assert "no shot 'shot_09'" in capsys.readouterr().err


@pytest.mark.parametrize("suffix", [".otio", ".edl"])
def test_a_timeline_gives_the_shots_and_their_source_timecodes(material, tmp_path, capsys, suffix):
    # the last two shots only (cheap: one face survey of a wall), after a gap
    timeline = write_timeline(tmp_path / f"cut{suffix}", [(0, 40), (40, 80)], gap_first=250)
    folder = material.picture.parent / f"timeline{suffix[1:]}.vdubreel"
    assert main(_new(material, folder, "--timeline", str(timeline))) == 0
    reel = Reel.load(folder)
    assert [(s.start, s.stop) for s in reel.shots] == SHOTS[3:]
    assert [s.source_in for s in reel.shots] == ["01:00:00:00", "01:00:40:00"]
    assert [s.record_in for s in reel.shots] == ["00:00:10:00", "00:00:11:15"]
    assert [s.skip_reason for s in reel.shots][0] == "no face in the shot"
    assert reel.timeline is not None and reel.timeline.path.endswith(f"cut{suffix}")


def test_an_existing_reel_is_kept_unless_overwrite(material, tmp_path, capsys):
    timeline = write_timeline(tmp_path / "cut.otio", [(0, 40)], gap_first=290)
    folder = material.picture.parent / "again.vdubreel"
    assert main(_new(material, folder, "--timeline", str(timeline))) == 0
    reel = Reel.load(folder)
    reel.update_shot("shot_01", notes="the editor's note")
    reel.save()
    before = (folder / REEL_FILE).read_text()
    capsys.readouterr()
    assert main(_new(material, folder, "--timeline", str(timeline))) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "already holds a reel; pass --overwrite" in err
    assert (folder / REEL_FILE).read_text() == before
    assert main(_new(material, folder, "--timeline", str(timeline), "--overwrite")) == 0
    assert Reel.load(folder).shot("shot_01").notes == ""
    assert sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(".again")) == []


def test_a_damaged_reel_json_is_one_sentence(made, capsys):
    folder = made[0].parent / "damaged.vdubreel"
    shutil.copytree(made[0], folder)
    (folder / REEL_FILE).write_text('{"schema_version": 1, "shots": 3}')
    capsys.readouterr()
    assert main(["reel", "analyse", str(folder), "--workers", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "reel.json is damaged" in err


# ------------------------------------------------------------------ batch


def _tree_mtimes(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def killed(made):
    """A copy of the reel whose ``reel analyse --workers 0`` was killed (SIGKILL) after its first shot."""
    folder = made[0].parent / "killed.vdubreel"
    shutil.copytree(made[0], folder)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-m", "vdub_studio", "reel", "analyse", str(folder), "--workers", "0",
                             "--shots", "shot_01", "shot_03", "--quiet"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and proc.poll() is None:
            if Reel.load(folder).shot("shot_01").status is not ShotStatus.PENDING:
                break
            time.sleep(0.2)
    finally:
        proc.send_signal(signal.SIGKILL)
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL, err.decode()[-500:]
    return folder


@pytest.mark.slow
def test_resume_after_a_kill_does_not_recompute_finished_shots(killed):
    from vdub_studio.pipeline.reel_batch import analyse_reel, analysis_jobs

    reel = Reel.load(killed)
    assert reel.shot("shot_01").status is ShotStatus.ANALYSED
    assert reel.shot("shot_03").status is ShotStatus.PENDING       # killed while it ran
    jobs, kept = analysis_jobs(reel, ["shot_01", "shot_03"])
    assert kept == ["shot_01"] and [j.shot for j in jobs] == ["shot_03"]
    before = _tree_mtimes(reel.shot_project("shot_01"))
    summary = analyse_reel(reel, workers=0, shots=["shot_01"])
    assert summary.ran == [] and summary.kept == ["shot_01"]
    assert _tree_mtimes(reel.shot_project("shot_01")) == before   # not one file of the finished shot rewritten


def _descendants(root: int | None = None) -> set[int]:
    """Every live process below ``root`` (default: this one), from /proc."""
    parent: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                parent[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    out, todo = set(), [os.getpid() if root is None else root]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out.update(kids)
        todo.extend(kids)
    return out


@pytest.fixture(scope="module")
def ray_runtime():
    """One local Ray runtime (2 CPUs) for the module; afterwards no process it started may survive."""
    from vdub_studio.pipeline.reel_batch import RayRuntime

    before = _descendants()
    runtime = RayRuntime(2).__enter__()
    yield runtime
    runtime.__exit__(None, None, None)
    deadline = time.monotonic() + 30
    left = _descendants() - before
    while left and time.monotonic() < deadline:
        time.sleep(0.5)
        left = _descendants() - before
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not left, f"Ray left processes running: {sorted(left)}"


@pytest.fixture(scope="module")
def on_ray(made, ray_runtime):
    """A copy of the reel analysed on Ray, its second shot's project damaged so that it fails."""
    from vdub_studio.pipeline.reel_batch import analyse_reel

    folder = made[0].parent / "ray.vdubreel"
    shutil.copytree(made[0], folder)
    reel = Reel.load(folder)
    (reel.shot_project("shot_02") / "project.json").write_text("{damaged")
    events = []
    summary = analyse_reel(reel, workers=2, shots=["shot_01", "shot_02", "shot_03"], on_event=events.append)
    return folder, summary, events


@pytest.mark.slow
def test_warming_reaches_every_worker(ray_runtime):
    """Each of the runtime's two workers imports the analysis path once (what bench reel warms first)."""
    from vdub_studio.pipeline.reel_batch import warm_workers

    seconds, warmed = warm_workers(2)
    assert warmed == 2 and seconds > 0


@pytest.mark.slow
def test_a_failing_shot_leaves_the_others_analysed(on_ray):
    from vdub_studio.pipeline.reel_batch import analyse_reel, thread_budget

    folder, summary, events = on_ray
    reel = Reel.load(folder)
    assert summary.failed == ["shot_02"]
    s2 = reel.shot("shot_02")
    assert s2.status is ShotStatus.NEEDS_REVIEW and "project.json is damaged" in s2.error and "\n" not in s2.error
    assert reel.shot("shot_01").status is ShotStatus.ANALYSED and reel.shot("shot_03").status is ShotStatus.ANALYSED
    assert len({o.pid for o in summary.outcomes.values()} - {os.getpid()}) >= 1       # ran on workers
    assert os.getpid() not in {o.pid for o in summary.outcomes.values()}
    # each of the two workers kept its share of the machine's cores; this process keeps them all
    assert {o.threads for o in summary.outcomes.values()} == {thread_budget(2)}
    progress = [e for e in events if e.kind == "progress" and e.shot == "shot_01"]
    assert progress and max(e.fraction for e in progress) > 0.5
    assert [e.fraction for e in events if e.shot is None][-1] == 1.0
    # the analysis followed the chosen face: the right-hand speaker
    track = np.load(next((reel.shot_project("shot_03") / "arrays").glob("target_track.*.npz")))
    assert np.nanmean(track["landmarks"][:, :, 0]) > 180
    # run again: the analysed shots are kept, the failing one is tried (and fails) again
    again = analyse_reel(reel, workers=2, shots=["shot_01", "shot_02", "shot_03"])
    assert again.kept == ["shot_01", "shot_03"] and again.ran == ["shot_02"] and again.failed == ["shot_02"]


@pytest.mark.slow
def test_a_shot_from_a_worker_is_bit_identical_to_one_made_in_process(on_ray, killed, tmp_path):
    """shot_01 analysed and rendered on a Ray worker, and analysed and rendered in a process of its own."""
    from vdub_studio.pipeline.reel_batch import ShotJob, render_reel, run_shot

    worker_reel, in_process = Reel.load(on_ray[0]), Reel.load(killed)
    a, b = worker_reel.shot_project("shot_01"), in_process.shot_project("shot_01")
    pa, pb = Project.load(a), Project.load(b)
    from vdub_studio.pipeline.graph import stored_summary

    assert stored_summary(pa) == stored_summary(pb)
    def without_ids(events):   # an event's id is made fresh for each new event
        return [{k: v for k, v in e.to_dict().items() if k != "id"} for e in events]

    assert pa.events and without_ids(pa.events) == without_ids(pb.events)
    for role in ("target", "dubber"):
        ta, tb = (np.load(next((p / "arrays").glob(f"{role}_track.*.npz"))) for p in (a, b))
        assert sorted(ta.files) == sorted(tb.files)
        for k in ta.files:
            assert np.array_equal(ta[k], tb[k], equal_nan=ta[k].dtype.kind in "fc"), (role, k)
    summary = render_reel(worker_reel, fmt="png", workers=2, provenance=False, shots=["shot_01"])
    assert not summary.failed and summary.outcomes["shot_01"].pid != os.getpid()
    here = run_shot(ShotJob("shot_01", str(b), "render", str(tmp_path / "here"), "png", False))
    assert here.ok and here.frames == 75
    frames_w = sorted((worker_reel.folder / "renders" / "shot_01").glob("frame_*.png"))
    frames_h = sorted((tmp_path / "here").glob("frame_*.png"))
    assert len(frames_w) == len(frames_h) == 75
    from vdub_studio.media import iter_frames

    changed = 0
    for (t, original), fw, fh in zip(iter_frames(worker_reel.shot_clip("shot_01")), frames_w, frames_h):
        iw, ih = cv2.imread(str(fw), cv2.IMREAD_UNCHANGED), cv2.imread(str(fh), cv2.IMREAD_UNCHANGED)
        assert np.array_equal(iw, ih), fw.name
        changed += not np.array_equal(cv2.cvtColor(iw, cv2.COLOR_BGR2RGB), original)
    assert changed > 30        # the shot was dubbed, not passed through


def _start_times(pids) -> dict[int, str]:
    """Each live process's start time (so that a reused pid is not taken for the old process)."""
    out = {}
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z":
            out[pid] = fields[19]
    return out


def _alive(seen: dict[int, str]) -> dict[int, str]:
    now = _start_times(seen)
    return {pid: t for pid, t in now.items() if seen[pid] == t}


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")[:120]
    except OSError:
        return "?"


@pytest.mark.slow
def test_ctrl_c_stops_the_ray_run_and_leaves_no_process(made):
    folder = made[0].parent / "interrupted.vdubreel"
    shutil.copytree(made[0], folder)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-m", "vdub_studio", "reel", "analyse", str(folder), "--workers", "2",
                             "--quiet"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    seen: dict[int, str] = {}
    try:
        deadline = time.monotonic() + 180
        running = False
        while time.monotonic() < deadline and proc.poll() is None and not running:   # a shot runs on a worker
            seen.update(_start_times(_descendants(proc.pid)))
            running = any(_cmdline(pid).startswith("ray::_remote_run") for pid in seen)
            time.sleep(0.2)
        time.sleep(2.0)
        seen.update(_start_times(_descendants(proc.pid)))
        assert running and proc.poll() is None, "the run ended before it could be interrupted"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)
    assert proc.returncode == 130 and err.decode().strip().splitlines()[-1] == "vdub-studio: cancelled"
    deadline = time.monotonic() + 30
    while _alive(seen) and time.monotonic() < deadline:
        time.sleep(0.5)
    left = {pid: _cmdline(pid) for pid in _alive(seen)}
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, f"processes of the interrupted run still alive: {left}"
    reel = Reel.load(folder)     # saved whole; the interrupted shots are still to do
    assert all(s.status in (ShotStatus.PENDING, ShotStatus.SKIPPED) for s in reel.shots[:3])
