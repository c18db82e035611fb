"""``vdub-studio bench align``: phone and word boundary errors of the speech alignment.

For each speech file with reference timings in ``testdata/speech`` (and the GRID clip
with its ``.align`` word timings) the script is force-aligned with
:func:`vdub_studio.speech.align_speech`, and every reference boundary is compared
with the boundary of the matching aligned phone (sequences matched by edit
distance). Figures are absolute errors in milliseconds: the median and 95th
percentile over the boundaries of /p b m/ (the lip closures), over /f v/, and over
all phones; per-file figures; and the same before the acoustic refinement step
(``raw_*``), so that its effect is measured. ``recognition_bilabial_recall`` and
``_precision`` say how often phone recognition *without* the script finds the
reference /p b m/ (within 50 ms), beside the same figures for the alignment.
``visual`` checks the language-independent source: on the GRID clips, the share of
aligned closures that a closed-lip run of the tracked speaker confirms.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.speech import align_speech
from vdub_studio.speech.align import SpeechAlignment
from vdub_studio.speech.g2p import ARPABET, ipa_to_arpabet
from vdub_studio.speech.refine import refine_phones

BILABIALS = frozenset({"P", "B", "M"})
LABIODENTALS = frozenset({"F", "V"})
_SILENT = frozenset({"", "sil", "sp", "pau", "spn", "<sil>", "#", "h#"})

#: MFA ("english_mfa") phone labels that the generic IPA map would split wrongly.
_MFA = {
    "aj": "AY", "aw": "AW", "ej": "EY", "ow": "OW", "ɔj": "OY", "əw": "OW", "ɛː": "EH",
    "tʃ": "CH", "dʒ": "JH", "ɾ": "T", "ɾʲ": "T", "ʉ": "UW", "ʉː": "UW", "ɝ": "ER", "ɚ": "ER",
    "c": "K", "cʰ": "K", "ɟ": "G", "ɲ": "N", "ʎ": "L", "ɐ": "AH", "ɒ": "AA", "ɒː": "AA", "ɫ": "L",
    "ɫ̩": "L", "m̩": "M", "n̩": "N", "ç": "HH", "ʔ": "T",
}


@dataclass(frozen=True)
class RefPhone:
    """A reference unit: one or more phones; inner boundaries of a compound are unknown."""

    start: float
    end: float
    labels: tuple[str, ...]


def _split_arpabet(label: str) -> tuple[str, ...] | None:
    """Split a label such as ``"PT"`` into ARPAbet phones, or None."""
    lab = re.sub(r"\d", "", label.upper())
    if lab in ARPABET:
        return (lab,)
    out: list[str] = []
    i = 0
    while i < len(lab):
        for size in (2, 1):
            if lab[i:i + size] in ARPABET:
                out.append(lab[i:i + size])
                i += size
                break
        else:
            return None
    return tuple(out)


def map_label(label: str) -> tuple[str, ...]:
    """Map a reference label (ARPAbet with stress, MFA/IPA, HTS) to ARPAbet phones."""
    lab = label.strip()
    if lab.lower() in _SILENT:
        return ()
    if re.fullmatch(r"[A-Za-z]+\d?", lab):
        split = _split_arpabet(lab)
        if split:
            return split
    if lab in _MFA:
        return (_MFA[lab],)
    base = lab.replace("ʲ", "").replace("ʰ", "").replace("ʷ", "")
    if base in _MFA:
        return (_MFA[base],)
    return ipa_to_arpabet(base)


def _units(entries) -> list[RefPhone]:
    units = []
    for start, end, label in entries:
        labels = map_label(label)
        if labels:
            units.append(RefPhone(float(start), float(end), labels))
    return units


def read_tier(path: Path, names: tuple[str, ...]) -> list[tuple[float, float, str]]:
    """Entries of the first tier of a TextGrid whose name is in ``names``."""
    from praatio import textgrid

    tg = textgrid.openTextgrid(str(path), includeEmptyIntervals=False)
    for n in tg.tierNames:
        if n.lower() in names:
            return [(e.start, e.end, e.label) for e in tg.getTier(n).entries]
    raise KeyError(f"{path} has no tier named {names}")


def read_hts_lab(path: Path) -> list[tuple[float, float, str]]:
    """Phones of an HTS full-context label file (times in units of 100 ns)."""
    out = []
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if len(parts) < 3:
            continue
        m = re.search(r"-([^+]+)\+", parts[2])
        out.append((int(parts[0]) * 1e-7, int(parts[1]) * 1e-7, m.group(1) if m else parts[2]))
    return out


def read_grid_align(path: Path) -> list[tuple[float, float, str]]:
    """Word timings of a GRID ``.align`` file (units of 1/25000 s)."""
    out = []
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] not in ("sil", "sp"):
            out.append((int(parts[0]) / 25000.0, int(parts[1]) / 25000.0, parts[2]))
    return out


def read_audio(path: Path) -> tuple[np.ndarray, int]:
    """Mono float32 samples and the native rate of any audio or video file."""
    from vdub_studio.media import read_audio as media_read_audio

    return media_read_audio(path, rate=None, mono=True)


def _match(ref: list[str], hyp: list[str]) -> list[tuple[int, int]]:
    """Index pairs of an edit-distance alignment of two label sequences (matches and substitutions)."""
    n, m = len(ref), len(hyp)
    cost = np.zeros((n + 1, m + 1))
    cost[:, 0] = np.arange(n + 1)
    cost[0, :] = np.arange(m + 1)
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            sub = cost[i - 1, j - 1] + (0.0 if ref[i - 1] == hyp[j - 1] else 1.0)
            cost[i, j] = min(sub, cost[i - 1, j] + 1.0, cost[i, j - 1] + 1.0)
    pairs = []
    i, j = n, m
    while i > 0 and j > 0:
        if cost[i, j] == cost[i - 1, j - 1] + (0.0 if ref[i - 1] == hyp[j - 1] else 1.0):
            pairs.append((i - 1, j - 1))
            i, j = i - 1, j - 1
        elif cost[i, j] == cost[i - 1, j] + 1.0:
            i -= 1
        else:
            j -= 1
    return pairs[::-1]


def boundary_errors(ref_units: list[RefPhone], hyp: list[tuple[float, float, str]]) -> list[tuple[str, float]]:
    """``(reference phone, |error| in seconds)`` for every known boundary of matched phones."""
    flat: list[tuple[str, float | None, float | None]] = []
    for u in ref_units:
        for k, lab in enumerate(u.labels):
            flat.append((lab, u.start if k == 0 else None, u.end if k == len(u.labels) - 1 else None))
    pairs = _match([f[0] for f in flat], [h[2] for h in hyp])
    errors = []
    for i, j in pairs:
        lab, rs, re_ = flat[i]
        hs, he, hlab = hyp[j]
        if lab in BILABIALS and hlab not in BILABIALS:
            continue
        if rs is not None:
            errors.append((lab, abs(hs - rs)))
        if re_ is not None:
            errors.append((lab, abs(he - re_)))
    return errors


def _stats(values: list[float]) -> dict:
    if not values:
        return {"median_ms": None, "p95_ms": None, "n": 0}
    a = np.asarray(values) * 1000.0
    return {"median_ms": round(float(np.median(a)), 1), "p95_ms": round(float(np.percentile(a, 95)), 1),
            "n": int(a.size)}


def cases(testdata: Path) -> list[dict]:
    """The reference cases: audio, script, reference phones and words."""
    sp = Path(testdata) / "speech"
    out = []
    bobby_words = read_tier(sp / "praatio_bobby_words.TextGrid", ("word", "words"))
    out.append(dict(name="praatio_bobby", audio=sp / "praatio_bobby.wav",
                    script=" ".join(w[2] for w in bobby_words),
                    phones=read_tier(sp / "praatio_bobby_phones.TextGrid", ("phone", "phones")),
                    words=bobby_words))
    out.append(dict(name="praatio_mary", audio=sp / "praatio_mary.wav",
                    script=" ".join(w[2] for w in read_tier(sp / "praatio_mary.TextGrid", ("word",))),
                    phones=read_tier(sp / "praatio_mary.TextGrid", ("phone",)),
                    words=read_tier(sp / "praatio_mary.TextGrid", ("word",))))
    for name, audio in (("mfa_michael", "mfa_michael.flac"), ("mfa_acoustic_corpus", "mfa_acoustic_corpus.wav")):
        out.append(dict(name=name, audio=sp / audio, script=(sp / f"{name}.txt").read_text(),
                        phones=read_tier(sp / f"{name}.TextGrid", ("phones", "phone")),
                        words=read_tier(sp / f"{name}.TextGrid", ("words", "word"))))
    out.append(dict(name="arctic_a0009", audio=sp / "arctic_a0009.wav",
                    script="He turned sharply and faced Gregson across the table.",
                    phones=read_hts_lab(sp / "arctic_a0009_phone.lab"), words=None))
    vid = Path(testdata) / "video"
    grid_words = read_grid_align(vid / "grid_id2_vcd_swwp2s.align")
    out.append(dict(name="grid_swwp2s", audio=vid / "grid_id2_vcd_swwp2s.mpg",
                    script=" ".join(w[2] for w in grid_words), phones=None, words=grid_words))
    return out


def _evaluate(al_phones, al_words, case) -> dict:
    hyp = [(p.start, p.end, p.label) for p in al_phones]
    res: dict = {}
    if case["phones"] is not None:
        errs = boundary_errors(_units(case["phones"]), hyp)
        res["bilabial"] = [e for lab, e in errs if lab in BILABIALS]
        res["labiodental"] = [e for lab, e in errs if lab in LABIODENTALS]
        res["phone"] = [e for _, e in errs]
    if case["words"] is not None and al_words:
        ref_w = [RefPhone(s, e, (w.lower(),)) for s, e, w in case["words"] if w.strip()]
        res["word"] = [e for _, e in boundary_errors(ref_w, [(w.start, w.end, w.label) for w in al_words])]
    return res


def _detection(ref_units: list[RefPhone], hyp, tolerance: float = 0.05) -> tuple[int, int, int]:
    """(reference bilabials found, reference bilabials, hypothesised bilabials that match one)."""
    ref = [(u.start, u.end) for u in ref_units if BILABIALS & set(u.labels)]
    got = [(p.start, p.end) for p in hyp if p.label in BILABIALS]

    def near(a, b):
        return a[0] - tolerance < b[1] and b[0] - tolerance < a[1]

    found = sum(1 for r in ref if any(near(r, g) for g in got))
    correct = sum(1 for g in got if any(near(g, r) for r in ref))
    return found, len(ref), correct


#: GRID clips with their scripts, for the check of the visual source against the alignment.
VISUAL_CLIPS = {
    "grid_bbaf2n.mpg": "bin blue at f two now",
    "grid_pwij3p.mpg": "place white in j three please",
    "grid_id2_vcd_swwp2s.mpg": "set white with p two soon",
}


def visual_agreement(testdata: Path, progress: Progress | None = None) -> dict:
    """How well closed-lip runs on the tracked speaker agree with the aligned bilabials.

    For each GRID clip: the aligned /p b m/ closures, the fraction of them that a
    visual event overlaps (within 40 ms), the visual events that match no aligned
    bilabial, and the median distance between the release (end) times of matched
    pairs. Needs the face tracker model; returns ``{"skipped": reason}`` without it.
    """
    from vdub_studio.capture import track_clip
    from vdub_studio.core.errors import VdubError
    from vdub_studio.core.events import EventKind
    from vdub_studio.speech import lip_events, lip_events_from_track

    progress = progress or null_progress()
    n_audio = n_confirmed = n_visual = n_unmatched = 0
    release = []
    per_clip = {}
    for k, (clip, script) in enumerate(VISUAL_CLIPS.items()):
        progress.update(k, len(VISUAL_CLIPS), f"tracking {clip}")
        path = Path(testdata) / "video" / clip
        if not path.is_file():
            continue
        try:
            track = track_clip(path)
        except VdubError as exc:
            return {"skipped": str(exc)}
        samples, rate = read_audio(path)
        al = align_speech(samples, rate, script=script)
        audio = [e for e in lip_events(al, samples=samples, rate=rate) if e.kind is EventKind.BILABIAL]
        visual = lip_events_from_track(track, samples=samples, rate=rate)
        confirmed = 0
        for e in audio:
            near = [v for v in visual if v.start - 0.04 < e.end and e.start - 0.04 < v.end]
            if near:
                confirmed += 1
                release.append(min(abs(v.end - e.end) for v in near))
        unmatched = sum(1 for v in visual
                        if not any(v.start - 0.04 < e.end and e.start - 0.04 < v.end for e in audio))
        per_clip[clip] = {"aligned": len(audio), "confirmed": confirmed, "visual": len(visual),
                          "visual_unmatched": unmatched}
        n_audio += len(audio)
        n_confirmed += confirmed
        n_visual += len(visual)
        n_unmatched += unmatched
    return {
        "visual_confirm_rate": round(n_confirmed / n_audio, 3) if n_audio else None,
        "visual_unmatched": n_unmatched,
        "visual_events": n_visual,
        "visual_release_median_ms": round(float(np.median(release)) * 1000, 1) if release else None,
        "clips": per_clip,
    }


def run(*, testdata: Path, progress: Progress | None = None) -> dict:
    """Measure boundary errors on all reference files; returns JSON-ready figures."""
    progress = progress or null_progress()
    pooled = {k: {"bilabial": [], "labiodental": [], "phone": [], "word": []} for k in ("raw", "refined")}
    per_file = {}
    all_cases = cases(testdata)
    seconds = 0.0
    audio_seconds = 0.0
    det = {"alignment": [0, 0, 0, 0], "recognition": [0, 0, 0, 0]}
    align_progress = progress.sub(0.0, 0.7)
    for k, case in enumerate(all_cases):
        align_progress.update(k, len(all_cases), f"aligning {case['name']}")
        samples, rate = read_audio(case["audio"])
        t0 = time.perf_counter()
        raw: SpeechAlignment = align_speech(samples, rate, script=case["script"], refine=False)
        seconds += time.perf_counter() - t0
        audio_seconds += samples.size / rate
        from vdub_studio.speech.align import to_model_rate

        refined = refine_phones(raw.phones, to_model_rate(samples, rate), 16000)
        entry = {}
        for tag, phones in (("raw", raw.phones), ("refined", refined)):
            res = _evaluate(phones, raw.words, case)
            for key, vals in res.items():
                pooled[tag][key].extend(vals)
                st = _stats(vals)
                prefix = "" if tag == "refined" else "raw_"
                entry[f"{prefix}{key}_median_ms"] = st["median_ms"]
                if key in ("bilabial", "phone", "word"):
                    entry[f"{prefix}{key}_n"] = st["n"]
        entry["unknown_words"] = dict(raw.unknown_words)
        if case["phones"] is not None:
            units = _units(case["phones"])
            recognised = align_speech(samples, rate, script=None)
            for tag, phones in (("alignment", refined), ("recognition", recognised.phones)):
                f, n, c = _detection(units, phones)
                det[tag][0] += f
                det[tag][1] += n
                det[tag][2] += c
                det[tag][3] += sum(1 for p in phones if p.label in BILABIALS)
        per_file[case["name"]] = entry
    out: dict = {}
    for tag in ("refined", "raw"):
        prefix = "" if tag == "refined" else "raw_"
        for key in ("bilabial", "labiodental", "phone", "word"):
            st = _stats(pooled[tag][key])
            out[f"{prefix}{key}_median_ms"] = st["median_ms"]
            out[f"{prefix}{key}_p95_ms"] = st["p95_ms"]
            out[f"{prefix}{key}_count"] = st["n"]
    for tag, (found, n_ref, correct, n_hyp) in det.items():
        out[f"{tag}_bilabial_recall"] = round(found / n_ref, 3) if n_ref else None
        out[f"{tag}_bilabial_precision"] = round(correct / n_hyp, 3) if n_hyp else None
    file_medians = [e["bilabial_median_ms"] for e in per_file.values() if e.get("bilabial_median_ms") is not None]
    out["bilabial_median_of_file_medians_ms"] = round(float(np.median(file_medians)), 1) if file_medians else None
    grid = per_file.get("grid_swwp2s", {})
    out["grid_word_median_ms"] = grid.get("word_median_ms")
    out["files"] = per_file
    out["visual"] = visual_agreement(testdata, progress.sub(0.7, 1.0))
    progress.update(1, 1, "done")
    out["align_realtime_factor"] = round(seconds / audio_seconds, 4) if audio_seconds else None
    out["aim_bilabial_median_ms"] = 30.0
    return out


if __name__ == "__main__":  # pragma: no cover
    import json

    from vdub_studio.bench import testdata_dir

    print(json.dumps(run(testdata=testdata_dir()), indent=2, ensure_ascii=False))
