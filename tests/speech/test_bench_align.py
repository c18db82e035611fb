"""The reference readers and the boundary metric of ``vdub-studio bench align``."""

import pytest

from vdub_studio.bench.align import RefPhone, boundary_errors, map_label, read_grid_align, read_hts_lab


@pytest.mark.parametrize(
    "label, phones",
    [("AA1", ("AA",)), ("PT", ("P", "T")), ("", ()), ("sil", ()), ("pau", ()), ("hh", ("HH",)),
     ("aj", ("AY",)), ("tʲ", ("T",)), ("ɫ", ("L",)), ("ɚ", ("ER",)), ("ə", ("AH",)), ("θ", ("TH",)),
     ("m", ("M",)), ("œ", ("ER",))],
)
def test_map_label(label, phones):
    assert map_label(label) == phones


def test_boundary_errors_match_sequences_and_skip_unknown_inner_boundaries():
    ref = [RefPhone(0.0, 0.1, ("B",)), RefPhone(0.1, 0.3, ("AA",)), RefPhone(0.3, 0.5, ("P", "T"))]
    hyp = [(0.02, 0.1, "B"), (0.1, 0.25, "AA"), (0.25, 0.3, "P"), (0.3, 0.52, "T")]
    errs = boundary_errors(ref, hyp)
    assert [lab for lab, _ in errs] == ["B", "B", "AA", "AA", "P", "T"]
    assert [round(e, 3) for _, e in errs] == [0.02, 0.0, 0.0, 0.05, 0.05, 0.02]
    # An inserted phone does not shift the matching; a bilabial matched to a non-bilabial is skipped.
    hyp2 = [(0.0, 0.05, "S"), (0.05, 0.1, "D"), (0.1, 0.3, "AA"), (0.3, 0.4, "P"), (0.4, 0.5, "T")]
    errs2 = boundary_errors(ref, hyp2)
    assert "B" not in [lab for lab, _ in errs2] and ("AA", 0.0) in errs2


def test_readers(tmp_path):
    lab = tmp_path / "a.lab"
    lab.write_text("0 1300000 x^x-sil+hh=iy@x\n1300000 2050000 x^sil-hh+iy=t@1_2\n")
    assert read_hts_lab(lab) == [(0.0, 0.13, "sil"), (0.13, 0.205, "hh")]
    al = tmp_path / "a.align"
    al.write_text("0 12250 sil\n12250 19250 set\n19250 27250 white\n")
    assert read_grid_align(al) == [(0.49, 0.77, "set"), (0.77, 1.09, "white")]
