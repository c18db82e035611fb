"""`vdub-studio dub`, `render` and `info` on the real GRID pair."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.cli.main import main
from vdub_studio.media import probe, read_audio
from vdub_studio.pipeline.graph import stored_summary

pytestmark = pytest.mark.integration


def _best_corr(a: np.ndarray, b: np.ndarray, max_lag: int = 16000) -> float:
    """Largest normalised cross-correlation of two signals over lags up to ``max_lag`` samples."""
    from scipy.signal import correlate

    n = min(len(a), len(b))
    a, b = a[:n] - a[:n].mean(), b[:n] - b[:n].mean()
    xc = correlate(b, a, mode="full", method="fft")
    mid = n - 1
    window = xc[mid - max_lag:mid + max_lag + 1]
    return float(window.max() / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-12))


@pytest.fixture(scope="module")
def dubbed(testdata, tmp_path_factory):
    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    dubber = require(testdata / "video" / "grid_pwij3p.mpg")
    out = tmp_path_factory.mktemp("dub") / "dub.mp4"
    script = out.parent / "script.txt"
    script.write_text("place white in j three please\n")
    assert main(["dub", str(target), str(dubber), "--script", str(script), "-o", str(out), "--quiet"]) == 0
    return target, dubber, out


def test_dub_keeps_frames_and_carries_the_dubbed_audio(dubbed):
    target, dubber, out = dubbed
    src, res = probe(target), probe(out)
    assert res.n_frames == src.timeline_frames == 75
    assert res.fps == src.fps
    assert abs(res.duration - src.duration) <= 1 / float(src.fps)
    assert res.audio and res.audio[0].start_time == pytest.approx(0.0, abs=1e-3)
    dub_audio, _ = read_audio(dubber, rate=16000)
    out_audio, _ = read_audio(out, rate=16000)
    tgt_audio, _ = read_audio(target, rate=16000)
    assert _best_corr(dub_audio, out_audio) > 0.9
    assert _best_corr(tgt_audio, out_audio) < 0.5


def test_info_reports_tracks(dubbed, capsys):
    _, _, out = dubbed
    capsys.readouterr()
    assert main(["info", str(out.with_suffix(".vdub")), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["target"]["tracked_frames"] == 75 and info["target"]["valid_fraction"] >= 0.99
    assert info["dubber"]["tracked_frames"] == 75 and info["dubber"]["valid_fraction"] >= 0.99
    analysis = info["analysis"]
    # "place ... please": the two /p/ of the dub are found by forced alignment and enforced
    assert analysis["speech_source"] == "alignment"
    assert info["events"].get("bilabial", 0) >= 2
    assert analysis["enforced_frames"] >= 2 and analysis["max_gap_in_closures"] <= 0.02
    assert analysis["retrieval_certificate"] == "global-optimum"
    assert 0.0 < analysis["r2_lips_target"] <= 1.0 and 0.0 < analysis["r2_lips_dubber"] <= 1.0
    assert analysis["retrieval_repeat_fraction"] < 0.95  # not frozen on one frame


def test_second_run_reuses_the_capture(dubbed):
    target, dubber, out = dubbed
    tracks = sorted(out.with_suffix(".vdub").glob("arrays/*_track.*.npz"))
    assert len(tracks) == 2
    before = [t.stat().st_mtime_ns for t in tracks]
    assert main(["dub", str(target), str(dubber), "-o", str(out), "--overwrite", "--quiet"]) == 0
    assert [t.stat().st_mtime_ns for t in tracks] == before


def test_render_range_as_png(dubbed, tmp_path):
    _, _, out = dubbed
    seq = tmp_path / "seq"
    assert main(["render", str(out.with_suffix(".vdub")), "-o", str(seq), "--format", "png",
                 "--range", "5:15", "--quiet"]) == 0
    assert len(list(seq.glob("*.png"))) == 10


def test_contact_sheet_has_a_block_per_closure(dubbed, tmp_path):
    import cv2

    _, _, out = dubbed
    sheet = tmp_path / "sheet.png"
    assert main(["contact-sheet", str(out.with_suffix(".vdub")), "-o", str(sheet), "--columns", "4", "--quiet"]) == 0
    img = cv2.imread(str(sheet))
    from vdub_studio.core.project import Project

    n_closures = sum(e.kind.value == "bilabial" for e in Project.load(out.with_suffix(".vdub")).events)
    assert img.shape[1] == 4 * 160 and img.shape[0] == n_closures * (20 + 3 * 160)


def test_without_a_stem_the_dub_starts_with_the_target(dubbed):
    """Unrelated speech (the GRID pair): the voice-envelope estimate is only a suggestion, and the dub
    and the dubber's motion stay at offset 0 (it used to shift them by a low-confidence 0.46 s)."""
    from vdub_studio.core.project import Project
    from vdub_studio.media.audio_match import match_audio

    _, dubber, out = dubbed
    analysis = stored_summary(Project.load(out.with_suffix(".vdub")))
    assert analysis["dubber_offset_s"] == 0.0 and analysis["dub_start_s"] == 0.0
    assert analysis["suggested_offset_s"] is not None and analysis["suggestion_confidence"] < 0.5
    dub_audio, rate = read_audio(dubber, rate=16000)
    out_audio, _ = read_audio(out, rate=16000)
    m = match_audio(dub_audio, out_audio, rate)
    assert abs(m.lag) <= 1 and m.confidence > 0.9     # AAC: within a sample at 16 kHz, not bit for bit


def test_edit_updates_only_nearby_frames_and_undo_restores(dubbed):
    """Adding a closure where the dub's mouth is open closes the synthesised mesh there,
    re-renders only frames around it, and undo gives back the very same composite."""
    from vdub_studio.core.commands import AddEventCommand
    from vdub_studio.core.events import LipEvent
    from vdub_studio.pipeline.session import Session
    from vdub_studio.core.face_geometry import inner_lip_gap

    _, _, out = dubbed
    s = Session.open(out.with_suffix(".vdub"))
    try:
        before = {t: s.composite_frame(t).copy() for t in (5, 40, 70)}
        gap0 = inner_lip_gap(s.motion.synthesised_geometry()[40])
        ev = LipEvent(1.56, 1.68)
        cmd = AddEventCommand(ev)
        changed = s.apply(cmd)
        assert 40 in changed and 70 not in changed and 5 not in changed
        # the local update projected only the edited frames; the result equals a full projection
        from vdub_studio.capture import canonical_mesh
        from vdub_studio.synthesis.retrieval.features import mouth_features, mouth_region_indices

        m = s.motion
        idx = mouth_region_indices(canonical_mesh().vertices)
        full = mouth_features(m.synthesised_geometry()[:, idx], basis=m.pca).features
        np.testing.assert_allclose(m.synth_features, full, rtol=0, atol=1e-9)
        assert gap0 > 0.05 and inner_lip_gap(s.motion.synthesised_geometry()[40]) <= 0.02
        assert not np.array_equal(s.composite_frame(40), before[40])
        assert np.array_equal(s.composite_frame(70), before[70])
        s.revert(cmd)
        for t, img in before.items():
            assert np.array_equal(s.composite_frame(t), img)
    finally:
        s.close()


def test_review_render_is_side_by_side(dubbed, tmp_path):
    _, _, out = dubbed
    review = tmp_path / "review.mp4"
    assert main(["render", str(out.with_suffix(".vdub")), "-o", str(review), "--review", "--range", "0:20",
                 "--quiet"]) == 0
    info = probe(review)
    assert (info.width, info.height) == (3 * 360, 288) and info.n_frames == 20


def test_events_textgrid_round_trip(dubbed, tmp_path, capsys):
    from vdub_studio.core.project import Project
    from vdub_studio.speech.textgrid import read_textgrid

    _, _, out = dubbed
    folder = out.with_suffix(".vdub")
    tg = tmp_path / "events.TextGrid"
    assert main(["events", str(folder), "--export", str(tg)]) == 0
    words, phones, events = read_textgrid(tg)
    assert [w.label for w in words] == ["place", "white", "in", "j", "three", "please"]
    offset = stored_summary(Project.load(folder))["dubber_offset_s"]
    assert words[0].start > offset  # shifted onto the target timeline
    before = Project.load(folder).events
    assert [(round(e.start, 3), round(e.end, 3), e.kind) for e in events] == \
        [(round(e.start, 3), round(e.end, 3), e.kind) for e in before]
    assert main(["events", str(folder), "--import", str(tg)]) == 0
    after = Project.load(folder).events
    assert [(round(e.start, 3), e.kind, e.status) for e in after] == [(round(e.start, 3), e.kind, e.status) for e in before]
    capsys.readouterr()
    assert main(["events", str(folder)]) == 0
    assert len(capsys.readouterr().out.strip().splitlines()) == len(before)


def test_mix_event_keeps_the_original_mouth(dubbed):
    """A mix interval of strength 0 passes the original frames through; 0.5 lies between."""
    from vdub_studio.core.commands import AddEventCommand
    from vdub_studio.core.events import EventKind, EventStatus, LipEvent
    from vdub_studio.pipeline.session import Session

    _, _, out = dubbed
    s = Session.open(out.with_suffix(".vdub"))
    try:
        full = s.composite_frame(38).astype(int)
        original = s.source_frame("target", 38).astype(int)
        assert np.abs(full - original).sum() > 0
        keep = AddEventCommand(LipEvent(1.2, 1.8, EventKind.MIX, EventStatus.EDITED, strength=0.0))
        s.apply(keep)
        assert np.array_equal(s.composite_frame(38), s.source_frame("target", 38))
        s.revert(keep)
        half = AddEventCommand(LipEvent(1.2, 1.8, EventKind.MIX, EventStatus.EDITED, strength=0.5))
        s.apply(half)
        mid = s.composite_frame(38).astype(int)
        d_full, d_mid = np.abs(full - original).sum(), np.abs(mid - original).sum()
        assert 0 < d_mid < d_full
        s.revert(half)
        assert np.array_equal(s.composite_frame(38).astype(int), full)
    finally:
        s.close()


def test_non_english_dub_lets_the_lips_lead(testdata, tmp_path):
    """--language de: no forced alignment with the English model; the dubber's lips lead."""
    import json

    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    dubber = require(testdata / "video" / "grid_pwij3p.mpg")
    script = tmp_path / "s.txt"
    script.write_text("place white in j three please")
    out = tmp_path / "de.mp4"
    assert main(["dub", str(target), str(dubber), "--script", str(script), "--language", "de", "-o", str(out),
                 "--quiet"]) == 0
    from vdub_studio.core.project import Project

    proj = Project.load(out.with_suffix(".vdub"))
    assert proj.params.english_dub is False
    assert stored_summary(proj)["speech_source"] == "recognition"
    bilabials = [e for e in proj.events if e.kind.value == "bilabial"]
    assert bilabials and all(e.source.value == "visual" for e in bilabials)
