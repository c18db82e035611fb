"""Script normalisation: turn a dub script into the word sequence the aligner expects.

The aligner needs lower-case, whitespace-separated dictionary words. This module
folds case, removes punctuation (keeping word-internal apostrophes such as
"there's"), spells out digits ("2" -> "two", "1999" -> "one thousand nine
hundred ninety nine", "3.5" -> "three point five", "4th" -> "fourth"), and
splits hyphenated words.
"""

from __future__ import annotations

import re
import unicodedata

_ONES = (
    "zero one two three four five six seven eight nine ten eleven twelve thirteen "
    "fourteen fifteen sixteen seventeen eighteen nineteen"
).split()
_TENS = "_ _ twenty thirty forty fifty sixty seventy eighty ninety".split()
_SCALES = ((10**12, "trillion"), (10**9, "billion"), (10**6, "million"), (1000, "thousand"))
_ORDINAL_IRREGULAR = {
    "one": "first", "two": "second", "three": "third", "five": "fifth", "eight": "eighth",
    "nine": "ninth", "twelve": "twelfth",
}
_SYMBOLS = {"%": " percent ", "&": " and ", "+": " plus ", "@": " at ", "=": " equals ", "$": " dollars "}


def number_to_words(n: int) -> list[str]:
    """Spell a non-negative integer as English words.

    Parameters
    ----------
    n : int
        The number, ``0 <= n < 10**15``.

    Returns
    -------
    list of str
        The words, without "and" (US style).

    Examples
    --------
    >>> number_to_words(2)
    ['two']
    >>> " ".join(number_to_words(1999))
    'one thousand nine hundred ninety nine'
    """
    if n < 0 or n >= 10**15:
        raise ValueError(f"cannot spell the number {n}")
    if n < 20:
        return [_ONES[n]]
    if n < 100:
        tens, ones = divmod(n, 10)
        return [_TENS[tens]] + ([_ONES[ones]] if ones else [])
    if n < 1000:
        hundreds, rest = divmod(n, 100)
        return [_ONES[hundreds], "hundred"] + (number_to_words(rest) if rest else [])
    for scale, name in _SCALES:
        if n >= scale:
            high, rest = divmod(n, scale)
            return number_to_words(high) + [name] + (number_to_words(rest) if rest else [])
    raise AssertionError("unreachable")


def _ordinal(words: list[str]) -> list[str]:
    last = words[-1]
    if last in _ORDINAL_IRREGULAR:
        last = _ORDINAL_IRREGULAR[last]
    elif last.endswith("y"):
        last = last[:-1] + "ieth"
    else:
        last = last + "th"
    return words[:-1] + [last]


def _spell_digits(token: str) -> list[str]:
    """Spell one token made of digits (with optional decimals or ordinal suffix)."""
    m = re.fullmatch(r"(\d+)(st|nd|rd|th)", token)
    if m:
        return _ordinal(number_to_words(int(m.group(1))))
    m = re.fullmatch(r"(\d+)\.(\d+)", token)
    if m:
        return number_to_words(int(m.group(1))) + ["point"] + [_ONES[int(c)] for c in m.group(2)]
    if len(token) > 15:
        return [_ONES[int(c)] for c in token]
    return number_to_words(int(token))


def normalize_script(text: str) -> list[str]:
    """Normalise a script into the lower-case word list used for alignment.

    Parameters
    ----------
    text : str
        The script as written (any case, punctuation, digits).

    Returns
    -------
    list of str
        Lower-case words; apostrophes inside words are kept.

    Examples
    --------
    >>> normalize_script("Set white with P, 2 soon!")
    ['set', 'white', 'with', 'p', 'two', 'soon']
    >>> normalize_script("It's 3.5% -- the 21st time.")
    ["it's", 'three', 'point', 'five', 'percent', 'the', 'twenty', 'first', 'time']
    """
    if not isinstance(text, str):
        raise TypeError(f"the script must be a string, got {type(text).__name__}")
    text = unicodedata.normalize("NFKC", text)
    text = text.replace("\u2019", "'").replace("\u2018", "'").lower()
    text = re.sub(r"(\d),(\d{3})", r"\1\2", text)  # thousands separators
    for sym, word in _SYMBOLS.items():
        text = text.replace(sym, word)
    # Separate digit runs from letters ("2nd" stays, "p2" -> "p 2").
    text = re.sub(r"(\d+(?:\.\d+)?(?:st|nd|rd|th)?)", r" \1 ", text)
    words: list[str] = []
    for raw in text.split():
        if re.fullmatch(r"\d+(?:\.\d+)?|\d+(?:st|nd|rd|th)", raw):
            words.extend(_spell_digits(raw))
            continue
        for part in re.split(r"[^\w']+|_", raw):
            part = part.strip("'")
            if part and not part.isdigit():
                words.append(part)
            elif part:
                words.extend(_spell_digits(part))
    return words
