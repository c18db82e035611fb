import pytest

from vdub_studio.core.errors import SpeechError
from vdub_studio.speech import g2p


@pytest.mark.parametrize(
    "ipa, phones",
    [
        ("b_ˈɑː_b_i", ("B", "AA", "B", "IY")),
        ("tʃ_ˈɜː_tʃ", ("CH", "ER", "CH")),
        ("dʒ_ˈʌ_dʒ", ("JH", "AH", "JH")),
        ("m_ˈɛ_ʒ_ɚ", ("M", "EH", "ZH", "ER")),
        ("z_ˈoːɹ_b_l_æ_k_s", ("Z", "AO", "R", "B", "L", "AE", "K", "S")),
        ("t_ˈaɪɚ_d", ("T", "AY", "ER", "D")),
        ("b_ˈʌ_ʔ_n̩", ("B", "AH", "T", "AH", "N")),
        ("θˈɪŋ", ("TH", "IH", "NG")),
        ("ɐ_b_ˈaʊ_t", ("AH", "B", "AW", "T")),
        ("f_ˈaɪɚ", ("F", "AY", "ER")),
    ],
)
def test_ipa_to_arpabet(ipa, phones):
    out = g2p.ipa_to_arpabet(ipa)
    assert out == phones
    assert set(out) <= g2p.ARPABET


def test_ipa_separator_splits_affricates():
    assert g2p.ipa_to_arpabet("t_ʃ") == ("T", "SH")


def test_unknown_symbol_is_named():
    with pytest.raises(SpeechError, match="ǂ"):
        g2p.ipa_to_arpabet("ǂa")


@pytest.mark.skipif(not g2p.espeak_available(), reason="espeak-ng is not installed")
def test_espeak_pronounces_made_up_name():
    phones = g2p.espeak_pronunciation("zorblax")
    assert phones[0] == "Z" and "B" in phones and phones[-2:] == ("K", "S")
