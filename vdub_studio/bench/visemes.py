"""Benchmark ``viseme-table``: measure the fallback viseme shapes of the audio-driven motion.

For each clip of the shared material the face is tracked, the clip's own
audio is force-aligned with its transcript (the GRID clips) or its phones are
recognised (the 512x512 clips, which have none), each frame is
labelled with its phone (:func:`~vdub_studio.synthesis.audio_drive.frame_phones`)
and its viseme class, and the mouth weights' deviation from the speaker's rest
pose (most neutral frame) is collected per class. The table printed is the
median deviation per class and weight, pooled over the clips, rounded to 0.01,
with weights below 0.02 and classes seen on fewer than 4 frames left out: what
:data:`~vdub_studio.synthesis.audio_drive.VISEME_TABLE` holds. ``frames`` gives
the number of frames behind each class.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vdub_studio.core.progress import Progress, null_progress

#: Clips with their transcripts (GRID sentences; the 512x512 clips have none: phone recognition).
CLIPS: dict[str, str | None] = {
    "grid_bbaf2n.mpg": "bin blue at f two now",
    "grid_pwij3p.mpg": "place white in j three please",
    "grid_id2_vcd_swwp2s.mpg": "set white with p two soon",
    "sadtalker_WDA_KatieHill_000.mp4": None,
    "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4": None,
}

#: Classes seen on fewer frames are left out (they take their nearest class).
MIN_FRAMES = 4

#: Deviations below this are left out of the table.
MIN_DEVIATION = 0.02


def deviations_by_viseme(labels: np.ndarray, weights: np.ndarray, valid: np.ndarray) -> dict[str, np.ndarray]:
    """Mouth-weight deviations from the rest pose per viseme class, ``{class: (m, len(MOUTH_NAMES))}``."""
    from vdub_studio.synthesis.audio_drive import MOUTH_COLUMNS, viseme
    from vdub_studio.synthesis.transfer import rest_weights

    w = np.asarray(weights, dtype=np.float64)
    rest = rest_weights(w, valid=valid)
    dev = w[:, MOUTH_COLUMNS] - rest[list(MOUTH_COLUMNS)]
    out: dict[str, list] = {}
    for t, lab in enumerate(labels):
        if valid[t]:
            out.setdefault(viseme(lab), []).append(dev[t])
    return {k: np.array(v) for k, v in out.items()}


def table_from(deviations: dict[str, list[np.ndarray]]) -> tuple[dict[str, dict[str, float]], dict[str, int]]:
    """The median table (and frame counts) of pooled per-class deviations."""
    from vdub_studio.core.performance import MOUTH_NAMES

    table, counts = {}, {}
    for cls, parts in sorted(deviations.items()):
        d = np.concatenate(parts, axis=0)
        counts[cls] = int(len(d))
        if len(d) < MIN_FRAMES:
            continue
        med = np.median(d, axis=0)
        table[cls] = {n: round(float(v), 2) for n, v in zip(MOUTH_NAMES, med) if abs(v) >= MIN_DEVIATION}
    return table, counts


def run(*, testdata: Path, progress: Progress | None = None) -> dict:
    """Measure the table on the GRID clips (see the module docstring)."""
    from vdub_studio.capture import track_clip
    from vdub_studio.media.audio import read_audio
    from vdub_studio.speech.align import align_speech
    from vdub_studio.synthesis.audio_drive import SILENCE, frame_phones

    progress = progress or null_progress()
    pooled: dict[str, list[np.ndarray]] = {}
    for k, (name, script) in enumerate(CLIPS.items()):
        path = Path(testdata) / "video" / name
        track = track_clip(path, progress=progress.sub(k / len(CLIPS), (k + 0.8) / len(CLIPS), name))
        audio, rate = read_audio(path, rate=16000)
        al = align_speech(audio, rate, script=script)
        labels = frame_phones(al.phones, track.n_frames, track.fps)
        for cls, d in deviations_by_viseme(labels, track.blendshapes, np.asarray(track.valid)).items():
            if cls != SILENCE:
                pooled.setdefault(cls, []).append(d)
    table, counts = table_from(pooled)
    progress.update(1.0, message="viseme table measured")
    return {"benchmark": "viseme-table", "clips": list(CLIPS), "frames": counts, "table": table}
