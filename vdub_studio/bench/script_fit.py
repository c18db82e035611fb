"""``vdub-studio bench script-fit``: does the script check tell a dub's own script from a wrong one?

Every recording with a known script (``testdata/speech`` and the three GRID clips)
is aligned to its own script and to the script of every other recording, as heard
(``clean``), band-limited to 8 kHz (``narrow``, as a telephone or an old dub
track), and with white noise at 10 dB SNR (``noisy``). For each pair the
:func:`~vdub_studio.speech.align.script_fit` is measured. Figures: the lowest fit
of an own script (it must stay above the bound :data:`~vdub_studio.speech.align.MIN_SCRIPT_FIT`
so that no matching script is refused; ``own_unaligned`` names those that do
not align at all), the highest fit of another recording's
script among those that align at all, and how many of each the bound accepts.
"""

from __future__ import annotations

from math import gcd
from pathlib import Path

import numpy as np

from vdub_studio.core.errors import SpeechError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.speech.align import MIN_SCRIPT_FIT, script_fit

#: Listening conditions of the dub audio.
CONDITIONS = ("clean", "narrow", "noisy")
#: Signal-to-noise ratio of the ``noisy`` condition in dB.
NOISY_SNR_DB = 10.0


def recordings(testdata: Path) -> list[tuple[str, Path, str]]:
    """``(name, audio, script)`` of every recording whose script is known."""
    from vdub_studio.bench.align import VISUAL_CLIPS, cases

    out = [(c["name"], Path(c["audio"]), c["script"]) for c in cases(testdata)]
    have = {p.name for _, p, _ in out}
    out += [(Path(clip).stem, Path(testdata) / "video" / clip, script)
            for clip, script in VISUAL_CLIPS.items() if clip not in have]
    return [r for r in out if r[1].is_file()]


def degrade(samples: np.ndarray, rate: int, condition: str) -> tuple[np.ndarray, int]:
    """The samples as heard in ``condition`` (noise is seeded: the figures repeat)."""
    from scipy.signal import resample_poly

    if condition == "clean":
        return samples, rate
    if condition == "narrow":
        g = gcd(8000, rate)
        return resample_poly(samples, 8000 // g, rate // g).astype(np.float32), 8000
    if condition == "noisy":
        power = float(np.mean(samples.astype(np.float64) ** 2))
        noise = np.random.default_rng(7).normal(0.0, np.sqrt(power / 10 ** (NOISY_SNR_DB / 10)), samples.size)
        return np.clip(samples + noise, -1.0, 1.0).astype(np.float32), rate
    raise ValueError(f"unknown condition {condition!r}")


def run(*, testdata: Path, progress: Progress | None = None) -> dict:
    """Fit of own and other scripts per condition; returns JSON-ready figures."""
    from vdub_studio.bench.align import read_audio

    progress = progress or null_progress()
    recs = recordings(testdata)
    own: dict[str, list[float]] = {c: [] for c in CONDITIONS}
    other: dict[str, list[float]] = {c: [] for c in CONDITIONS}
    unaligned = {c: 0 for c in CONDITIONS}
    own_unaligned: dict[str, list[str]] = {c: [] for c in CONDITIONS}
    worst: dict[str, dict] = {}
    steps = len(recs) * len(CONDITIONS)
    for i, (name, path, _) in enumerate(recs):
        samples, rate = read_audio(path)
        for k, cond in enumerate(CONDITIONS):
            progress.update(i * len(CONDITIONS) + k, steps, f"{name}, {cond}")
            x, r = degrade(samples, rate, cond)
            for other_name, _, script in recs:
                try:
                    fit = script_fit(x, r, script)
                except SpeechError:
                    if other_name == name:
                        own_unaligned[cond].append(name)
                    else:
                        unaligned[cond] += 1
                    continue
                (own if other_name == name else other)[cond].append(fit)
                if other_name != name and fit > worst.get(cond, {}).get("fit", -np.inf):
                    worst[cond] = {"audio": name, "script_of": other_name, "fit": round(fit, 1)}
    out: dict = {"min_script_fit": MIN_SCRIPT_FIT, "recordings": len(recs)}
    for cond in CONDITIONS:
        o, w = np.asarray(own[cond]), np.asarray(other[cond])
        out[cond] = {
            "own_fit_min": round(float(o.min()), 1) if o.size else None,
            "own_fit_median": round(float(np.median(o)), 1) if o.size else None,
            "own_refused": int(np.count_nonzero(o < MIN_SCRIPT_FIT)) + len(own_unaligned[cond]),
            "own_unaligned": own_unaligned[cond],
            "other_fit_max": round(float(w.max()), 1) if w.size else None,
            "other_aligned": int(w.size),
            "other_unaligned": unaligned[cond],
            "other_accepted": int(np.count_nonzero(w >= MIN_SCRIPT_FIT)),
            "other_best": worst.get(cond),
        }
    pairs = sum(out[c]["other_aligned"] + out[c]["other_unaligned"] for c in CONDITIONS)
    out["own_refused"] = sum(out[c]["own_refused"] for c in CONDITIONS)
    out["other_accepted"] = sum(out[c]["other_accepted"] for c in CONDITIONS)
    out["other_pairs"] = pairs
    return out
