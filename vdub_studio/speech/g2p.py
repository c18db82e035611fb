"""Grapheme-to-phoneme fallback: pronunciations for words missing from the dictionary.

The fallback asks the ``espeak-ng`` command for the IPA of a word (US English
voice, phones separated by ``_``) and maps it onto the 39 ARPAbet phones of the
pocketsphinx acoustic model. espeak-ng is optional: :func:`espeak_available`
says whether it can be used.
"""

from __future__ import annotations

import functools
import shutil
import subprocess
import unicodedata

from vdub_studio.core.errors import SpeechError

#: The phone set of the pocketsphinx US-English acoustic model (without SIL).
ARPABET: frozenset[str] = frozenset(
    "AA AE AH AO AW AY B CH D DH EH ER EY F G HH IH IY JH K L M N NG OW OY P R S SH T TH "
    "UH UW V W Y Z ZH".split()
)

#: IPA symbols (as espeak-ng writes them for en-us) to ARPAbet. Longest match wins.
IPA_TO_ARPABET: dict[str, tuple[str, ...]] = {
    # diphthongs and r-coloured vowels first (longest match)
    "aɪɚ": ("AY", "ER"), "aʊɚ": ("AW", "ER"), "oːɹ": ("AO", "R"), "ɔːɹ": ("AO", "R"),
    "ɑːɹ": ("AA", "R"), "ɛɹ": ("EH", "R"), "ɪɹ": ("IH", "R"), "ʊɹ": ("UH", "R"),
    "iə": ("IY", "AH"), "eɪ": ("EY",), "aɪ": ("AY",), "ɔɪ": ("OY",), "aʊ": ("AW",),
    "oʊ": ("OW",), "əʊ": ("OW",), "tʃ": ("CH",), "dʒ": ("JH",), "əl": ("AH", "L"),
    "ɜː": ("ER",), "ɑː": ("AA",), "ɔː": ("AO",), "iː": ("IY",), "uː": ("UW",), "oː": ("OW",),
    "n̩": ("AH", "N"), "l̩": ("AH", "L"), "m̩": ("AH", "M"),
    # vowels
    "ɚ": ("ER",), "ɝ": ("ER",), "ɜ": ("ER",), "ə": ("AH",), "ɐ": ("AH",), "ʌ": ("AH",),
    "æ": ("AE",), "a": ("AE",), "ɑ": ("AA",), "ɒ": ("AA",), "ɔ": ("AO",), "ɛ": ("EH",),
    "e": ("EY",), "ɪ": ("IH",), "ᵻ": ("IH",), "i": ("IY",), "ʊ": ("UH",), "u": ("UW",),
    "o": ("OW",), "y": ("UW",), "ø": ("ER",), "œ": ("ER",),
    # consonants
    "p": ("P",), "b": ("B",), "t": ("T",), "d": ("D",), "k": ("K",), "ɡ": ("G",), "g": ("G",),
    "f": ("F",), "v": ("V",), "θ": ("TH",), "ð": ("DH",), "s": ("S",), "z": ("Z",),
    "ʃ": ("SH",), "ʒ": ("ZH",), "h": ("HH",), "m": ("M",), "n": ("N",), "ŋ": ("NG",),
    "l": ("L",), "ɫ": ("L",), "ɹ": ("R",), "r": ("R",), "ɾ": ("T",), "ʔ": ("T",), "w": ("W",),
    "j": ("Y",), "x": ("HH",), "ç": ("HH",), "ʍ": ("W",),
}
_IGNORED = set("ˈˌːˑ.‍\u200d-‿|") | {"\u0303", "\u0329", "\u032f", "\u02de"}
_STRESS = set("ˈˌ\u200d")
_MAX_KEY = max(len(k) for k in IPA_TO_ARPABET)


def ipa_to_arpabet(ipa: str) -> tuple[str, ...]:
    """Map an IPA string (espeak-ng style, any separators) to ARPAbet phones.

    Parameters
    ----------
    ipa : str
        IPA text, for example ``"b_ˈɑː_b_i"`` or ``"bˈɑːbi"``.

    Returns
    -------
    tuple of str
        ARPAbet phones without stress marks.

    Raises
    ------
    SpeechError
        If a symbol has no ARPAbet counterpart.

    Examples
    --------
    >>> ipa_to_arpabet("b_ˈɑː_b_i")
    ('B', 'AA', 'B', 'IY')
    >>> ipa_to_arpabet("tʃ_ˈɜː_tʃ")
    ('CH', 'ER', 'CH')
    """
    text = unicodedata.normalize("NFD", ipa)
    # Separators and stress are dropped, but the separator also splits phones so that
    # e.g. "t_ʃ" is two phones while "tʃ" is one.
    phones: list[str] = []
    for chunk in text.replace(" ", "_").split("_"):
        chunk = "".join(c for c in chunk if c not in _STRESS)
        i = 0
        while i < len(chunk):
            for size in range(min(_MAX_KEY, len(chunk) - i), 0, -1):
                piece = unicodedata.normalize("NFC", chunk[i:i + size])
                if piece in IPA_TO_ARPABET:
                    phones.extend(IPA_TO_ARPABET[piece])
                    i += size
                    break
            else:
                c = chunk[i]
                if c in _IGNORED or unicodedata.combining(c):
                    i += 1
                    continue
                raise SpeechError(f"the phone symbol {c!r} in {ipa!r} has no ARPAbet equivalent")
    return tuple(phones)


def espeak_available() -> bool:
    """Whether the ``espeak-ng`` command can be run."""
    return shutil.which("espeak-ng") is not None


@functools.lru_cache(maxsize=4096)
def _espeak_ipa(word: str, voice: str) -> str:
    exe = shutil.which("espeak-ng")
    if exe is None:
        raise SpeechError("espeak-ng is not installed")
    try:
        out = subprocess.run(
            [exe, "-q", "--ipa", "--sep=_", "-v", voice, word],
            capture_output=True, text=True, timeout=20, check=True,
        )
    except (OSError, subprocess.SubprocessError) as exc:
        raise SpeechError(f"espeak-ng failed on the word {word!r}: {exc}") from exc
    return out.stdout.strip()


def espeak_pronunciation(word: str, *, voice: str = "en-us") -> tuple[str, ...]:
    """ARPAbet pronunciation of ``word`` from espeak-ng.

    Parameters
    ----------
    word : str
        One word (letters and apostrophes).
    voice : str
        espeak-ng voice.

    Returns
    -------
    tuple of str
        ARPAbet phones.

    Raises
    ------
    SpeechError
        If espeak-ng is missing or gives no usable pronunciation.
    """
    ipa = _espeak_ipa(word, voice)
    phones = tuple(p for p in ipa_to_arpabet(ipa) if p in ARPABET)
    if not phones:
        raise SpeechError(f"espeak-ng gave no pronunciation for the word {word!r}")
    return phones
