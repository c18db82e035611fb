"""Forced alignment and phone recognition of the dubbed audio with pocketsphinx 5.

:func:`align_speech` is the stage. With a script it force-aligns the normalised
words (two passes: word level with ``set_align_text``, then phone level with
``set_alignment``) and returns word and phone segments at 10 ms resolution,
optionally refined acoustically (:mod:`vdub_studio.speech.refine`). Without a
script it runs phone recognition with the shipped phone language model
(``allphone``); that result is flagged ``reliable=False``.

A script is also checked against the speech: the acoustic score of its aligned
words is compared, frame by frame, with the score of the phones recognised
freely in the same audio (:attr:`SpeechAlignment.fit`). A script that does not
match scores far below free recognition and is refused (or, with
``fallback=True``, replaced by recognition with a warning saying why).

Times are seconds on the audio's own clock (sample 0 is time 0).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from vdub_studio.core.errors import SpeechError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.speech import g2p
from vdub_studio.speech.refine import refine_phones
from vdub_studio.speech.segment import Segment
from vdub_studio.speech.text import normalize_script

#: Sample rate of the pocketsphinx acoustic model.
MODEL_RATE = 16000
#: Frame step of the decoder in seconds.
FRAME = 0.01
#: Shortest audio the analysis accepts, in seconds.
MIN_DURATION = 0.2
#: Peak amplitude (of full scale) below which a track counts as silent.
SILENCE_PEAK = 1e-3
#: Smallest spread of frame levels (dB) that speech shows; steady noise stays below it.
MIN_LEVEL_RANGE_DB = 4.0
#: Lowest :attr:`SpeechAlignment.fit` of a script that matches its speech. Measured by
#: ``vdub-studio bench script-fit`` (docs/benchmarks.md): the reference recordings'
#: own scripts fit at -17 and above (clean, 8 kHz, white noise at 10 dB SNR), the
#: scripts of the other recordings at -18 and below when they align at all. The bound
#: sits below both so that a matching script is never refused.
MIN_SCRIPT_FIT = -20.0

_SILENCE_LABELS = frozenset({"SIL", "<sil>", "<s>", "</s>", "+NSN+", "+SPN+", "[NOISE]"})


@dataclass(frozen=True)
class SpeechAlignment:
    """Words and phones of one audio track.

    Parameters
    ----------
    words : tuple of Segment
        Words (lower case, variant markers such as ``(2)`` removed); silences omitted.
        Empty for phone recognition.
    phones : tuple of Segment
        ARPAbet phones without stress marks (``"B"``, ``"AA"``); silences omitted.
    source : {"alignment", "recognition"}
        Forced alignment of a script, or phone recognition without one.
    reliable : bool
        False for recognition: its phones are often wrong.
    unknown_words : tuple of (str, str)
        Script words missing from the dictionary and the pronunciation used for each
        (space-separated ARPAbet from the grapheme-to-phoneme fallback).
    duration : float
        Length of the audio in seconds.
    refined : bool
        Whether bilabial and labiodental boundaries were refined acoustically.
    fit : float or None
        How well the script fits the speech: the mean score per 10 ms frame of its
        aligned words minus that of freely recognised phones over the same frames
        (pocketsphinx's log scale). Near 0 for a matching script; a script is
        refused below :data:`MIN_SCRIPT_FIT`. None without a script.
    warnings : tuple of str
        Sentences for the user: why a script given was not used (``fallback=True``).
    """

    words: tuple[Segment, ...]
    phones: tuple[Segment, ...]
    source: str
    reliable: bool
    unknown_words: tuple[tuple[str, str], ...] = ()
    duration: float = 0.0
    refined: bool = False
    phone_word: tuple[int, ...] = field(default=(), repr=False)
    fit: float | None = None
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.source not in ("alignment", "recognition"):
            raise ValueError(f"unknown alignment source {self.source!r}")
        object.__setattr__(self, "words", tuple(self.words))
        object.__setattr__(self, "phones", tuple(self.phones))
        object.__setattr__(self, "unknown_words", tuple(tuple(p) for p in self.unknown_words))
        object.__setattr__(self, "warnings", tuple(str(w) for w in self.warnings))

    @property
    def pronunciations(self) -> dict[str, str]:
        """The fallback pronunciations, word -> ARPAbet."""
        return dict(self.unknown_words)


def _check_samples(samples, rate) -> tuple[np.ndarray, int]:
    try:
        rate_i = int(rate)
    except (TypeError, ValueError):
        raise SpeechError(f"the sample rate {rate!r} is not a number") from None
    if rate_i <= 0 or rate_i != rate:
        raise SpeechError(f"the sample rate must be a positive integer, got {rate!r}")
    x = np.asarray(samples)
    if x.ndim == 2 and 1 in x.shape:
        x = x.reshape(-1)
    if x.ndim != 1:
        raise SpeechError(f"the speech analysis needs mono audio, got an array of shape {x.shape}")
    if x.size == 0:
        raise SpeechError("the audio track is empty: there is no speech to analyse")
    if not np.issubdtype(x.dtype, np.floating):
        raise SpeechError(f"audio samples must be floating point in [-1, 1], got {x.dtype}")
    x = x.astype(np.float32, copy=True)
    if not np.all(np.isfinite(x)):
        raise SpeechError("the audio track contains NaN or infinite samples")
    duration = x.size / rate_i
    if duration < MIN_DURATION:
        raise SpeechError(
            f"the audio track is {duration * 1000:.0f} ms long, too short for speech analysis "
            f"(at least {MIN_DURATION * 1000:.0f} ms)"
        )
    if float(np.max(np.abs(x))) < SILENCE_PEAK:
        raise SpeechError("the audio track is silent: no speech was found to analyse")
    if _level_range_db(x, rate_i) < MIN_LEVEL_RANGE_DB:
        raise SpeechError(
            "the audio track holds no speech: its level is steady, as of noise or hum, with no syllables"
        )
    return x, rate_i


def _level_range_db(x: np.ndarray, rate: int) -> float:
    """Spread (95th minus 10th percentile, dB) of the 20 ms frame levels."""
    n = max(1, int(0.02 * rate))
    frames = x[: (x.size // n) * n].reshape(-1, n) if x.size >= n else x.reshape(1, -1)
    level = 10.0 * np.log10(np.mean(frames.astype(np.float64) ** 2, axis=1) + 1e-12)
    return float(np.percentile(level, 95) - np.percentile(level, 10))


def to_model_rate(samples: np.ndarray, rate: int) -> np.ndarray:
    """Resample float audio to 16 kHz with a polyphase filter."""
    if rate == MODEL_RATE:
        return np.asarray(samples, dtype=np.float32)
    from math import gcd

    from scipy.signal import resample_poly

    g = gcd(MODEL_RATE, rate)
    return resample_poly(samples, MODEL_RATE // g, rate // g).astype(np.float32)


#: Level of the dither added before decoding (of full scale): digital silence (exact
#: zeros, as from a synthesiser or a gated studio track) otherwise breaks the decoder's
#: noise and mean normalisation, and alignment fails.
DITHER = 3e-4


def _pcm16(x: np.ndarray) -> bytes:
    peak = float(np.max(np.abs(x)))
    gain = 0.9 / peak if (peak > 1.0 or peak < 0.1) else 1.0
    y = x * gain + np.random.default_rng(12345).normal(0.0, DITHER, x.size).astype(np.float32)
    return (np.clip(y, -1.0, 1.0) * 32767.0).astype("<i2").tobytes()


def _decoder(**kwargs):
    from pocketsphinx import Decoder

    try:
        return Decoder(loglevel="FATAL", **kwargs)
    except Exception as exc:  # pocketsphinx raises RuntimeError/ValueError on model problems
        raise SpeechError(f"the pocketsphinx speech model could not be loaded: {exc}") from exc


def _word_name(name: str) -> str:
    return re.sub(r"\(\d+\)$", "", name)


def resolve_pronunciations(decoder, words: list[str]) -> list[tuple[str, str]]:
    """Add grapheme-to-phoneme pronunciations for words missing from the dictionary.

    Returns the ``(word, phones)`` pairs added. Raises :class:`SpeechError` naming
    the words when they are unknown and no fallback is available.
    """
    missing = [w for w in dict.fromkeys(words) if decoder.lookup_word(w) is None]
    if not missing:
        return []
    if not g2p.espeak_available():
        raise SpeechError(
            "these words are not in the pronunciation dictionary and espeak-ng is not installed "
            f"to guess them: {', '.join(missing)}"
        )
    added: list[tuple[str, str]] = []
    failed: list[str] = []
    for w in missing:
        try:
            added.append((w, " ".join(g2p.espeak_pronunciation(w))))
        except SpeechError:
            failed.append(w)
    if failed:
        raise SpeechError(f"no pronunciation could be found for these words: {', '.join(failed)}")
    for k, (w, phones) in enumerate(added):
        try:
            decoder.add_word(w, phones, update=k == len(added) - 1)
        except RuntimeError as exc:
            raise SpeechError(f"the pronunciation {phones!r} of the word {w!r} was refused: {exc}") from exc
    return added


def _run(decoder, pcm: bytes) -> None:
    decoder.start_utt()
    decoder.process_raw(pcm, full_utt=True)
    decoder.end_utt()


#: Decoder settings of the forced alignment. ``bestpath`` must be off: with it the
#: first pass takes its word segmentation from a lattice, which starts with a
#: one-frame ``<s>`` word (shorter than an HMM can be, so pocketsphinx drops that
#: phone's time constraint); the phone pass, which must keep each phone inside its
#: word, then fails now and then ("Failed to stop utterance processing", seen on
#: 8 kHz dubs and GRID clips). pocketsphinx's own ``align`` command turns it off
#: for this reason. No language model is needed: the script is the grammar.
ALIGN_CONFIG = {"bestpath": False, "lm": None}


def _force_align(x16: np.ndarray, words: list[str], progress: Progress):
    decoder = _decoder(**ALIGN_CONFIG)
    added = resolve_pronunciations(decoder, words)
    progress.update(0.1, message="aligning words")
    pcm = _pcm16(x16)
    try:
        decoder.set_align_text(" ".join(words))
        _run(decoder, pcm)
        if decoder.hyp() is None:
            raise RuntimeError("no path through its words reached the end of the audio")
        progress.update(0.5, message="aligning phones")
        decoder.set_alignment()
        _run(decoder, pcm)
        alignment = decoder.get_alignment()
    except RuntimeError as exc:
        raise ScriptUnusable(f"could not be aligned to the audio (pocketsphinx: {exc})", _CHECK) from exc
    if alignment is None:
        raise ScriptUnusable("could not be aligned to the audio", _CHECK)
    word_segs: list[Segment] = []
    phone_segs: list[Segment] = []
    phone_word: list[int] = []
    scores: list[tuple[int, int, int, bool]] = []
    for w in alignment:
        name = _word_name(w.name)
        speech = not (name in _SILENCE_LABELS or name.startswith("+"))
        scores.append((w.start, w.duration, w.score, speech))
        if not speech:
            continue
        word_segs.append(Segment(w.start * FRAME, (w.start + w.duration) * FRAME, name))
        for p in w:
            if p.name in _SILENCE_LABELS:
                continue
            phone_segs.append(Segment(p.start * FRAME, (p.start + p.duration) * FRAME, p.name))
            phone_word.append(len(word_segs) - 1)
    if not word_segs:
        raise ScriptUnusable("was aligned to silence only", _CHECK)
    return tuple(word_segs), tuple(phone_segs), tuple(phone_word), tuple(added), scores


def _recognise_phones(x16: np.ndarray, progress: Progress):
    """Recognised phones and the acoustic score of each frame on their path."""
    from pocketsphinx import get_model_path

    decoder = _decoder(
        allphone=get_model_path("en-us/en-us-phone.lm.bin"), lm=None, beam=1e-20, pbeam=1e-20, lw=2.0
    )
    progress.update(0.2, message="recognising phones")
    _run(decoder, _pcm16(x16))
    phones = []
    frame_score = np.zeros(max(decoder.n_frames(), 1), dtype=np.float64)
    speech = np.zeros(frame_score.size, dtype=bool)
    log = decoder.logmath.log
    for s in decoder.seg():
        n = s.end_frame - s.start_frame + 1
        if n > 0 and s.ascore > 0.0:
            frame_score[s.start_frame:s.end_frame + 1] = log(s.ascore) / n
        if s.word in _SILENCE_LABELS or s.word.startswith("+"):
            continue
        speech[s.start_frame:s.end_frame + 1] = True
        phones.append(Segment(s.start_frame * FRAME, (s.end_frame + 1) * FRAME, s.word))
    return tuple(phones), (frame_score, speech)


def _script_fit(word_scores: list[tuple[int, int, int, bool]], free) -> float:
    """How far below the free phone path the script's path scores, per frame of speech.

    The difference is summed over the whole utterance, silences included (a script
    that does not match may leave speech under its silences), and divided by the
    frames that either decoder calls speech.
    """
    free_score, free_speech = free
    forced_speech = np.zeros(free_speech.size, dtype=bool)
    diff = 0.0
    for start, n, score, speech in word_scores:
        diff += score - float(free_score[start:start + n].sum())
        if speech:
            forced_speech[start:start + n] = True
    return diff / max(int(np.count_nonzero(forced_speech | free_speech)), 1)


def _words_follow_phones(words, phones, phone_word):
    """Move word edges with the first and last phone of each word (after refinement)."""
    if not words or len(phone_word) != len(phones):
        return words
    starts = {}
    ends = {}
    for p, w in zip(phones, phone_word):
        starts.setdefault(w, p.start)
        ends[w] = p.end
    return tuple(
        Segment(starts.get(k, w.start), ends.get(k, w.end), w.label) for k, w in enumerate(words)
    )


class ScriptUnusable(SpeechError):
    """A script that cannot be used for this audio; ``reason`` completes "the script ...".

    Examples
    --------
    >>> str(ScriptUnusable("has no words to align", "give the spoken text"))
    'the script has no words to align; give the spoken text'
    """

    def __init__(self, reason: str, advice: str) -> None:
        super().__init__(f"the script {reason}; {advice}")
        self.reason = reason


_CHECK = "check that it is the script of this recording"


def script_not_used(exc: SpeechError) -> str:
    """The warning sentence for a script that was given but not used: why, and what is used instead.

    Examples
    --------
    >>> print(script_not_used(ScriptUnusable("has no words to align", "give the spoken text")))
    the script was not used: it has no words to align; the lip events come from phones recognised in the audio (less reliable) and from the dubber's lips
    """
    why = f"it {exc.reason}" if isinstance(exc, ScriptUnusable) else str(exc)
    return (f"the script was not used: {why}; the lip events come from phones recognised in the audio "
            "(less reliable) and from the dubber's lips")


def _align_script(x16: np.ndarray, script: str, free_score, progress: Progress):
    """Force-align ``script``; raise :class:`SpeechError` when it cannot be used."""
    words = normalize_script(script)
    if not words:
        raise ScriptUnusable("has no words to align", "give the spoken text or no script at all")
    w_segs, p_segs, p_word, added, scores = _force_align(x16, words, progress)
    fit = _script_fit(scores, free_score())
    if not fit >= MIN_SCRIPT_FIT:
        raise ScriptUnusable(
            f"does not match the speech (its words fit the audio at {fit:.0f} per frame against freely "
            f"recognised phones, a matching script above {MIN_SCRIPT_FIT:.0f})", _CHECK)
    return w_segs, p_segs, p_word, added, fit


def script_fit(samples: np.ndarray, rate: int, script: str) -> float:
    """How well ``script`` fits the speech (:attr:`SpeechAlignment.fit`), whether or not it would be refused.

    Raises
    ------
    SpeechError
        If the audio is unusable, or the script has no words or cannot be aligned at all.
    """
    x, rate = _check_samples(samples, rate)
    x16 = to_model_rate(x, rate)
    words = normalize_script(script)
    if not words:
        raise ScriptUnusable("has no words to align", "give the spoken text or no script at all")
    scores = _force_align(x16, words, null_progress())[4]
    return _script_fit(scores, _recognise_phones(x16, null_progress())[1])


def align_speech(
    samples: np.ndarray,
    rate: int,
    *,
    script: str | None = None,
    refine: bool = True,
    fallback: bool = False,
    progress: Progress | None = None,
) -> SpeechAlignment:
    """Find the words and phones of a speech track.

    Parameters
    ----------
    samples : ndarray, shape (n,), float
        Mono audio in [-1, 1]. Not modified.
    rate : int
        Sample rate in Hz; resampled to 16 kHz internally when different.
    script : str, optional
        What is said. With a script the words are force-aligned (precise); without one,
        phones are recognised (``reliable=False``). Case, punctuation and digits are
        normalised ("2" is read "two"). A script that does not fit the speech
        (:attr:`SpeechAlignment.fit` below :data:`MIN_SCRIPT_FIT`) is refused.
    refine : bool
        Refine the boundaries of bilabial and labiodental phones acoustically
        (closure silence and burst of stops, nasal murmur of /m/).
    fallback : bool
        When the script cannot be used (no words, a word without pronunciation,
        alignment failed, or it does not match the speech), recognise the phones
        instead and say why in :attr:`SpeechAlignment.warnings`, rather than raise.
    progress : Progress, optional

    Returns
    -------
    SpeechAlignment

    Raises
    ------
    SpeechError
        If the audio is empty, silent, steady noise or too short; without
        ``fallback``, if the script is empty, a word has no pronunciation (the
        message names it), or the script cannot be aligned or does not match.

    Examples
    --------
    >>> import numpy as np
    >>> align_speech(np.zeros(16000, np.float32), 16000, script="hello")
    Traceback (most recent call last):
    ...
    vdub_studio.core.errors.SpeechError: the audio track is silent: no speech was found to analyse
    """
    progress = progress or null_progress()
    x, rate = _check_samples(samples, rate)
    progress.update(0.0, message="preparing audio")
    x16 = to_model_rate(x, rate)
    duration = x.size / rate
    recognised: list = []

    def recognise():
        if not recognised:
            recognised.extend(_recognise_phones(x16, progress.sub(0.6, 0.85) if script is not None
                                                else progress.sub(0.0, 0.85)))
        return recognised

    aligned, warnings = None, ()
    if script is not None:
        try:
            aligned = _align_script(x16, script, lambda: recognise()[1], progress.sub(0.0, 0.6))
        except SpeechError as exc:
            if not fallback:
                raise
            warnings = (script_not_used(exc),)
    if aligned is not None:
        w_segs, p_segs, p_word, added, fit = aligned
        source, reliable = "alignment", True
    else:
        w_segs, p_word, added, fit = (), (), (), None
        p_segs = recognise()[0]
        source, reliable = "recognition", False
        if not p_segs:
            raise SpeechError("no speech sounds were recognised in the audio track")
    refined = False
    if refine and p_segs:
        progress.update(0.9, message="refining boundaries")
        p_segs = refine_phones(p_segs, x16, MODEL_RATE)
        w_segs = _words_follow_phones(w_segs, p_segs, p_word)
        refined = True
    progress.update(1.0, message="speech analysed")
    return SpeechAlignment(
        words=w_segs, phones=p_segs, source=source, reliable=reliable, unknown_words=added,
        duration=duration, refined=refined, phone_word=p_word, fit=fit, warnings=warnings,
    )
