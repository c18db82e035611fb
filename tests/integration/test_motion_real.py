"""Motion synthesis on the real clips: face models, transfer, timeline offset, enforcement."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.core.events import EventKind, LipEvent
from vdub_studio.synthesis.enforce import enforce_events, event_frames
from vdub_studio.synthesis.face_model import fit_face_model, mouth_mask, synthesise_geometry
from vdub_studio.core.face_geometry import CLOSED_RATIO, LIP_INDICES, inner_lip_gap
from vdub_studio.synthesis.timeline import estimate_offset, map_to_target
from vdub_studio.synthesis.transfer import transfer_weights

pytestmark = pytest.mark.integration

ACTOR, DUBBER = "grid_bbaf2n.mpg", "grid_pwij3p.mpg"


@pytest.mark.parametrize("clip", [ACTOR, DUBBER])
def test_face_model_explains_the_lips(tracked, clip):
    track = tracked(clip)
    model = fit_face_model(track)
    print(f"{clip}: r2_lips={model.r2_lips:.3f} r2_all={model.r2_all:.3f} dropped={len(model.dropped)}")
    assert model.r2_lips >= 0.8
    assert model.r2_all >= 0.7
    assert "_neutral" in model.dropped
    # The model reproduces the observed mouth opening closely.
    g_obs = inner_lip_gap(track.canonical[track.valid])
    g_mod = inner_lip_gap(synthesise_geometry(model, track.blendshapes[track.valid]))
    assert np.corrcoef(g_obs, g_mod)[0, 1] > 0.95
    mask = mouth_mask(model)
    assert mask.min() >= 0 and mask.max() <= 1 and np.all(mask[list(LIP_INDICES)] == 1.0)


def _open_intervals(gap, fps, n=3, length=4):
    """Synthetic closure intervals centred on the most open, well separated frames."""
    order = np.argsort(-gap)
    centres = []
    for t in order:
        if all(abs(t - c) > 3 * length for c in centres) and length <= t < len(gap) - length:
            centres.append(int(t))
        if len(centres) == n:
            break
    return [LipEvent((c - length // 2) / fps, (c + length // 2) / fps) for c in sorted(centres)]


def test_enforcement_closes_the_actors_mesh(tracked):
    track = tracked(ACTOR)
    model = fit_face_model(track)
    beta = np.nan_to_num(track.blendshapes.astype(np.float64))
    gap0 = inner_lip_gap(synthesise_geometry(model, beta))
    events = _open_intervals(gap0, track.fps)
    inside = np.concatenate([event_frames(e, track.fps, track.n_frames) for e in events])
    assert gap0[inside].min() > 0.04 and gap0[inside].mean() > 0.1     # open before
    res = enforce_events(model, beta, events, fps=track.fps, window_frames=3)
    mesh = synthesise_geometry(model, res.beta)
    if res.uses_corrective:
        mesh = mesh + res.corrective_displacements()
    gap = inner_lip_gap(mesh)
    print("closed gaps:", gap[inside].round(4), "corrective:", res.uses_corrective)
    assert np.all(gap[inside] <= CLOSED_RATIO)
    far = np.ones(track.n_frames, bool)
    for t in inside:
        far[max(t - 3, 0): t + 4] = False
    np.testing.assert_array_equal(res.beta[far], beta[far])


def test_dub_transfer_then_enforcement(tracked):
    actor, dubber = tracked(ACTOR), tracked(DUBBER)
    model = fit_face_model(actor)
    curves, cov = map_to_target(np.nan_to_num(dubber.blendshapes), dubber_fps=dubber.fps, target_fps=actor.fps,
                                n_target=actor.n_frames, offset_s=0.0, dubber_valid=dubber.valid)
    tr = transfer_weights(np.nan_to_num(actor.blendshapes), curves, coverage=cov, actor_valid=actor.valid)
    assert tr.final.shape == (actor.n_frames, 52)
    events = [LipEvent(0.6, 0.72), LipEvent(1.4, 1.52), LipEvent(2.0, 2.12, kind=EventKind.LABIODENTAL)]
    res = enforce_events(model, tr.final, events, fps=actor.fps)
    closed = np.concatenate([event_frames(e, actor.fps, actor.n_frames) for e in events[:2]])
    assert np.all(res.gap[closed] <= CLOSED_RATIO)
    lab = event_frames(events[2], actor.fps, actor.n_frames)
    assert np.all(np.abs(res.gap[lab] - 0.03) < 0.01)


@pytest.mark.parametrize("shift", [0.24, -0.36])
def test_offset_of_real_audio_shifted_by_a_known_amount(testdata, shift):
    from vdub_studio.media.audio import read_audio

    audio, rate = read_audio(require(testdata / "video" / ACTOR), rate=16000)
    k = int(round(abs(shift) * rate))
    rng = np.random.default_rng(3)
    if shift > 0:
        dub = 0.6 * audio[k:]
    else:
        dub = np.concatenate([np.zeros(k, audio.dtype), 0.6 * audio])
    dub = dub + 1e-3 * rng.standard_normal(len(dub))
    est = estimate_offset(audio, dub, rate)
    print(f"shift {shift}: estimated {est.seconds:.4f} s, confidence {est.confidence:.2f}")
    assert est.seconds == pytest.approx(shift, abs=0.011)
    assert est.confidence > 0.5
