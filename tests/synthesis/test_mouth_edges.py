"""The utterance edges of the audio-driven silences and the actor's relaxed rest (synthesis/mouth_edges.py)."""

import numpy as np
import pytest

from vdub_studio.core.performance import ARKIT_NAMES
from vdub_studio.synthesis.audio_drive import SILENCE, drive_from_audio, frame_phones, speech_mask
from vdub_studio.speech.align import Segment
from vdub_studio.synthesis.mouth_edges import EDGE_LEAD_S, edge_ramp, ramp_edges, relaxed_rest

JAW = ARKIT_NAMES.index("jawOpen")
CLOSE = ARKIT_NAMES.index("mouthClose")


def _silent(spec):
    return np.concatenate([np.full(k, bool(s)) for s, k in spec])


def test_edge_ramp_rises_toward_the_onset_and_leaves_the_middle_of_a_silence_at_zero():
    silent = _silent([(1, 20), (0, 10), (1, 20), (0, 10), (1, 20)])
    onset, offset = edge_ramp(silent, 25.0, lead_s=0.2, lag_s=0.12)
    lead, lag = 5, 3
    # the onset edge: the last 5 frames before each utterance, rising strictly, below 1 at the sound
    for b in (20, 50):
        ramp = onset[b - lead:b]
        assert np.all(np.diff(ramp) > 0) and 0 < ramp[0] < 0.2 and 0.9 < ramp[-1] < 1
        assert np.all(onset[:b - lead][silent[:b - lead]][-5:] == 0)
    # the offset edge: the first 3 frames after each utterance, falling
    for a in (30, 60):
        assert np.all(np.diff(offset[a:a + lag]) < 0) and offset[a + lag] == 0
    # the shot's start and end are not edges; spoken frames and the middle of each silence are 0
    assert onset[:15].sum() == offset[:15].sum() == 0
    assert onset[60:].sum() == 0 and offset[63:].sum() == 0
    assert np.all(onset[~silent] == 0) and np.all(offset[~silent] == 0)
    middle = silent & (onset == 0) & (offset == 0)
    assert middle[33:45].all()
    # a silence shorter than its two edges: each frame keeps one ramp, the larger
    short = _silent([(0, 5), (1, 4), (0, 5)])
    on, off = edge_ramp(short, 25.0, lead_s=0.2, lag_s=0.2)
    assert np.all((on[5:9] > 0) != (off[5:9] > 0)) and off[5] > 0 and on[8] > 0
    with pytest.raises(ValueError):
        edge_ramp(silent, 0.0, lead_s=0.2, lag_s=0.0)


def test_ramp_edges_moves_only_the_edges():
    silent = _silent([(1, 12), (0, 6), (1, 12)])
    w = np.zeros((30, 3))
    w[12:18] = [0.6, 0.0, 0.2]
    rest = np.array([0.0, 0.1, 0.0])
    ready = np.array([0.4, 0.1, 0.0])
    on, off = edge_ramp(silent, 25.0, lead_s=0.2, lag_s=0.08)
    out = ramp_edges(w, silent, rest, on, off, ready=ready, open_amount=0.5)
    np.testing.assert_array_equal(out[:7], np.tile(rest, (7, 1)))          # the middle: rest exactly
    np.testing.assert_array_equal(out[20:], np.tile(rest, (10, 1)))
    np.testing.assert_array_equal(out[12:18], w[12:18])                     # speech untouched
    target = w[12] + 0.5 * (ready - w[12])
    np.testing.assert_allclose(out[7:12], rest + on[7:12, None] * (target - rest))
    np.testing.assert_allclose(out[18:20], rest + off[18:20, None] * (w[17] - rest))
    # only the ramped curves (the mouth) get ready; the others stay at rest through the edges
    mouth_only = ramp_edges(w, silent, rest, on, off, ready=ready, open_amount=0.5, columns=[0])
    np.testing.assert_allclose(mouth_only[7:12, 0], out[7:12, 0])
    np.testing.assert_array_equal(mouth_only[silent][:, 1:], np.tile(rest[1:], (silent.sum(), 1)))


def _sentence_with_closure_onset(fps=25.0):
    segs, t = [], 0.5
    for ph, k in (("B", 2), ("AA", 5), ("T", 2), ("AA", 4)):
        segs.append(Segment(t, t + k / fps, ph))
        t += k / fps
    return frame_phones(segs, int(round((t + 0.6) * fps)), fps)


def test_the_mouth_opens_before_an_utterance_that_starts_with_a_closure():
    fps = 25.0
    actor = _sentence_with_closure_onset()
    n = actor.size
    w = np.zeros((n, 52))
    speaking = actor != SILENCE
    w[speaking, JAW] = np.where(np.isin(actor[speaking], ["B"]), 0.02, 0.4)    # the actor opens on vowels
    w[~speaking, CLOSE] = 0.05
    dub = _sentence_with_closure_onset()
    moving = speech_mask(dub, fps)                 # the phones and a frame either side
    onset_frame = int(np.flatnonzero(moving)[0])
    lead = int(round(EDGE_LEAD_S * fps))
    still = drive_from_audio(dub, actor, w, fps=fps, edge_lead_s=0.0)
    edged = drive_from_audio(dub, actor, w, fps=fps)
    rest = edged.weights[0]
    # without the edge rule the jaw is at rest up to the frame before the (closed) first phone
    assert np.allclose(still.weights[:onset_frame - 1, JAW], rest[JAW])
    assert still.weights[onset_frame - 1, JAW] <= rest[JAW] + 0.01
    # with it the jaw opens in the last 0.3 s before the sound, rising toward the actor's speaking jaw
    # (the last frame is softened toward the closure it meets)
    ramp = edged.weights[onset_frame - lead:onset_frame, JAW]
    assert np.all(np.diff(ramp[:-1]) > 0) and ramp.max() > rest[JAW] + 0.05
    # and the middle of the silence does not move at all
    quiet = edged.weights[:onset_frame - lead]
    np.testing.assert_array_equal(quiet, np.tile(rest, (len(quiet), 1)))
    # the silence after the last phone is the rest pose from the frame after its one softened frame on
    last = int(np.flatnonzero(moving)[-1])
    np.testing.assert_array_equal(edged.weights[last + 2:], np.tile(rest, (n - last - 2, 1)))


def test_relaxed_rest_is_the_actors_own_parted_rest_and_none_when_the_actor_rests_closed():
    rng = np.random.default_rng(3)
    n = 40
    w = rng.uniform(0, 0.05, (n, 52))
    silent = np.zeros(n, bool)
    silent[5:15] = True
    w[5:15, JAW] = 0.12 + 0.01 * np.arange(10)      # parted, still-ish lips at rest
    gap = np.where(silent, 0.08, 0.15)
    k = relaxed_rest(w, gap, silent, closed_ratio=0.02)
    assert k is not None and silent[k]
    # the medoid: the silent frame nearest the silent frames' median mouth
    assert abs(w[k, JAW] - np.median(w[5:15, JAW])) <= 0.011
    # an actor who rests with closed lips keeps the closed rest (None: the caller's closed pose)
    assert relaxed_rest(w, np.where(silent, 0.005, 0.15), silent, closed_ratio=0.02) is None
    # too little silence to tell (fewer than 5 frames), or untracked frames, leave it closed
    few = np.zeros(n, bool)
    few[5:8] = True
    assert relaxed_rest(w, gap, few, closed_ratio=0.02) is None
    assert relaxed_rest(w, np.full(n, np.nan), silent, closed_ratio=0.02) is None
