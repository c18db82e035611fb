"""What the stem's acoustics carry of the dubber's mouth opening: a measured bound for ``bench audio-driven``.

An audio-driven mouth can follow the dubber's real opening only as far as the
stem's sound tells it. This module estimates how far, on the dubber's own
recording, with a map that is given every advantage the product does not have:

- the frame features of the stem (:func:`stem_features`: 13 MFCCs, the
  loudness, F1, F2 and voicing, from Praat through praat-parselmouth);
- a ridge regression from them, with a context of neighbouring frames
  (:func:`with_context`), *trained on the hidden dubber's own tracked opening*:
  speaker dependent, on the very recording it is tested on;
- held out by contiguous blocks (:func:`held_out_correlation`), with the ridge
  penalty that does best on the held-out frames chosen afterwards.

The figure is therefore optimistic (an oracle of the speaker, not a product),
and a low value says the stem does not carry the opening frame by frame; it is
an estimate from one short shot, not a proof. docs/benchmarks.md
(audio-driven section) reports it beside ``open_corr_audio``.
"""

from __future__ import annotations

import numpy as np

#: Ridge penalties tried (on z-scored features).
LAMBDAS: tuple[float, ...] = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0, 10000.0)

#: Contexts tried, as (past frames, future frames); those with no future frame are causal.
CONTEXTS: tuple[tuple[int, int], ...] = ((0, 0), (4, 0), (8, 0), (2, 2), (4, 4))

#: Contiguous blocks of the held-out test (each fit sees 4/5 of the shot).
BLOCKS = 5

#: Column of :func:`stem_features` that holds the syllable envelope of the loudness.
ENVELOPE_COLUMN = 14


def stem_features(samples: np.ndarray, rate: int, n_frames: int, fps: float) -> np.ndarray:
    """Acoustic features of a recording per video frame, z-scored, shape (n_frames, 18).

    Columns: MFCC c0-c12 (Praat, 25 ms windows every 10 ms, averaged over
    the frame), the loudness (:func:`~vdub_studio.synthesis.stem_acoustics.loudness`)
    and its syllable envelope, F1 and F2 (Burg, five formants below 5.5 kHz;
    0 where undefined) and voicing (1 where Praat finds a pitch).

    Parameters
    ----------
    samples : ndarray, shape (m,)
        Mono audio; sample 0 is the start of frame 0.
    rate : int
    n_frames : int
    fps : float

    Returns
    -------
    ndarray, shape (n_frames, 18)
    """
    import parselmouth

    from vdub_studio.synthesis.stem_acoustics import loudness, syllable_envelope

    x = np.asarray(samples, dtype=np.float64).reshape(-1)
    snd = parselmouth.Sound(x, sampling_frequency=float(rate))
    mfcc = snd.to_mfcc(number_of_coefficients=12, window_length=0.025, time_step=0.01)
    m = mfcc.to_array().T
    mt = np.array([mfcc.get_time_from_frame_number(i + 1) for i in range(m.shape[0])])
    idx = np.clip(np.floor(mt * fps).astype(np.int64), 0, max(n_frames - 1, 0))
    cnt = np.bincount(idx, minlength=n_frames)[:n_frames]
    cep = np.stack([np.bincount(idx, weights=m[:, c], minlength=n_frames)[:n_frames] for c in range(m.shape[1])],
                   axis=1)
    have = cnt > 0
    cep[have] /= cnt[have, None]
    if have.any():
        cep[~have] = cep[have].mean(axis=0)
    centres = (np.arange(n_frames) + 0.5) / float(fps)
    formant = snd.to_formant_burg(time_step=0.01, max_number_of_formants=5, maximum_formant=5500.0)
    f1 = np.array([formant.get_value_at_time(1, t) for t in centres], dtype=np.float64)
    f2 = np.array([formant.get_value_at_time(2, t) for t in centres], dtype=np.float64)
    pitch = snd.to_pitch(time_step=0.01)
    voiced = np.array([np.isfinite(pitch.get_value_at_time(t)) for t in centres], dtype=np.float64)
    loud = loudness(x, int(rate), n_frames, fps)
    cols = np.column_stack([cep, loud, syllable_envelope(loud, fps), np.nan_to_num(f1 / 1000.0),
                            np.nan_to_num(f2 / 1000.0), voiced])
    sd = cols.std(axis=0)
    return (cols - cols.mean(axis=0)) / np.where(sd > 1e-9, sd, 1.0)


def with_context(features: np.ndarray, past: int, future: int) -> np.ndarray:
    """The features of frames ``t - past`` ... ``t + future`` side by side (the ends repeated).

    ``future = 0`` is causal: frame ``t`` sees only itself and the past.

    Examples
    --------
    >>> with_context(np.arange(4.0)[:, None], 1, 0).tolist()
    [[0.0, 0.0], [0.0, 1.0], [1.0, 2.0], [2.0, 3.0]]
    """
    x = np.asarray(features, dtype=np.float64)
    n = len(x)
    idx = np.clip(np.arange(n)[:, None] + np.arange(-int(past), int(future) + 1)[None, :], 0, max(n - 1, 0))
    return x[idx].reshape(n, -1)


def held_out_correlation(features: np.ndarray, target: np.ndarray, *, blocks: int = 5,
                         lambdas: tuple[float, ...] = LAMBDAS) -> tuple[float, float]:
    """Best held-out correlation of a ridge map from ``features`` to ``target``, and its penalty.

    The frames are cut into ``blocks`` contiguous blocks; each block is
    predicted by a ridge regression (with an intercept) fitted on the others,
    and the held-out predictions of all blocks are correlated with the target.
    Frames whose target is not finite are left out. The penalty is the one of
    ``lambdas`` with the best held-out correlation (chosen after the fact:
    optimistic).

    Returns
    -------
    (float, float)
        The correlation (NaN with fewer than ``3 * blocks`` usable frames) and the penalty.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x = rng.normal(size=(100, 3)); y = x[:, 0] + 0.1 * rng.normal(size=100)
    >>> r, lam = held_out_correlation(x, y)
    >>> bool(r > 0.95)
    True
    """
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(target, dtype=np.float64)
    ok = np.isfinite(y) & np.isfinite(x).all(axis=1)
    x, y = x[ok], y[ok]
    n = len(y)
    if n < 3 * blocks:
        return float("nan"), float("nan")
    xb = np.column_stack([x, np.ones(n)])
    penalty = np.eye(xb.shape[1])
    penalty[-1, -1] = 0.0                                   # the intercept is not penalised
    parts = np.array_split(np.arange(n), blocks)
    best = (-np.inf, float("nan"))
    for lam in lambdas:
        pred = np.empty(n)
        for test in parts:
            train = np.setdiff1d(np.arange(n), test)
            a, b = xb[train], y[train]
            w = np.linalg.solve(a.T @ a + lam * penalty, a.T @ b)
            pred[test] = xb[test] @ w
        if pred.std() > 1e-12 and y.std() > 1e-12:
            r = float(np.corrcoef(pred, y)[0, 1])
            if r > best[0]:
                best = (r, float(lam))
    return (best if np.isfinite(best[0]) else (float("nan"), float("nan")))


def opening_bounds(samples: np.ndarray, rate: int, opening: np.ndarray, fps: float) -> dict:
    """The bound figures of one pair: what the stem carries of the dubber's tracked ``opening``.

    Parameters
    ----------
    samples : ndarray
        The stem (sample 0 at frame 0 of ``opening``).
    rate : int
    opening : ndarray, shape (f,)
        The dubber's tracked inner-lip gap per frame (NaN where untracked).
    fps : float

    Returns
    -------
    dict
        ``open_corr_envelope``: the stem's syllable envelope (what the audio-driven
        jaw is ranked by) against the opening; ``open_corr_acoustic_bound``: the best
        :func:`held_out_correlation` over :data:`CONTEXTS` (:data:`BLOCKS` blocks),
        with its context as ``acoustic_bound_context`` ([past, future]);
        ``open_corr_acoustic_bound_causal``: the best over the causal contexts.
    """
    from vdub_studio.pipeline.metrics import correlation

    y = np.asarray(opening, dtype=np.float64)
    feats = stem_features(samples, rate, len(y), fps)
    env = feats[:, ENVELOPE_COLUMN]
    got = {ctx: held_out_correlation(with_context(feats, *ctx), y, blocks=BLOCKS)[0] for ctx in CONTEXTS}
    got = {k: v for k, v in got.items() if np.isfinite(v)}
    best = max(got, key=got.get) if got else None
    causal = [v for (past, future), v in got.items() if future == 0]
    return {"open_corr_envelope": correlation(env, y),
            "open_corr_acoustic_bound": got[best] if best else float("nan"),
            "acoustic_bound_context": list(best) if best else None,
            "open_corr_acoustic_bound_causal": max(causal) if causal else float("nan")}
