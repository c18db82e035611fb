"""Audio-driven mouth motion: the actor's own frames chosen for the dub's sounds (docs/audio_driven.md).

With only a dub stem (no dubber video) the mouth curves come from the actor's
own footage, after Video Rewrite (Bregler et al. 1997) and JALI (Edwards et al.
2016):

1. Every frame of the actor's shot is labelled with the phone the actor says
   there (:func:`frame_phones`, from the alignment or recognition of the shot's
   own audio), and every frame of the dub with the phone of the stem.
2. :func:`select_units` chooses, frame by frame, one actor frame for each dub
   frame by dynamic programming (Viterbi) over

   - a *target cost*: phone identity, then its viseme class, the neighbouring
     phones (context), the position inside the phone, and the distance of the
     two frames' acoustic features (loudness and spectral tilt, language
     independent: it leads for a dub in another language);
   - a *join cost*: zero when the next actor frame follows the previous one
     (the actor's own motion), small for holding or skipping one frame, else a
     jump cost plus the distance of the weights and of the velocities at the
     join.

   For a phone whose viseme the actor never shows, a virtual candidate from the
   fallback viseme table (:data:`VISEME_TABLE`, deviations from the rest pose in
   ARKit weights) competes with the actor's frames.
3. Jaw opening follows the stem's loudness (JALI's jaw/lip split: the lips
   come from the phones, the jaw from the voice), through its syllable-rate
   envelope: :mod:`vdub_studio.synthesis.stem_acoustics`.
4. Silence is still: dub frames outside speech take the actor's rest pose,
   except at the utterance edges, where the mouth opens before the voice
   (:mod:`vdub_studio.synthesis.mouth_edges`; :func:`drive_from_audio` puts it together).

Everything here is pure (arrays in, arrays out); the pipeline stage over a
project is :mod:`vdub_studio.pipeline.audio_motion`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from vdub_studio.core.performance import ARKIT_NAMES, MOUTH_NAMES
from vdub_studio.synthesis.mouth_edges import EDGE_LAG_S, EDGE_LEAD_S, EDGE_OPEN, edge_ramp, ramp_edges
from vdub_studio.synthesis.stem_acoustics import follow_loudness, jaw_from_loudness, syllable_envelope

#: The label of frames without speech.
SILENCE = "SIL"

#: Viseme class of each ARPAbet phone (stress marks removed): phones whose lip
#: and jaw shapes look alike. The classes follow the usual phonetic groups
#: (place of articulation for consonants, height and rounding for vowels).
VISEMES: dict[str, str] = {
    **dict.fromkeys(("P", "B", "M"), "PBM"),
    **dict.fromkeys(("F", "V"), "FV"),
    **dict.fromkeys(("TH", "DH"), "TH"),
    **dict.fromkeys(("T", "D", "N", "L", "S", "Z"), "TDN"),
    **dict.fromkeys(("SH", "ZH", "CH", "JH"), "SH"),
    **dict.fromkeys(("K", "G", "NG", "HH", "Y"), "KG"),
    **dict.fromkeys(("R", "ER"), "R"),
    **dict.fromkeys(("W", "UW", "UH"), "W"),
    **dict.fromkeys(("OW", "AO", "OY"), "O"),
    **dict.fromkeys(("IY", "IH", "EY"), "I"),
    **dict.fromkeys(("EH", "AE"), "E"),
    **dict.fromkeys(("AA", "AH", "AY", "AW"), "A"),
    SILENCE: SILENCE,
}

#: Fallback mouth shape of each viseme class: the median deviation of the mouth
#: weights from the speaker's rest pose (its most neutral frame) over the frames
#: labelled with that class, pooled over the speakers, rounded to 0.01; weights
#: whose median deviation is below 0.02 are left out.
#:
#: Measured with ``vdub-studio bench viseme-table --json`` (module
#: ``vdub_studio/bench/visemes.py``) on 2026-12-18 on the five clips of the
#: shared test material: the three GRID clips force-aligned with their
#: transcripts, the two 512x512 clips by phone recognition (they have none);
#: four speakers, 575 frames. The frame count behind each class is noted beside
#: it; a class seen on fewer than 4 frames would be left out and take its
#: :data:`VISEME_NEAREST` class.
VISEME_TABLE: dict[str, dict[str, float]] = {
    "A": {"jawOpen": 0.15, "mouthPressLeft": 0.04, "mouthPressRight": 0.05, "mouthSmileLeft": 0.04, "mouthSmileRight": 0.06},  # 30 frames
    "E": {"mouthPressLeft": 0.05},  # 27 frames
    "FV": {"mouthPressLeft": 0.02, "mouthPressRight": 0.02},  # 23 frames
    "I": {"jawOpen": 0.07, "mouthLowerDownLeft": 0.06, "mouthLowerDownRight": 0.06, "mouthPressLeft": 0.05, "mouthSmileLeft": 0.07, "mouthSmileRight": 0.07, "mouthUpperUpLeft": 0.04, "mouthUpperUpRight": 0.05},  # 63 frames
    "KG": {"jawOpen": 0.04, "mouthLowerDownLeft": 0.02, "mouthUpperUpLeft": 0.03, "mouthUpperUpRight": 0.04},  # 53 frames
    "O": {"jawOpen": 0.09, "mouthFunnel": 0.07, "mouthPucker": 0.41},  # 5 frames
    "PBM": {"jawOpen": 0.03, "mouthRollUpper": 0.02},  # 24 frames
    "R": {"jawOpen": 0.03, "mouthUpperUpRight": 0.03},  # 47 frames
    "SH": {"jawOpen": 0.09, "mouthPressLeft": 0.03, "mouthSmileLeft": 0.03, "mouthSmileRight": 0.04},  # 25 frames
    "TDN": {"jawOpen": 0.06, "mouthPressLeft": 0.03, "mouthSmileLeft": 0.03, "mouthSmileRight": 0.03},  # 120 frames
    "TH": {"jawOpen": 0.14, "mouthDimpleRight": 0.05, "mouthPressLeft": 0.02, "mouthPressRight": 0.07, "mouthRollLower": -0.02, "mouthRollUpper": 0.08, "mouthShrugLower": -0.04},  # 4 frames
    "W": {"jawOpen": 0.07, "mouthPressRight": -0.02, "mouthPucker": 0.19, "mouthRollUpper": 0.06},  # 28 frames
}

#: For classes the measurement did not see, the nearest measured class.
VISEME_NEAREST: dict[str, str] = {"O": "W", "E": "I", "KG": "TDN", "TH": "TDN", "SH": "W", "R": "W"}

#: Mouth columns of the ARKit order.
MOUTH_COLUMNS: tuple[int, ...] = tuple(ARKIT_NAMES.index(n) for n in MOUTH_NAMES)
_JAW = ARKIT_NAMES.index("jawOpen")


def viseme(phone: str) -> str:
    """The viseme class of an ARPAbet phone (stress digits ignored; unknown phones count as "TDN").

    Examples
    --------
    >>> viseme("B"), viseme("AA1"), viseme("SIL")
    ('PBM', 'A', 'SIL')
    """
    p = phone.upper().rstrip("012")
    return VISEMES.get(p, "TDN")


def frame_phones(phones: Sequence, n_frames: int, fps: float, *, offset_s: float = 0.0) -> np.ndarray:
    """The phone said at the centre of each frame (:data:`SILENCE` where none).

    Parameters
    ----------
    phones : sequence of Segment
        Phones with ``start``, ``end`` (seconds on the audio's clock) and ``label``.
    n_frames : int
    fps : float
    offset_s : float
        Where the audio's time 0 falls on the frames' clock.

    Returns
    -------
    ndarray of str, shape (n_frames,)

    Examples
    --------
    >>> from vdub_studio.speech.align import Segment
    >>> frame_phones([Segment(0.04, 0.12, "B"), Segment(0.12, 0.2, "IH")], 6, 25.0).tolist()
    ['SIL', 'B', 'B', 'IH', 'IH', 'SIL']
    """
    if n_frames < 0 or not fps > 0:
        raise ValueError(f"need n_frames >= 0 and fps > 0, got {n_frames}, {fps}")
    out = np.full(n_frames, SILENCE, dtype=object)
    centres = (np.arange(n_frames) + 0.5) / float(fps) - offset_s
    for s in phones:
        sel = (centres >= s.start) & (centres < s.end)
        out[sel] = str(s.label).upper().rstrip("012")
    return out.astype(str)


@dataclass(frozen=True)
class FrameContext:
    """Per-frame phone context: the phone, its neighbours and the position inside it.

    Attributes
    ----------
    phone, prev, next : ndarray of str, shape (f,)
        The frame's phone and the phones before and after its run.
    position : ndarray, shape (f,)
        Where the frame lies in its phone's run of frames, 0 (first) to 1 (last).
    """

    phone: np.ndarray
    prev: np.ndarray
    next: np.ndarray
    position: np.ndarray


def frame_context(labels: Sequence[str]) -> FrameContext:
    """The :class:`FrameContext` of a sequence of frame labels.

    Examples
    --------
    >>> c = frame_context(["SIL", "B", "B", "IH"])
    >>> c.prev.tolist(), c.next.tolist(), c.position.tolist()
    (['SIL', 'SIL', 'SIL', 'B'], ['B', 'IH', 'IH', 'SIL'], [0.5, 0.0, 1.0, 0.5])
    """
    lab = np.asarray(labels, dtype=str)
    n = lab.size
    prev = np.full(n, SILENCE, dtype=object)
    nxt = np.full(n, SILENCE, dtype=object)
    pos = np.zeros(n)
    starts = [0] + [i for i in range(1, n) if lab[i] != lab[i - 1]]
    bounds = starts + [n]
    for k in range(len(starts)):
        a, b = bounds[k], bounds[k + 1]
        if a >= b:
            continue
        prev[a:b] = lab[bounds[k - 1]] if k > 0 else SILENCE
        nxt[a:b] = lab[b] if b < n else SILENCE
        pos[a:b] = np.linspace(0.0, 1.0, b - a) if b - a > 1 else 0.5
    return FrameContext(lab, prev.astype(str), nxt.astype(str), pos)


@dataclass(frozen=True)
class SelectionCosts:
    """Weights of the unit-selection costs (units: one phone mismatch ~ 1).

    Attributes
    ----------
    phone : float
        Target cost of a different phone of the same viseme class.
    viseme : float
        Target cost of a different viseme class.
    context : float
        Target cost of a different neighbour (half of it for a same-viseme neighbour), per side.
    position : float
        Target cost per unit of position difference inside the phone.
    acoustic : float
        Target cost per unit of acoustic-feature distance (z-scores).
    fallback : float
        Target cost of the fallback viseme shape (offered only for a viseme
        class the actor never shows in the shot).
    hold, skip : float
        Join cost of showing the same actor frame again, or skipping one.
    jump : float
        Join cost of any other jump, before the weight terms.
    weights, velocity : float
        Join cost per unit of mouth-weight distance, and of velocity difference.
    candidates : int
        Actor frames kept per dub frame (those of least target cost).
    """

    phone: float = 1.0
    viseme: float = 6.0
    context: float = 0.5
    position: float = 0.5
    acoustic: float = 0.3
    fallback: float = 2.5
    hold: float = 0.15
    skip: float = 0.15
    jump: float = 0.8
    weights: float = 4.0
    velocity: float = 4.0
    candidates: int = 48


def _label_cost(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """0 for the same phone, 0.5 for the same viseme, 1 otherwise; shape (len(a), len(b))."""
    same = a[:, None] == b[None, :]
    va = np.array([viseme(x) for x in a])
    vb = np.array([viseme(x) for x in b])
    return np.where(same, 0.0, np.where(va[:, None] == vb[None, :], 0.5, 1.0))


def target_costs(dub: FrameContext, actor: FrameContext, costs: SelectionCosts = SelectionCosts(), *,
                 dub_acoustic: np.ndarray | None = None, actor_acoustic: np.ndarray | None = None,
                 use_phones: bool = True) -> np.ndarray:
    """Target cost of showing each actor frame at each dub frame, shape (f_dub, n_actor).

    Parameters
    ----------
    dub, actor : FrameContext
    costs : SelectionCosts
    dub_acoustic, actor_acoustic : ndarray, shape (f, d) and (n, d), optional
        Per-frame acoustic features (:func:`~vdub_studio.synthesis.stem_acoustics.acoustic_frames`) of the two recordings.
    use_phones : bool
        Off for a dub in a language the phone model does not know: the
        acoustic term alone then compares the sounds.

    Examples
    --------
    >>> c = target_costs(frame_context(["B", "AA"]), frame_context(["AA", "B"]))
    >>> bool(c[0, 1] < c[0, 0]), bool(c[1, 0] < c[1, 1])
    (True, True)
    """
    f, n = dub.phone.size, actor.phone.size
    out = np.zeros((f, n))
    if use_phones:
        same = dub.phone[:, None] == actor.phone[None, :]
        vd = np.array([viseme(x) for x in dub.phone])
        va = np.array([viseme(x) for x in actor.phone])
        out += np.where(same, 0.0, np.where(vd[:, None] == va[None, :], costs.phone, costs.viseme))
        out += costs.context * (_label_cost(dub.prev, actor.prev) + _label_cost(dub.next, actor.next))
        out += costs.position * np.abs(dub.position[:, None] - actor.position[None, :])
    if dub_acoustic is not None and actor_acoustic is not None:
        da, aa = np.asarray(dub_acoustic, float), np.asarray(actor_acoustic, float)
        dist = np.sqrt(((da[:, None, :] - aa[None, :, :]) ** 2).sum(axis=2))
        out += (costs.acoustic if use_phones else 1.0) * dist
    return out


@dataclass(frozen=True)
class UnitSelection:
    """The actor frame chosen for each dub frame.

    Attributes
    ----------
    indices : ndarray of int, shape (f,)
        Actor frame shown at each dub frame; -1 where the fallback viseme shape
        was chosen or the dub is silent (see ``silent``).
    weights : ndarray, shape (f, k)
        The chosen weights (the actor's frame, or the fallback shape).
    natural : ndarray of bool, shape (f,)
        Whether frame ``t`` continues frame ``t - 1`` as the actor did (the next
        actor frame); False at joins.
    silent : ndarray of bool, shape (f,)
    target_cost, join_cost : float
        The two parts of the optimal energy.
    """

    indices: np.ndarray
    weights: np.ndarray
    natural: np.ndarray
    silent: np.ndarray
    target_cost: float
    join_cost: float

    @property
    def fallback_fraction(self) -> float:
        """Fraction of the spoken dub frames shown with the fallback viseme shape."""
        spoken = ~self.silent
        return float(np.mean(self.indices[spoken] < 0)) if spoken.any() else 0.0


#: Dub frames whose target costs are computed at once (bounds the memory on long shots).
_BLOCK = 256


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(padded.astype(int))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def select_units(dub_labels: Sequence[str], actor_labels: Sequence[str], actor_weights: np.ndarray, *,
                 actor_valid: np.ndarray | None = None, rest: np.ndarray | None = None,
                 fallback: Mapping[str, np.ndarray] | None = None, costs: SelectionCosts = SelectionCosts(),
                 dub_acoustic: np.ndarray | None = None, actor_acoustic: np.ndarray | None = None,
                 use_phones: bool = True, dub_speech: np.ndarray | None = None,
                 columns: Sequence[int] = MOUTH_COLUMNS) -> UnitSelection:
    """Choose an actor frame for every spoken dub frame by dynamic programming.

    Each run of spoken dub frames (between silences) is solved on its own by
    Viterbi over the ``costs.candidates`` actor frames of least target cost
    (:func:`target_costs`) plus one fallback candidate; the join costs are
    those of :class:`SelectionCosts`. Silent frames take ``rest``.

    Parameters
    ----------
    dub_labels : sequence of str, length f
        The dub's phone per frame (:func:`frame_phones`); :data:`SILENCE` is silent.
    actor_labels : sequence of str, length n
        The actor's phone per frame of the shot.
    actor_weights : ndarray, shape (n, k)
        The actor's captured weights.
    actor_valid : ndarray of bool, shape (n,), optional
        Frames that may be shown (default: all with finite weights).
    rest : ndarray, shape (k,), optional
        The rest pose (default: the actor's most neutral valid frame).
    fallback : mapping of str to ndarray (k,), optional
        Weights of the fallback shape of each viseme class (default:
        :func:`fallback_weights` of ``rest``).
    costs : SelectionCosts
    dub_acoustic, actor_acoustic : ndarray, optional
        Per-frame acoustic features (:func:`~vdub_studio.synthesis.stem_acoustics.acoustic_frames`).
    use_phones : bool
        See :func:`target_costs`.
    dub_speech : ndarray of bool, shape (f,), optional
        Dub frames in speech (default: those not labelled silent).
    columns : sequence of int
        The weights the join cost compares (the mouth set).

    Returns
    -------
    UnitSelection

    Examples
    --------
    >>> w = np.linspace(0, 1, 6)[:, None] * np.ones((1, 52))
    >>> sel = select_units(["SIL", "B", "AA", "AA", "M", "SIL"], ["SIL", "B", "AA", "AA", "M", "SIL"], w)
    >>> sel.indices.tolist()
    [-1, 1, 2, 3, 4, -1]
    """
    A = np.asarray(actor_weights, dtype=np.float64)
    dub_l = np.asarray(dub_labels, dtype=str)
    act_l = np.asarray(actor_labels, dtype=str)
    f, (n, k) = dub_l.size, A.shape
    if act_l.size != n:
        raise ValueError(f"actor_labels has {act_l.size} frames, actor_weights {n}")
    valid = np.isfinite(A).all(axis=1)
    if actor_valid is not None:
        valid &= np.asarray(actor_valid, bool)
    if not valid.any():
        raise ValueError("the actor has no valid frame to choose from")
    cols = np.asarray(columns, dtype=np.intp)
    if rest is None:
        rest = A[np.flatnonzero(valid)[np.argmin(np.linalg.norm(A[valid][:, cols], axis=1))]]
    rest = np.asarray(rest, dtype=np.float64)
    if fallback is None:
        fallback = fallback_weights(rest)
    speech = (dub_l != SILENCE) if dub_speech is None else np.asarray(dub_speech, bool)
    indices = np.full(f, -1, dtype=np.int64)
    weights = np.tile(rest, (f, 1))
    natural = np.zeros(f, bool)
    dub_ctx, act_ctx = frame_context(dub_l), frame_context(act_l)
    # natural successor of each actor frame (itself at the end of the shot or before an invalid frame)
    succ = np.arange(n)
    ok = np.zeros(n, bool)
    ok[:-1] = valid[1:]
    succ[ok] += 1
    Am = A[:, cols]
    actor_visemes = {viseme(p) for p in act_l[valid]}
    total_target = total_join = 0.0
    m = min(int(costs.candidates), int(valid.sum()))
    for a, b in _runs(speech):
        # target costs in blocks of dub frames, keeping the m best per frame: memory O(block x n)
        cand_parts, unary_parts = [], []
        for c0 in range(a, b, _BLOCK):
            c1 = min(c0 + _BLOCK, b)
            tc = target_costs(
                FrameContext(dub_ctx.phone[c0:c1], dub_ctx.prev[c0:c1], dub_ctx.next[c0:c1],
                             dub_ctx.position[c0:c1]),
                act_ctx, costs, dub_acoustic=None if dub_acoustic is None else np.asarray(dub_acoustic)[c0:c1],
                actor_acoustic=actor_acoustic, use_phones=use_phones)
            tc[:, ~valid] = np.inf
            part = np.argsort(tc, axis=1, kind="stable")[:, :m]
            cand_parts.append(part)
            unary_parts.append(np.take_along_axis(tc, part, axis=1))
        cand = np.concatenate(cand_parts, axis=0)                     # (L, m) actor frames
        L = b - a
        # candidate weights: actor frames, then the fallback (column m)
        fb = np.stack([np.asarray(fallback.get(viseme(p), rest), float) for p in dub_l[a:b]])
        W = np.concatenate([Am[cand], fb[:, None, cols]], axis=1)       # (L, m+1, c)
        Nx = np.concatenate([Am[succ[cand]], fb[:, None, cols]], axis=1)  # natural successors
        V = Nx - W
        ids = np.concatenate([cand, np.full((L, 1), -1)], axis=1)
        # the fallback shape stands in only for visemes the actor never shows in the shot
        never = np.array([viseme(p) not in actor_visemes for p in dub_l[a:b]])
        unary = np.concatenate([np.concatenate(unary_parts, axis=0),
                                np.where(never & use_phones, costs.fallback, np.inf)[:, None]], axis=1)
        C = unary[0].copy()
        back = np.zeros((L, m + 1), dtype=np.int64)
        for t in range(1, L):
            J = _join(ids[t - 1], ids[t], W[t - 1], W[t], Nx[t - 1], V[t - 1], V[t], costs)
            tot = C[:, None] + J
            back[t] = np.argmin(tot, axis=0)
            C = tot[back[t], np.arange(m + 1)] + unary[t]
        path = np.zeros(L, dtype=np.int64)
        path[-1] = int(np.argmin(C))
        for t in range(L - 1, 0, -1):
            path[t - 1] = back[t, path[t]]
        chosen = ids[np.arange(L), path]
        total_target += float(unary[np.arange(L), path].sum())
        total_join += float(C[path[-1]] - unary[np.arange(L), path].sum())
        indices[a:b] = chosen
        for t in range(L):
            weights[a + t] = A[chosen[t]] if chosen[t] >= 0 else np.where(np.isin(np.arange(k), cols), fb[t], rest)
        natural[a + 1:b] = (chosen[1:] >= 0) & (chosen[1:] == succ[np.maximum(chosen[:-1], 0)]) & (chosen[:-1] >= 0)
    return UnitSelection(indices, weights, natural, ~speech, total_target, total_join)


def _join(ia, ib, Wa, Wb, Na, Va, Vb, costs: SelectionCosts) -> np.ndarray:
    """Join cost matrix (m_a, m_b) from the candidates at t-1 to those at t."""
    d = ib[None, :] - ia[:, None]
    actor = (ia[:, None] >= 0) & (ib[None, :] >= 0)
    pos = np.sqrt(((Wb[None, :, :] - Na[:, None, :]) ** 2).sum(axis=2))
    vel = np.sqrt(((Vb[None, :, :] - Va[:, None, :]) ** 2).sum(axis=2))
    jump = costs.jump + costs.weights * pos + costs.velocity * vel
    both_virtual = (ia[:, None] < 0) & (ib[None, :] < 0)
    out = np.where(both_virtual, costs.weights * pos, jump)
    out = np.where(actor & (d == 0), costs.hold, out)
    out = np.where(actor & (d == 2), costs.skip, out)
    return np.where(actor & (d == 1), 0.0, out)


def fallback_weights(rest: np.ndarray, table: Mapping[str, Mapping[str, float]] | None = None, *,
                     names: Sequence[str] = ARKIT_NAMES, scale: float = 1.0) -> dict[str, np.ndarray]:
    """The fallback shape of every viseme class on a given rest pose.

    Parameters
    ----------
    rest : ndarray, shape (k,)
        The actor's rest weights.
    table : mapping, optional
        Viseme class -> {weight name: deviation from rest} (default :data:`VISEME_TABLE`);
        classes missing from it take their :data:`VISEME_NEAREST` class.
    names : sequence of str
        Column names of ``rest``.
    scale : float
        Factor on the deviations (the actor's range against the measured speakers').

    Returns
    -------
    dict of str to ndarray (k,)
        Clipped to [0, 1]; :data:`SILENCE` is the rest pose.

    Examples
    --------
    >>> fb = fallback_weights(np.zeros(52), {"A": {"jawOpen": 0.3}, "PBM": {}})
    >>> float(fb["A"][ARKIT_NAMES.index("jawOpen")]), float(fb["O"].sum())
    (0.3, 0.0)
    """
    table = VISEME_TABLE if table is None else table
    names = list(names)
    rest = np.asarray(rest, dtype=np.float64)
    out = {SILENCE: rest.copy()}
    for cls in set(VISEMES.values()) - {SILENCE}:
        key = cls
        seen = set()
        while key not in table and key in VISEME_NEAREST and key not in seen:
            seen.add(key)
            key = VISEME_NEAREST[key]
        w = rest.copy()
        for name, dv in table.get(key, {}).items():
            if name in names:
                w[names.index(name)] += scale * float(dv)
        out[cls] = np.clip(w, 0.0, 1.0)
    return out


def speech_mask(labels: Sequence[str], fps: float, *, min_silence_s: float = 0.2, lead_frames: int = 1) -> np.ndarray:
    """Dub frames that move: the spoken ones, pauses shorter than ``min_silence_s``, and
    ``lead_frames`` on each side of speech (the lips move before the voice starts and after it ends).

    Examples
    --------
    >>> speech_mask(["SIL"] * 8 + ["AA", "SIL", "AA"] + ["SIL"] * 8, 25.0, lead_frames=1).astype(int).tolist()
    [0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0]
    """
    spoken = np.asarray(labels, dtype=str) != SILENCE
    out = spoken.copy()
    f = out.size
    gap = int(round(min_silence_s * fps))
    for a, b in _runs(~spoken):
        if a > 0 and b < f and b - a < gap:
            out[a:b] = True
    grown = out.copy()
    for s in range(1, max(int(lead_frames), 0) + 1):
        grown[:-s] |= out[s:]
        grown[s:] |= out[:-s]
    return grown


def blend_joins(weights: np.ndarray, natural: np.ndarray, silent: np.ndarray, *, sigma: float = 1.0,
                rest: np.ndarray | None = None) -> np.ndarray:
    """Soften the joins of a selection: Gaussian-smoothed weights near joins, the original elsewhere.

    A join is a frame that does not continue the previous one as the actor did,
    and the edge of a silence. Frames more than about ``3 sigma`` from a join
    keep their weights exactly (the actor's own motion); silent frames are
    ``rest`` exactly (when given), except the one next to speech, which is
    softened too.

    Examples
    --------
    >>> w = np.zeros((9, 1)); w[5:] = 1.0
    >>> nat = np.ones(9, bool); nat[5] = False
    >>> out = blend_joins(w, nat, np.zeros(9, bool))
    >>> float(out[0, 0]), 0.0 < float(out[5, 0]) < 1.0, float(out[9 - 1, 0])
    (0.0, True, 1.0)
    """
    from scipy.ndimage import gaussian_filter1d

    w = np.asarray(weights, dtype=np.float64)
    f = len(w)
    silent = np.asarray(silent, bool)
    if rest is not None:
        w = w.copy()
        w[silent] = np.asarray(rest, float)
    t = np.arange(f)
    joins = t[1:][(~np.asarray(natural, bool)[1:] & ~silent[1:] & ~silent[:-1]) | (silent[1:] != silent[:-1])]
    out = w.copy()
    if joins.size and sigma > 0:
        smooth = gaussian_filter1d(w, sigma, axis=0, mode="nearest")
        dist = np.min(np.abs(t[:, None] - (joins[None, :] - 0.5)), axis=1)
        alpha = np.where(dist <= 3 * sigma, np.exp(-0.5 * (dist / sigma) ** 2), 0.0)[:, None]
        out = (1 - alpha) * w + alpha * smooth
    if rest is not None:
        edge = np.zeros(f, bool)
        edge[1:] |= ~silent[:-1]
        edge[:-1] |= ~silent[1:]
        out[silent & ~edge] = np.asarray(rest, float)
    return out


@dataclass(frozen=True)
class AudioDrive:
    """The audio-driven weights of a dub and how they were chosen.

    Attributes
    ----------
    weights : ndarray, shape (f, k)
        Weights on the dub frames (the target timeline), in [0, 1].
    selection : UnitSelection
    dub_labels : ndarray of str, shape (f,)
    """

    weights: np.ndarray
    selection: UnitSelection
    dub_labels: np.ndarray


def drive_from_audio(dub_labels: Sequence[str], actor_labels: Sequence[str], actor_weights: np.ndarray, *,
                     fps: float, dub_loudness: np.ndarray | None = None, actor_loudness: np.ndarray | None = None,
                     actor_valid: np.ndarray | None = None, rest: np.ndarray | None = None,
                     dub_acoustic: np.ndarray | None = None, actor_acoustic: np.ndarray | None = None,
                     use_phones: bool = True, dub_speech: np.ndarray | None = None,
                     costs: SelectionCosts = SelectionCosts(), fallback_scale: float = 1.0,
                     jaw_strength: float = 0.7, jaw_loudness: float = 0.5, edge_lead_s: float = EDGE_LEAD_S,
                     edge_lag_s: float = EDGE_LAG_S,
                     edge_open: float = EDGE_OPEN) -> AudioDrive:
    """Mouth weights for a dub from the actor's own frames (unit selection, jaw from loudness, still silences).

    Parameters
    ----------
    dub_labels, actor_labels : sequence of str
        Phones per frame (:func:`frame_phones`) of the dub (on the target
        timeline) and of the actor's shot.
    actor_weights : ndarray, shape (n, k)
    fps : float
        Frame rate of both (the target's).
    dub_loudness, actor_loudness : ndarray, optional
        :func:`loudness` per frame of the dub and of the actor's audio; with
        both, the jaw follows the dub's loudness (:func:`follow_loudness`).
    actor_valid, rest, dub_acoustic, actor_acoustic, use_phones, costs
        As :func:`select_units`.
    dub_speech : ndarray of bool, optional
        Dub frames that move (default :func:`speech_mask` of ``dub_labels``).
    fallback_scale : float
        Factor on the fallback viseme deviations.
    jaw_strength : float
        See :func:`follow_loudness`.
    jaw_loudness : float
        ``amount`` of :func:`jaw_from_loudness` (with both loudnesses), which ranks the
        dub frames by the :func:`syllable_envelope` of ``dub_loudness``. 0.5 was chosen on
        the GRID pair (0.25, 0.5, 0.75; docs/benchmarks.md) and reported on the 512x512 pair.
    edge_lead_s, edge_lag_s : float
        The utterance edges of the silences (:func:`~vdub_studio.synthesis.mouth_edges.edge_ramp`):
        the mouth ramps open in the last ``edge_lead_s`` before speech and closes in the
        first ``edge_lag_s`` after it; the rest of a silence is the rest pose exactly.
    edge_open : float
        ``open_amount`` of :func:`~vdub_studio.synthesis.mouth_edges.ramp_edges`: how far the
        onset ramps toward the actor's speech-ready pose (the median mouth of the actor's
        speaking frames) rather than the first spoken pose.

    Returns
    -------
    AudioDrive
    """
    A = np.asarray(actor_weights, dtype=np.float64)
    valid = np.isfinite(A).all(axis=1) & (True if actor_valid is None else np.asarray(actor_valid, bool))
    if rest is None:
        cols = np.asarray(MOUTH_COLUMNS[:A.shape[1]] if A.shape[1] == len(ARKIT_NAMES) else range(A.shape[1]))
        good = np.flatnonzero(valid)
        rest = A[good[np.argmin(np.linalg.norm(A[good][:, cols], axis=1))]]
    fb = fallback_weights(rest, scale=fallback_scale) if A.shape[1] == len(ARKIT_NAMES) else None
    sel = select_units(dub_labels, actor_labels, A, actor_valid=valid, rest=rest, fallback=fb, costs=costs,
                       dub_acoustic=dub_acoustic, actor_acoustic=actor_acoustic, use_phones=use_phones,
                       dub_speech=speech_mask(dub_labels, fps) if dub_speech is None else dub_speech,
                       columns=MOUTH_COLUMNS if A.shape[1] == len(ARKIT_NAMES) else range(A.shape[1]))
    w = sel.weights
    if dub_loudness is not None and actor_loudness is not None and A.shape[1] == len(ARKIT_NAMES):
        src = np.where(sel.indices >= 0, np.asarray(actor_loudness, float)[np.maximum(sel.indices, 0)], np.nan)
        w = follow_loudness(w, dub_loudness, src, rest=rest, strength=jaw_strength)
        w = jaw_from_loudness(w, syllable_envelope(dub_loudness, fps), ~sel.silent, A[valid, _JAW],
                              amount=jaw_loudness)
    if not (edge_lead_s > 0 or edge_lag_s > 0):
        w = blend_joins(w, sel.natural, sel.silent, rest=rest)
        return AudioDrive(np.clip(w, 0.0, 1.0), sel, np.asarray(dub_labels, dtype=str))
    onset, offset = edge_ramp(sel.silent, fps, lead_s=edge_lead_s, lag_s=edge_lag_s)
    ready = None
    if edge_open:
        act = np.asarray(actor_labels, dtype=str)
        speaking = valid & (act != SILENCE)
        ready = np.median(A[speaking if speaking.any() else valid], axis=0)
    mouth = MOUTH_COLUMNS if A.shape[1] == len(ARKIT_NAMES) else None
    w = ramp_edges(w, sel.silent, rest, onset, offset, ready=ready, open_amount=edge_open, columns=mouth)
    edge = (onset > 0) | (offset > 0)
    still = sel.silent & ~edge
    w = blend_joins(w, sel.natural | edge, still, rest=rest)
    w[still] = rest      # the middle of a silence does not move, not even beside its edges
    return AudioDrive(np.clip(w, 0.0, 1.0), sel, np.asarray(dub_labels, dtype=str))
