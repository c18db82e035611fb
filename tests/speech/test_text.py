import pytest

from vdub_studio.speech.text import normalize_script, number_to_words


@pytest.mark.parametrize(
    "text, words",
    [
        ("Set white with P, 2 soon!", ["set", "white", "with", "p", "two", "soon"]),
        ("BOBBY ripped the LEDGER.", ["bobby", "ripped", "the", "ledger"]),
        ("There's 10 o\u2019clock", ["there's", "ten", "o'clock"]),
        ("place-white", ["place", "white"]),
        ("'quoted' words", ["quoted", "words"]),
        ("in 1999, 3.5%", ["in", "one", "thousand", "nine", "hundred", "ninety", "nine", "three", "point",
                           "five", "percent"]),
        ("the 21st and 2nd", ["the", "twenty", "first", "and", "second"]),
        ("1,000 b2b", ["one", "thousand", "b", "two", "b"]),
        ("  ...  ", []),
    ],
)
def test_normalize_script(text, words):
    assert normalize_script(text) == words


def test_number_to_words():
    assert number_to_words(0) == ["zero"]
    assert number_to_words(40) == ["forty"]
    assert " ".join(number_to_words(2_000_017)) == "two million seventeen"
    with pytest.raises(ValueError):
        number_to_words(-1)


def test_normalize_script_rejects_non_text():
    with pytest.raises(TypeError):
        normalize_script(12)
