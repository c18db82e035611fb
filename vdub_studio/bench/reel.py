"""``bench reel``: a reel built from the real clips, analysed in this process and on Ray side by side.

The material (:func:`build_material`) is made in a temporary folder from
``testdata/video``: a picture of shots joined with hard cuts and scaled to one
size (the GRID speakers, the HDTF speaker, a shot showing two people of which
one speaks, a shot of the studio wall), the original dialogue of each shot on
the picture's audio track, one dubber take per dubbed shot, a stem holding
each take's audio at a known sample of its shot, and a take whose audio is in
no shot. ``reel new`` builds the reel once; two copies of it are analysed from
scratch, one in this process shot after shot (``sequential_s``) and one on a
local Ray runtime with ``workers`` workers (``parallel_s``, the runtime's
start-up reported apart as ``ray_start_s``). This process is warm when its
run starts (``reel new`` has imported the analysis path and loaded its kernels
for the face survey), so the workers are warmed first as well
(:func:`~vdub_studio.pipeline.reel_batch.warm_workers`, reported apart as
``worker_warmup_s``): both runs then time the shots' own work. Each worker keeps
its share of the cores (``threads_per_worker``: the budget of its decoders and
numeric libraries, :func:`~vdub_studio.pipeline.reel_batch.thread_budget`);
this process's run keeps them all, as ``--workers 0`` does. The CPU time each run got
(``sequential_cpu_s``, ``parallel_cpu_s``: all threads of the process, summed
over the workers and this process as their driver) over its wall time says how many cores it actually had on a
shared machine (``cores_used_*``).

Figures: ``shots`` (analysed), ``workers``, ``sequential_s``, ``parallel_s``,
``speedup`` = sequential / parallel, ``overhead_s_per_shot`` =
(workers x parallel - sequential) / shots (the time the distribution costs per
shot beyond a perfect split), and ``placement_error_samples_max``: the largest
distance, in stem samples, between where a take was placed and where the
material put it.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vdub_studio.core.progress import Progress, null_progress

SIZE = (360, 288)
FPS = 25
RATE = 44100


@dataclass(frozen=True)
class Material:
    """Test material of a reel (all in one temporary folder).

    Attributes
    ----------
    picture, stem : Path
    takes : list of Path
        The dubber's takes, the unrelated one last.
    shots : list of (start, stop)
        The picture's shots.
    lags : dict
        Take file name -> the stem sample where the material put its sample 0.
    unrelated : str
        File name of the take that belongs to no shot.
    speaking : dict
        Shot index -> index from the left of the face that speaks (shots showing several).
    """

    picture: Path
    stem: Path
    takes: list[Path]
    shots: list[tuple[int, int]]
    lags: dict[str, int]
    unrelated: str
    speaking: dict[int, int]


def _frames(path: Path, start: int, stop: int) -> list[np.ndarray]:
    import cv2

    from vdub_studio.media import iter_frames

    w, h = SIZE
    out = []
    for _, rgb in iter_frames(path, start=start, stop=stop):
        out.append(rgb if rgb.shape[:2] == (h, w) else cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA))
    return out


def _two_faces(left: Path, right: Path, n: int) -> list[np.ndarray]:
    """The middle halves of two GRID shots side by side: two people, one frame."""
    a, b = _frames(left, 0, n), _frames(right, 0, n)
    w = SIZE[0]
    q = w // 4
    return [np.ascontiguousarray(np.concatenate([x[:, q:q + w // 2], y[:, q:q + w // 2]], axis=1)) for x, y in zip(a, b)]


def _wall(src: Path, n: int) -> list[np.ndarray]:
    """The top-left corner of a GRID shot (the studio wall, no face), scaled up."""
    import cv2

    return [cv2.resize(np.ascontiguousarray(f[:72, :90]), SIZE, interpolation=cv2.INTER_LINEAR)
            for f in _frames(src, 0, n)]


def _audio(path: Path, start_s: float, n: int) -> np.ndarray:
    from vdub_studio.media import read_audio

    x, _ = read_audio(path, rate=RATE, mono=True)
    i = int(round(start_s * RATE))
    seg = x[i:i + n]
    return np.pad(seg, (0, n - len(seg)))


def _write_take(path: Path, src: Path, start: int, stop: int) -> Path:
    """A take cut from a clip: its frames ``[start, stop)`` at their own size, with their audio."""
    from vdub_studio.media import AudioSource, VideoWriter, iter_frames, probe

    info = probe(src)
    w, h = info.display_size
    n = int(round((stop - start) * RATE / FPS))
    with VideoWriter(path, fps=FPS, width=w, height=h, audio=AudioSource.from_samples(
            _audio(src, start / FPS, n), RATE)) as writer:
        for _, rgb in iter_frames(src, start=start, stop=stop):
            writer.write(rgb)
    return path


def _write_pcm(path: Path, samples: np.ndarray, rate: int) -> None:
    import av

    ints = np.clip(np.round(samples * 32767), -32768, 32767).astype(np.int16)
    with av.open(str(path), "w", format="wav") as c:
        st = c.add_stream("pcm_s16le", rate=rate)
        st.layout = "mono"
        frame = av.AudioFrame.from_ndarray(ints.reshape(1, -1), format="s16", layout="mono")
        frame.sample_rate, frame.pts = rate, 0
        for p in st.encode(frame):
            c.mux(p)
        for p in st.encode(None):
            c.mux(p)


def build_material(testdata: Path, folder: Path, *, dubbed: int = 4) -> Material:
    """Write a reel's picture, stem and takes into ``folder`` (see the module docstring).

    Parameters
    ----------
    testdata : Path
        ``shared/testdata``.
    folder : Path
        An existing folder to write into.
    dubbed : int
        3 or 4 shots with a take (4 adds a second shot of the HDTF speaker).
    """
    from vdub_studio.media import AudioSource, VideoWriter, read_audio

    v = testdata / "video"
    grid_a, grid_b, grid_b2 = v / "grid_bbaf2n.mpg", v / "grid_pwij3p.mpg", v / "grid_id2_vcd_swwp2s.mpg"
    katie, aoc = v / "sadtalker_WDA_KatieHill_000.mp4", v / "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4"
    speech = testdata / "speech" / "mfa_michael.flac"
    takes = [grid_b, _write_take(folder / "take_aoc1.mp4", aoc, 0, 90), grid_b2]
    # (frames, original dialogue: (clip, start_s) or None, the take and its delay into the shot in samples)
    plan = [
        (_frames(grid_a, 0, 75), (grid_a, 0.0), (takes[0], 8821)),
        (_frames(katie, 0, 100), (katie, 0.0), (takes[1], 13231)),
        (_two_faces(grid_b, grid_a, 75), (grid_a, 0.0), (takes[2], 4411)),
    ]
    if dubbed >= 4:
        takes.append(_write_take(folder / "take_aoc2.mp4", aoc, 100, 190))
        plan.append((_frames(katie, 100, 200), (katie, 4.0), (takes[3], 6617)))
    plan.append((_wall(grid_a, 40), None, None))                 # a wall: speech in the stem, no face
    plan.append((_frames(katie, 150, 190), (katie, 6.0), None))  # a face, no dub speech
    shots, a = [], 0
    for frames, _, _ in plan:
        shots.append((a, a + len(frames)))
        a += len(frames)
    n_samples = int(round(a * RATE / FPS))
    stem = np.zeros(n_samples)
    dialogue = np.zeros(n_samples)
    lags: dict[str, int] = {}
    for (frames, orig, take), (s0, s1) in zip(plan, shots):
        i0, i1 = int(round(s0 * RATE / FPS)), int(round(s1 * RATE / FPS))
        if orig is not None:
            dialogue[i0:i1] = _audio(orig[0], orig[1], i1 - i0)
        if take is not None:
            x, _ = read_audio(take[0], rate=RATE, mono=True)
            lag = i0 + take[1]
            m = min(len(x), n_samples - lag)
            stem[lag:lag + m] += 0.8 * x[:m]
            lags[take[0].name] = lag
    wall = shots[len(plan) - 2]
    y, _ = read_audio(speech, rate=RATE, mono=True)
    i = int(round(wall[0] * RATE / FPS)) + 2205
    stem[i:i + len(y)] += 0.8 * y[:min(len(y), n_samples - i)]
    _write_pcm(folder / "stem.wav", stem, RATE)
    picture = folder / "picture.mp4"
    w, h = SIZE
    with VideoWriter(picture, fps=FPS, width=w, height=h, audio=AudioSource.from_samples(dialogue, RATE)) as writer:
        for frames, _, _ in plan:
            for f in frames:
                writer.write(f)
    unrelated = _write_take(folder / "take_elsewhere.mp4", katie, 0, 75)
    return Material(picture, folder / "stem.wav", takes + [unrelated], shots, lags, unrelated.name, {2: 1})


def run(*, testdata: Path, progress: Progress | None = None, workers: int = 2) -> dict:
    """Build the reel and analyse it twice: in this process, and on Ray (see the module docstring)."""
    from vdub_studio.core.reel import Reel
    from vdub_studio.pipeline.reel import new_reel
    from vdub_studio.pipeline.reel_batch import RayRuntime, analyse_reel, warm_workers

    progress = progress or null_progress()
    with tempfile.TemporaryDirectory(prefix="vdub-bench-reel-") as tmp:
        d = Path(tmp)
        mat = build_material(testdata, d)
        progress.update(0.05, message="material written")
        t0 = time.perf_counter()
        reel = new_reel(d / "seq.vdubreel", picture=mat.picture, stem=mat.stem, takes=mat.takes)
        new_s = time.perf_counter() - t0
        shutil.copytree(reel.folder, d / "par.vdubreel")
        progress.update(0.15, message="reel made")
        t0, c0 = time.perf_counter(), time.process_time()
        seq = analyse_reel(reel, workers=0)
        sequential_s, sequential_cpu = time.perf_counter() - t0, time.process_time() - c0
        progress.update(0.6, message="analysed in this process")
        par_reel = Reel.load(d / "par.vdubreel")
        with RayRuntime(workers) as runtime:
            warm_s, warmed = warm_workers(workers)   # as warm as this process is after `reel new`
            t0, c0 = time.perf_counter(), time.process_time()
            par = analyse_reel(par_reel, workers=workers)
            parallel_s = time.perf_counter() - t0
            # the workers' CPU on their shots, and this process's as their driver
            parallel_cpu = sum(o.cpu_s for o in par.outcomes.values()) + time.process_time() - c0
        progress.update(1.0, message="analysed on Ray")
        errors = [abs(t.offset_samples - mat.lags[Path(t.media.path).name]) for t in reel.takes
                  if Path(t.media.path).name in mat.lags and t.placed]
        missing = [n for n in mat.lags if n not in {Path(t.media.path).name for t in reel.takes if t.placed}]
        shots = len(seq.ran)
        failed = sorted(set(seq.failed) | set(par.failed))
        return {
            "shots": shots,
            "workers": workers,
            "sequential_s": round(sequential_s, 3),
            "parallel_s": round(parallel_s, 3),
            "speedup": round(sequential_s / parallel_s, 3) if parallel_s > 0 else None,
            "overhead_s_per_shot": round((workers * parallel_s - sequential_s) / shots, 3) if shots else None,
            "placement_error_samples_max": int(max(errors)) if errors and not missing else None,
            "ray_start_s": round(runtime.start_s, 3),
            "threads_per_worker": sorted({o.threads for o in par.outcomes.values()}),
            "worker_warmup_s": round(warm_s, 3), "workers_warmed": warmed,
            # how many of the machine's cores each run had: CPU seconds (all threads) over wall seconds
            "sequential_cpu_s": round(sequential_cpu, 3),
            "parallel_cpu_s": round(parallel_cpu, 3),
            "cores_used_sequential": round(sequential_cpu / sequential_s, 2),
            "cores_used_parallel": round(parallel_cpu / parallel_s, 2),
            "load_average_1min": round(os.getloadavg()[0], 2),
            "reel_new_s": round(new_s, 3),
            "shots_in_reel": len(reel.shots),
            "skipped": [s.name for s in reel.shots if s.status.value == "skipped"],
            "failed": failed,
            "unplaced_takes": [t.name for t in reel.takes if not t.placed],
            "face_choice_right": all(
                reel.shots[i].face is not None and reel.shots[i].faces_seen >= 2 and
                (reel.shots[i].face[1] > SIZE[0] / 2) == (k == 1) for i, k in mat.speaking.items()),
        }
