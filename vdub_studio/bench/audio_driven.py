"""``audio-driven`` benchmark: the mouth moved by the dub stem alone, against the dubber's real mouth.

For each pair of the ``quality`` benchmark (:data:`vdub_studio.bench.quality.PAIRS`)
the dubber's video is hidden from the pipeline: only its audio, written to a
WAV file in a temporary folder, is given as the stem (conformed to the
picture: sample 0 at the target's first frame). The audio-driven project
(:mod:`vdub_studio.pipeline.audio_motion`) is analysed and rendered; every frame
is re-tracked with the same tracker (:func:`~vdub_studio.pipeline.metrics.composite_quality`),
and compared with the dubber's own tracked mouth. The same pair is also dubbed
video-driven (the dubber clip with the same stem, offset 0: the stem is its own
audio), so that each figure has its video-driven counterpart beside it.

Per pair:

``open_corr_audio`` / ``open_corr_video`` / ``open_corr_untouched``
    Correlation of the re-tracked mouth opening with the dubber's real, tracked one.
``open_corr_audio_mesh``
    The same for the synthesised mesh itself (before rendering and re-tracking).
``closure_hit_rate_audio`` / ``closure_hit_rate_video``
    Fraction of the project's bilabial events in which the re-tracked lips close.
``silence_motion_ratio`` / ``silence_motion_ratio_video``
    Mouth motion in the stem's silences of 300 ms or more, over the untouched
    target's in the same silences (at most 1: as still as the original).
``audio_phones``
    How the phones were found (aligned, recognised, acoustic).
``open_corr_envelope`` / ``open_corr_acoustic_bound`` / ``open_corr_acoustic_bound_causal``
    What the stem's acoustics carry of the dubber's opening at all
    (:mod:`vdub_studio.bench.opening_bound`): the stem's syllable envelope
    against it, and the best held-out correlation of a ridge map from the
    stem's features trained on the hidden dubber's own opening (an optimistic,
    speaker-dependent estimate; ``acoustic_bound_context`` says which context won).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from vdub_studio.core.progress import Progress, null_progress

#: What the actor says in each target shot (the GRID transcript; the 512x512 shot has none).
TARGET_SCRIPTS: dict[str, str | None] = {"grid_bbaf2n.mpg": "bin blue at f two now",
                                         "sadtalker_WDA_KatieHill_000.mp4": None}


def write_stem(clip: Path, out: Path) -> Path:
    """The audio of ``clip`` (from its first video frame on) as a 16-bit WAV file: a stem without the picture."""
    from scipy.io import wavfile

    from vdub_studio.media import read_audio

    x, rate = read_audio(clip, rate=None, mono=True)
    wavfile.write(out, int(rate), (np.clip(x, -1.0, 1.0) * 32767.0).astype(np.int16))
    return out


def _figures(proj, progress: Progress, dubber_track, dubber_fps: float) -> tuple[dict, object]:
    from vdub_studio.pipeline.dub import analyse, build_renderer
    from vdub_studio.pipeline.metrics import composite_quality

    res = analyse(proj, progress=progress.sub(0.0, 0.4, "analysis"))
    renderer = build_renderer(proj, target=res["target_track"], motion=res["motion"],
                              progress=progress.sub(0.4, 0.6, "appearance"))
    try:
        fig = composite_quality(proj, res["target_track"], dubber_track, res["motion"], renderer,
                                dubber_fps=dubber_fps, progress=progress.sub(0.6, 1.0, "rendering + re-tracking"))
    finally:
        renderer.close()
    return fig, res["motion"]


def _ratio(a: float, b: float) -> float:
    return float(a / b) if np.isfinite(a) and np.isfinite(b) and b > 0 else float("nan")


def _pair(testdata: Path, name: str, work: Path, progress: Progress) -> dict:
    from vdub_studio.bench.opening_bound import opening_bounds
    from vdub_studio.bench.quality import PAIRS
    from vdub_studio.capture import track_clip
    from vdub_studio.core.project import MethodParams, Project
    from vdub_studio.media import probe, read_audio
    from vdub_studio.core.face_geometry import inner_lip_gap, track_lip_gap
    from vdub_studio.pipeline.metrics import correlation

    tname, dname, script = PAIRS[name]
    target, dubber = testdata / "video" / tname, testdata / "video" / dname
    stem = write_stem(dubber, work / f"{name}-stem.wav")
    dubber_track = track_clip(dubber, progress=progress.sub(0.0, 0.1, "tracking the hidden dubber"))
    dfps = float(probe(dubber).fps)
    proj_a = Project.create(work / f"{name}-audio.vdub", target, None, dub_audio=stem, script=script,
                            target_script=TARGET_SCRIPTS.get(tname))
    fig_a, motion_a = _figures(proj_a, progress.sub(0.1, 0.55, "audio-driven"), dubber_track, dfps)
    proj_v = Project.create(work / f"{name}-video.vdub", target, dubber, dub_audio=stem, script=script,
                            params=MethodParams(dubber_offset_s=0.0))
    fig_v, _ = _figures(proj_v, progress.sub(0.55, 1.0, "video-driven"), dubber_track, dfps)
    mesh_open = inner_lip_gap(motion_a.synthesised_geometry())
    real_open = track_lip_gap(dubber_track)
    n = min(len(mesh_open), len(real_open))
    stem_x, stem_rate = read_audio(stem, rate=None, mono=True)
    bounds = opening_bounds(stem_x, int(stem_rate), real_open, dfps)
    return {
        "target": tname, "dubber_audio_only": dname, "script": bool(script),
        "target_script": bool(TARGET_SCRIPTS.get(tname)),
        "audio_phones": motion_a.audio.phones,
        "open_corr_audio": fig_a["open_corr"], "open_corr_video": fig_v["open_corr"],
        "open_corr_untouched": fig_a["open_corr_untouched"],
        "open_corr_audio_mesh": correlation(mesh_open[:n], real_open[:n]),
        "closure_hit_rate_audio": fig_a["closure_hit_rate"], "closure_hit_rate_video": fig_v["closure_hit_rate"],
        "bilabial_events_audio": fig_a["bilabial_events"], "bilabial_events_video": fig_v["bilabial_events"],
        "silence_motion_ratio": _ratio(fig_a["silence_motion"], fig_a["silence_motion_untouched"]),
        "silence_motion_ratio_video": _ratio(fig_v["silence_motion"], fig_v["silence_motion_untouched"]),
        "silences": fig_a["silences"],
        "outside_mask_identical": bool(fig_a["outside_mask_identical"]),
        "fallback_fraction": motion_a.audio.fallback_fraction,
        "actor_frames_used": motion_a.audio.actor_frames_used,
        "frames": fig_a["frames"],
        **bounds,
    }


def run(*, testdata: Path, progress: Progress | None = None, pairs: tuple[str, ...] | None = None) -> dict:
    """Run the benchmark; one object of figures per pair (see the module docstring)."""
    from vdub_studio.bench.quality import PAIRS

    progress = progress or null_progress()
    pairs = tuple(PAIRS) if pairs is None else pairs
    out: dict = {"benchmark": "audio-driven"}
    with tempfile.TemporaryDirectory(prefix="vdub-audio-driven-") as tmp:
        for k, name in enumerate(pairs):
            out[name] = _pair(Path(testdata), name, Path(tmp),
                              progress.sub(k / len(pairs), (k + 1) / len(pairs), name))
    return out
