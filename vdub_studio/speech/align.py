"""Forced alignment and phone recognition of the dubbed audio with pocketsphinx 5.

:func:`align_speech` is the stage. With a script it force-aligns the normalised
words (two passes: word level with ``set_align_text``, then phone level with
``set_alignment``) and returns word and phone segments at 10 ms resolution,
optionally refined acoustically (:mod:`vdub_studio.speech.refine`). Without a
script it runs phone recognition with the shipped phone language model
(``allphone``); that result is flagged ``reliable=False``.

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
    """

    words: tuple[Segment, ...]
    phones: tuple[Segment, ...]
    source: str
    reliable: bool
    unknown_words: tuple[tuple[str, str], ...] = ()
    duration: float = 0.0
    refined: bool = False
    phone_word: tuple[int, ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        if self.source not in ("alignment", "recognition"):
            raise ValueError(f"unknown alignment source {self.source!r}")
        object.__setattr__(self, "words", tuple(self.words))
        object.__setattr__(self, "phones", tuple(self.phones))
        object.__setattr__(self, "unknown_words", tuple(tuple(p) for p in self.unknown_words))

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


def _force_align(x16: np.ndarray, words: list[str], progress: Progress):
    decoder = _decoder()
    added = resolve_pronunciations(decoder, words)
    progress.update(0.1, message="aligning words")
    pcm = _pcm16(x16)
    try:
        decoder.set_align_text(" ".join(words))
        _run(decoder, pcm)
        if decoder.hyp() is None:
            raise RuntimeError("no word alignment")
        progress.update(0.5, message="aligning phones")
        decoder.set_alignment()
        _run(decoder, pcm)
        alignment = decoder.get_alignment()
    except RuntimeError as exc:
        raise SpeechError(
            f"the script could not be aligned to the audio ({exc}); check that the script matches the speech"
        ) from exc
    if alignment is None:
        raise SpeechError("the script could not be aligned to the audio; check that it matches the speech")
    word_segs: list[Segment] = []
    phone_segs: list[Segment] = []
    phone_word: list[int] = []
    for w in alignment:
        name = _word_name(w.name)
        if name in _SILENCE_LABELS or name.startswith("+"):
            continue
        word_segs.append(Segment(w.start * FRAME, (w.start + w.duration) * FRAME, name))
        for p in w:
            if p.name in _SILENCE_LABELS:
                continue
            phone_segs.append(Segment(p.start * FRAME, (p.start + p.duration) * FRAME, p.name))
            phone_word.append(len(word_segs) - 1)
    if not word_segs:
        raise SpeechError("the alignment found no words in the audio; check that the script matches the speech")
    return tuple(word_segs), tuple(phone_segs), tuple(phone_word), tuple(added)


def _recognise_phones(x16: np.ndarray, progress: Progress):
    from pocketsphinx import get_model_path

    decoder = _decoder(
        allphone=get_model_path("en-us/en-us-phone.lm.bin"), lm=None, beam=1e-20, pbeam=1e-20, lw=2.0
    )
    progress.update(0.2, message="recognising phones")
    _run(decoder, _pcm16(x16))
    phones = []
    for s in decoder.seg():
        if s.word in _SILENCE_LABELS or s.word.startswith("+"):
            continue
        phones.append(Segment(s.start_frame * FRAME, (s.end_frame + 1) * FRAME, s.word))
    return tuple(phones)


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


def align_speech(
    samples: np.ndarray,
    rate: int,
    *,
    script: str | None = None,
    refine: bool = True,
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
        normalised ("2" is read "two").
    refine : bool
        Refine the boundaries of bilabial and labiodental phones acoustically
        (closure silence and burst of stops, nasal murmur of /m/).
    progress : Progress, optional

    Returns
    -------
    SpeechAlignment

    Raises
    ------
    SpeechError
        If the audio is empty, silent, steady noise or too short, if the script is empty,
        or if a word has no pronunciation (the message names it).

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
    words: list[str] | None = None
    if script is not None:
        words = normalize_script(script)
        if not words:
            raise SpeechError("the script has no words to align; give the spoken text or no script at all")
    progress.update(0.0, message="preparing audio")
    x16 = to_model_rate(x, rate)
    duration = x.size / rate
    if words is not None:
        w_segs, p_segs, p_word, added = _force_align(x16, words, progress.sub(0.0, 0.85))
        source, reliable = "alignment", True
    else:
        w_segs, p_word, added = (), (), ()
        p_segs = _recognise_phones(x16, progress.sub(0.0, 0.85))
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
        duration=duration, refined=refined, phone_word=p_word,
    )
