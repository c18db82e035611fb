"""Audio-driven motion: frame labelling, unit selection, the fallback table, the silence rule."""

import numpy as np
import pytest

from vdub_studio.core.performance import ARKIT_NAMES, MOUTH_NAMES
from vdub_studio.speech.align import Segment
from vdub_studio.synthesis.audio_drive import (
    MOUTH_COLUMNS,
    SILENCE,
    VISEME_TABLE,
    VISEMES,
    drive_from_audio,
    fallback_weights,
    frame_phones,
    select_units,
    speech_mask,
    viseme,
)
from vdub_studio.synthesis.mouth_edges import EDGE_LAG_S, EDGE_LEAD_S, edge_ramp
from vdub_studio.synthesis.stem_acoustics import follow_loudness, jaw_from_loudness, syllable_envelope

JAW = ARKIT_NAMES.index("jawOpen")
PUCKER = ARKIT_NAMES.index("mouthPucker")


def _actor(n=60, seed=0):
    """Smooth random weights of a few mouth shapes (as a tracked mouth: most shapes near 0)."""
    rng = np.random.default_rng(seed)
    w = np.zeros((n, 52))
    for c in [ARKIT_NAMES.index(k) for k in ("jawOpen", "mouthClose", "mouthFunnel", "mouthPucker",
                                                "mouthSmileLeft", "mouthSmileRight", "mouthLowerDownLeft")]:
        w[:, c] = np.clip(np.convolve(rng.uniform(0, 0.6, n + 6), np.ones(7) / 7, mode="valid"), 0, 1)
    return w


def _labels(spec, fps=25.0):
    """Frame labels from ``[(phone, frames), ...]``."""
    segs, t = [], 0.0
    for ph, k in spec:
        if ph != SILENCE:
            segs.append(Segment(t, t + k / fps, ph))
        t += k / fps
    n = int(round(t * fps))
    return frame_phones(segs, n, fps), segs


SENTENCE = [(SILENCE, 8), ("B", 2), ("IH", 3), ("N", 2), ("B", 2), ("L", 2), ("UW", 4), (SILENCE, 3),
            ("AE", 4), ("T", 2), ("F", 3), ("T", 2), ("UW", 3), ("N", 2), ("AW", 5), (SILENCE, 12)]


def test_frame_phones_labels_frame_centres_on_the_frame_clock():
    segs = [Segment(0.09, 0.17, "B"), Segment(0.17, 0.29, "AA1")]
    lab = frame_phones(segs, 10, 25.0)
    # frame t covers [t/25, (t+1)/25): centres 0.02, 0.06, 0.10, 0.14, ...
    assert lab.tolist() == ["SIL", "SIL", "B", "B", "AA", "AA", "AA", "SIL", "SIL", "SIL"]
    # audio that starts 2 frames into the shot moves the labels 2 frames later
    assert frame_phones(segs, 10, 25.0, offset_s=0.08).tolist()[4:9] == ["B", "B", "AA", "AA", "AA"]
    with pytest.raises(ValueError):
        frame_phones(segs, 5, 0.0)


def test_the_actor_saying_the_dub_reproduces_the_actors_own_weights():
    labels, _ = _labels(SENTENCE)
    w = _actor(len(labels))
    sel = select_units(labels, labels, w, dub_speech=speech_mask(labels, 25.0))
    spoken = labels != SILENCE
    np.testing.assert_array_equal(sel.indices[spoken], np.flatnonzero(spoken))
    assert sel.target_cost == 0.0 and sel.join_cost == 0.0
    drive = drive_from_audio(labels, labels, w, fps=25.0)
    # away from the silence edges (where the motion blends into the rest pose) the weights are the actor's
    mask = speech_mask(labels, 25.0)
    inner = mask.copy()
    for s in range(1, 4):
        inner[s:] &= mask[:-s]
        inner[:-s] &= mask[s:]
    assert inner.sum() >= 25
    np.testing.assert_allclose(drive.weights[inner], w[inner], atol=1e-12)


def test_a_new_order_of_the_actors_phones_uses_the_actors_frames_for_each_phone():
    actor_labels, _ = _labels(SENTENCE)
    w = _actor(len(actor_labels), seed=3)
    dub_labels, _ = _labels([(SILENCE, 6), ("F", 3), ("UW", 4), ("B", 2), ("AE", 4), ("N", 2), (SILENCE, 6)])
    sel = select_units(dub_labels, actor_labels, w)
    spoken = np.flatnonzero(dub_labels != SILENCE)
    assert (sel.indices[spoken] >= 0).all()
    # every spoken frame shows an actor frame of the same viseme, mostly of the same phone
    shown = actor_labels[sel.indices[spoken]]
    assert [viseme(p) for p in shown] == [viseme(p) for p in dub_labels[spoken]]
    assert np.mean(shown == dub_labels[spoken]) >= 0.8
    # inside a phone the actor's own frames run on (joins only at phone changes)
    assert sel.natural[spoken[1:]].sum() >= len(spoken) - 6


def test_smoothness_prefers_continuing_the_actors_motion_to_jumping():
    # the actor says "AA" twice; the dub's 4-frame AA should play one take through, not alternate
    actor, _ = _labels([(SILENCE, 4), ("AA", 4), (SILENCE, 4), ("AA", 4), (SILENCE, 4)])
    w = _actor(len(actor), seed=5)
    dub, _ = _labels([(SILENCE, 4), ("AA", 4), (SILENCE, 4)])
    sel = select_units(dub, actor, w)
    idx = sel.indices[4:8]
    assert np.all(np.diff(idx) == 1)


def test_phones_the_actor_never_says_take_the_fallback_viseme_shape():
    actor, _ = _labels([(SILENCE, 4), ("AA", 6), ("T", 3), (SILENCE, 4)])
    w = _actor(len(actor), seed=7)
    dub, _ = _labels([(SILENCE, 4), ("OW", 6), (SILENCE, 4)])
    rest = np.zeros(52)
    sel = select_units(dub, actor, w, rest=rest)
    assert (sel.indices[4:10] == -1).all() and sel.fallback_fraction == 1.0
    np.testing.assert_allclose(sel.weights[6], fallback_weights(rest)["O"])
    # a phone of a viseme the actor does say (AH is an "A" like AA) uses the actor's frames instead
    dub2, _ = _labels([(SILENCE, 4), ("AH", 6), (SILENCE, 4)])
    sel2 = select_units(dub2, actor, w, rest=rest)
    assert (sel2.indices[4:10] >= 0).all()


def test_fallback_table_is_measured_data_in_arkit_space_and_covers_every_class():
    classes = set(VISEMES.values()) - {SILENCE}
    rest = np.full(52, 0.05)
    fb = fallback_weights(rest)
    assert set(fb) == classes | {SILENCE}
    for cls, shape in VISEME_TABLE.items():
        assert cls in classes
        assert set(shape) <= set(MOUTH_NAMES)          # only mouth weights
        assert all(-1.0 < v < 1.0 for v in shape.values())
    # open vowels open the jaw more than bilabials; rounded vowels pucker
    assert fb["A"][JAW] > fb["PBM"][JAW] + 0.05
    assert fb["O"][PUCKER] > fb["I"][PUCKER] + 0.1 and fb["W"][PUCKER] > fb["A"][PUCKER]
    np.testing.assert_array_equal(fb[SILENCE], rest)
    assert ((fb["A"] >= 0) & (fb["A"] <= 1)).all()
    # non-mouth weights are the rest pose
    other = [i for i in range(52) if i not in MOUTH_COLUMNS]
    np.testing.assert_array_equal(fb["A"][other], rest[other])
    assert viseme("b") == "PBM" and viseme("UW1") == "W" and viseme("XX") == "TDN"


def test_silence_in_the_dub_is_a_still_rest_pose():
    actor, _ = _labels(SENTENCE)
    w = _actor(len(actor), seed=11)
    dub, _ = _labels([(SILENCE, 15), ("B", 2), ("AE", 4), ("T", 2), (SILENCE, 20), ("N", 2), ("AW", 5), (SILENCE, 15)])
    drive = drive_from_audio(dub, actor, w, fps=25.0)
    mask = speech_mask(dub, 25.0)
    rest = drive.weights[0]
    quiet = ~mask
    # the utterance edges ramp (the mouth opens before the voice); every other silent frame is the
    # rest pose exactly: no motion in the middle of a silence
    onset, offset = edge_ramp(quiet, 25.0, lead_s=EDGE_LEAD_S, lag_s=EDGE_LAG_S)
    still = quiet & (onset == 0) & (offset == 0)
    assert still.sum() >= 30
    np.testing.assert_array_equal(drive.weights[still], np.tile(rest, (still.sum(), 1)))
    # the rest pose is the actor's most neutral mouth
    assert np.linalg.norm(rest[list(MOUTH_COLUMNS)]) <= np.linalg.norm(w[:, MOUTH_COLUMNS], axis=1).min() + 1e-12
    # and the speech moves
    assert np.abs(np.diff(drive.weights[mask][:, JAW])).sum() > 0.05
    # short pauses inside speech are not silences; the lips lead and trail the voice by a frame
    m = speech_mask([SILENCE] * 5 + ["AA"] * 3 + [SILENCE] * 3 + ["AA"] * 3 + [SILENCE] * 5, 25.0)
    assert m.astype(int).tolist() == [0, 0, 0, 0, 1] + [1] * 9 + [1, 0, 0, 0, 0]


def test_jaw_follows_the_dubs_loudness():
    w = np.full((3, 52), 0.3)
    rest = np.full(52, 0.1)
    out = follow_loudness(w, np.array([0.9, 0.3, 0.9]), np.array([0.3, 0.9, np.nan]), rest=rest)
    assert out[0, JAW] > 0.3 > out[1, JAW] > 0.1
    assert out[2, JAW] == pytest.approx(0.3)            # a fallback shape (no source loudness) is unscaled
    np.testing.assert_array_equal(np.delete(out, JAW, axis=1), np.delete(w, JAW, axis=1))


def test_jaw_takes_the_actors_opening_of_the_same_loudness_rank():
    rng = np.random.default_rng(3)
    w = np.tile(rng.uniform(0, 0.5, 52), (8, 1))
    loud = np.array([0.0, 0.9, 0.1, 0.5, 0.7, 0.3, 0.0, 0.0])
    moving = np.array([0, 1, 1, 1, 1, 1, 0, 0], bool)
    actor_jaw = np.array([0.05, np.nan, 0.45, 0.25, 0.15, 0.35])      # a NaN (no face) is ignored
    full = jaw_from_loudness(w, loud, moving, actor_jaw, amount=1.0)
    # the loudest moving frame opens widest, in the actor's own range; the ranks of the moving frames are kept
    np.testing.assert_allclose(full[moving, JAW], [0.45, 0.05, 0.25, 0.35, 0.15])
    np.testing.assert_array_equal(full[~moving], w[~moving])               # silences are untouched
    np.testing.assert_array_equal(np.delete(full, JAW, axis=1), np.delete(w, JAW, axis=1))
    part = jaw_from_loudness(w, loud, moving, actor_jaw, amount=0.25)
    np.testing.assert_allclose(part[moving, JAW], 0.75 * w[moving, JAW] + 0.25 * full[moving, JAW])
    np.testing.assert_array_equal(jaw_from_loudness(w, loud, moving, actor_jaw, amount=0.0), w)


def test_syllable_envelope_keeps_the_syllable_rate_and_removes_frame_flutter():
    fps = 25.0
    t = np.arange(250) / fps
    mid = slice(50, 200)                                   # away from the ends
    for hz, low, high in ((2.0, 0.85, 0.91), (4.7, 0.45, 0.55), (8.0, 0.08, 0.18)):
        x = np.sin(2 * np.pi * hz * t)
        e = syllable_envelope(x, fps)
        gain = np.abs(e[mid]).max() / np.abs(x[mid]).max()
        assert low < gain < high, (hz, gain)
    step = np.r_[np.zeros(20), np.ones(20)]
    e = syllable_envelope(step, fps)
    assert e[0] == pytest.approx(0.0) and e[-1] == pytest.approx(1.0)      # ends extended, not pulled to 0
    assert 0.0 < e[19] < 0.5 < e[20] < 1.0                                 # a sharp onset becomes a ramp
    np.testing.assert_array_equal(syllable_envelope(step, fps, sigma_s=0.0), step)
    with pytest.raises(ValueError):
        syllable_envelope(step, 0.0)


def test_jaw_ranks_the_moving_frames_by_the_envelope_not_a_one_frame_spike():
    # a one-frame loudness spike inside a quieter syllable: ranked by the raw loudness the spike frame
    # would open widest; by the envelope the syllable that is loud for several frames does
    loud = np.r_[np.zeros(3), [0.5, 0.5, 1.0, 0.5, 0.5], np.zeros(3), [0.9] * 5, np.zeros(3)]
    moving = loud > 0
    w = np.zeros((len(loud), 52))
    actor_jaw = np.linspace(0.0, 0.4, 20)
    raw = jaw_from_loudness(w, loud, moving, actor_jaw, amount=1.0)
    env = jaw_from_loudness(w, syllable_envelope(loud, 25.0), moving, actor_jaw, amount=1.0)
    assert np.argmax(raw[:, JAW]) == 5
    assert np.argmax(env[:, JAW]) in range(11, 16)
    assert env[11:16, JAW].mean() > env[3:8, JAW].mean()


def test_acoustics_alone_choose_frames_for_a_dub_in_another_language():
    actor, _ = _labels([(SILENCE, 4), ("AA", 5), ("M", 3), ("AA", 5), (SILENCE, 4)])
    w = _actor(len(actor), seed=13)
    ac_actor = np.zeros((len(actor), 3))
    ac_actor[actor == "AA", 0] = 1.0   # loud vowels
    ac_actor[actor == "M", 0] = -1.0   # quiet murmur
    dub = np.array([SILENCE] * 3 + ["X"] * 6 + [SILENCE] * 3)
    ac_dub = np.zeros((len(dub), 3))
    ac_dub[3:6, 0] = 1.0
    ac_dub[6:9, 0] = -1.0
    sel = select_units(dub, actor, w, dub_acoustic=ac_dub, actor_acoustic=ac_actor, use_phones=False)
    assert (actor[sel.indices[3:6]] == "AA").all() and (actor[sel.indices[6:9]] == "M").all()


def test_long_runs_are_solved_in_blocks_with_the_same_result():
    import vdub_studio.synthesis.audio_drive as ad

    labels, _ = _labels(SENTENCE * 3)
    w = _actor(len(labels), seed=17)
    dub, _ = _labels([(SILENCE, 3)] + SENTENCE[1:-1] * 2 + [(SILENCE, 3)])
    whole = select_units(dub, labels, w)
    old = ad._BLOCK
    try:
        ad._BLOCK = 7
        blocked = select_units(dub, labels, w)
    finally:
        ad._BLOCK = old
    np.testing.assert_array_equal(whole.indices, blocked.indices)
    assert whole.target_cost == pytest.approx(blocked.target_cost)
