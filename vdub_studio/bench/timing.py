"""``vdub-studio bench timing``: how exactly takes are placed in stems, and cuts found in clips.

Placement: the audio of every real clip is put, as a take, into a stem at a
known sample (seeded), under silence or under another clip's voice at -12 dB,
and at the take's own rate or at 48 kHz (resampled with SciPy, not by the
project). Each stem is written as a 16-bit WAV and the take is placed by the
same code ``dub`` runs (:func:`vdub_studio.pipeline.timing.match_take`, which
reads both files). ``placement_error_samples_max`` is the largest distance in
stem samples from where the take was put (aim 0), ``placement_confidence_min``
the lowest confidence of those true placements, ``unrelated_confidence_max`` the
highest confidence of a take against stems it is not in (all must be refused:
``unrelated_refused``).

Cuts: every ordered pair of different clips is joined at 360x288 with a hard cut
after a seeded 30-70 frames; ``cut_error_frames_max`` is the largest distance of
a found cut from the true one among ``cuts_found`` of ``cuts_made``, and
``false_cuts`` counts cuts reported elsewhere, including in the five clips as
they are. ``cut_detect_ratio_vs_decode`` is the time of the cut detection of
each clip over a plain decode of it run side by side (the detection decodes too).
"""

from __future__ import annotations

import itertools
import tempfile
import time
from pathlib import Path

import numpy as np

from vdub_studio.bench import CLIPS
from vdub_studio.core.errors import MediaError
from vdub_studio.core.progress import Progress, null_progress

STEM_EXTRA_S = 3.0   #: a stem is this much longer than its take
BED_GAIN = 0.25


def _write_wav(path: Path, samples: np.ndarray, rate: int) -> None:
    import av

    ints = np.clip(np.round(samples * 32768), -32768, 32767).astype(np.int16).reshape(1, -1)
    with av.open(str(path), "w", format="wav") as c:
        st = c.add_stream("pcm_s16le", rate=rate)
        st.layout = "mono"
        frame = av.AudioFrame.from_ndarray(ints, format="s16", layout="mono")
        frame.sample_rate, frame.pts = rate, 0
        for p in st.encode(frame):
            c.mux(p)
        for p in st.encode(None):
            c.mux(p)


def _placements(clips: list[Path], tmp: Path, rng, progress: Progress) -> dict:
    from scipy.signal import resample_poly

    from vdub_studio.media import read_audio
    from vdub_studio.pipeline.timing import check_match, match_take, measure_take

    errors, confs, unrelated, refused = [], [], [], True
    cases = list(itertools.product(range(len(clips)), (None, "voice"), (None, 48000)))
    for i, (k, bed, out_rate) in enumerate(cases):
        take, rate = read_audio(clips[k], rate=None)
        if out_rate is not None and out_rate != rate:
            g = np.gcd(out_rate, rate)
            take = resample_poly(take, out_rate // g, rate // g)
            rate = out_rate
        n = len(take) + int(STEM_EXTRA_S * rate)
        stem = np.zeros(n)
        if bed:
            other, _ = read_audio(clips[(k + 1) % len(clips)], rate=rate)
            stem[:min(len(other), n)] += BED_GAIN * other[:n]
        lag = int(rng.integers(-len(take) // 4, n - len(take)))
        a, b = max(lag, 0), max(-lag, 0)
        m = min(len(take) - b, n - a)
        stem[a:a + m] += take[b:b + m]
        path = tmp / f"stem_{i}.wav"
        _write_wav(path, stem, rate)
        found = match_take(clips[k], path)
        errors.append(abs(found.lag - lag))
        confs.append(found.confidence)
        in_stem = {k, (k + 1) % len(clips)} if bed else {k}
        for j in sorted(set(range(len(clips))) - in_stem):   # takes that are not in this stem
            wrong = measure_take(clips[j], path)
            unrelated.append(wrong.confidence)
            try:
                check_match(wrong, clips[j], path)
                refused = False
            except MediaError:
                pass
        progress.update(i + 1, len(cases), message=f"placement {i + 1}/{len(cases)}")
    return {"placement_cases": len(cases), "placement_error_samples_max": int(max(errors)),
            "placement_confidence_min": round(float(min(confs)), 3),
            "unrelated_confidence_max": round(float(max(unrelated)), 3), "unrelated_refused": refused}


def _cuts(clips: list[Path], tmp: Path, rng, progress: Progress) -> dict:
    import cv2

    from vdub_studio.media import VideoWriter, iter_frames
    from vdub_studio.media.cuts import detect_cuts

    pairs = [(a, b) for a in range(len(clips)) for b in range(len(clips)) if a != b]
    made, exact, worst, false = 0, 0, 0, 0
    for i, (a, b) in enumerate(pairs):
        first = int(rng.integers(30, 71))
        out = tmp / f"joined_{i}.mp4"
        with VideoWriter(out, fps=25, width=360, height=288) as writer:
            for clip, start, stop in ((clips[a], 0, first), (clips[b], 0, 40)):
                for _, rgb in iter_frames(clip, start=start, stop=stop):
                    if rgb.shape[:2] != (288, 360):
                        rgb = cv2.resize(rgb, (360, 288), interpolation=cv2.INTER_AREA)
                    writer.write(rgb)
        found = [c.frame for c in detect_cuts(out)]
        made += 1
        near = [f for f in found if abs(f - first) <= 2]
        if near:
            exact += int(near[0] == first)
            worst = max(worst, abs(near[0] - first))
        else:
            worst = max(worst, 999)
        false += len(found) - len(near[:1])
        progress.update(i + 1, len(pairs), message=f"cuts {i + 1}/{len(pairs)}")
    ratios = []
    for clip in clips:
        t0 = time.perf_counter()
        for _ in iter_frames(clip):
            pass
        t1 = time.perf_counter()
        false += len(detect_cuts(clip))
        t2 = time.perf_counter()
        ratios.append((t2 - t1) / max(t1 - t0, 1e-9))
    return {"cuts_made": made, "cuts_found": exact, "cut_error_frames_max": worst, "false_cuts": false,
            "cut_detect_ratio_vs_decode": round(float(np.median(ratios)), 2)}


def run(*, testdata: Path, progress: Progress | None = None) -> dict:
    """Figures of the take placement and of the cut detection on the real clips."""
    progress = progress or null_progress()
    clips = [testdata / "video" / c for c in CLIPS if (testdata / "video" / c).is_file()]
    if len(clips) < 2:
        raise MediaError(f"bench timing needs at least two clips in {testdata / 'video'}")
    rng = np.random.default_rng(10)
    with tempfile.TemporaryDirectory(prefix="vdub-bench-timing-") as tmp:
        out = _placements(clips, Path(tmp), rng, progress.sub(0.0, 0.5, "placement"))
        out.update(_cuts(clips, Path(tmp), rng, progress.sub(0.5, 1.0, "cuts")))
    return out
