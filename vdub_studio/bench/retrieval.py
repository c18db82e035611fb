"""Benchmark ``retrieval``: the exact solver against the hyper-heuristic and dense DP.

Real performances: the mouth geometry of the test clips (tracked with
:func:`vdub_studio.capture.track_clip`) in the canonical frame. The target
(candidates) is built from the KatieHill clip and GRID ``bbaf2n`` (speaker A)
and ``swwp2s`` (speaker B); the source (synthesised mouth) from the
Ocasio-Cortez clip and GRID ``pwij3p`` (speaker B, another sentence). Each clip is mean-centred (removing the
identity offset, as the synthesised mouth is the actor's own geometry), and the
clips are cycled forward, reversed and resampled to 0.8x and 1.25x speed until
``n = f`` frames are reached, so the lengths are real talking motion, not repeats
of identical frames alone.

Figures per ``f`` in (250, 500, 1000, 2250): energy and seconds of the exact
solver, of the hyper-heuristic and (``f <= 1000``) of dense NumPy DP side by side
(above 1000, dense DP is timed on 24 and 48 frames and extrapolated),
whether the exact energy equals the brute-force optimum (``f <= 500``) and is not
above the heuristic's, the repeat / advance / jump fractions of the optimum and
the time of a local re-solve after an edit of 5 frames.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from vdub_studio.core.errors import MediaError
from vdub_studio.core.progress import Progress, null_progress

TARGET_CLIPS = ("sadtalker_WDA_KatieHill_000.mp4", "grid_bbaf2n.mpg", "grid_id2_vcd_swwp2s.mpg")
SOURCE_CLIPS = ("sadtalker_WDA_AlexandriaOcasioCortez_000.mp4", "grid_pwij3p.mpg")
SIZES = (250, 500, 1000, 2250)


def _clip_geometry(path: Path, region: np.ndarray, progress: Progress) -> np.ndarray:
    from vdub_studio.capture import track_clip

    if not path.exists():
        raise MediaError(f"benchmark clip {path} is missing.")
    track = track_clip(path, progress=progress)
    geo = np.asarray(track.canonical[track.valid][:, region], dtype=np.float64)
    return geo - geo.mean(axis=0)


def _resample(geo: np.ndarray, speed: float) -> np.ndarray:
    f = geo.shape[0]
    t = np.arange(0.0, f - 1, speed)
    lo = np.floor(t).astype(int)
    hi = np.minimum(lo + 1, f - 1)
    a = (t - lo)[:, None, None]
    return (1 - a) * geo[lo] + a * geo[hi]


def _variants(clips: list[np.ndarray]) -> list[np.ndarray]:
    out = []
    for speed in (1.0, 0.8, 1.25):
        for g in clips:
            r = _resample(g, speed) if speed != 1.0 else g
            out.extend([r, r[::-1]])
    return out


def build_sequence(clips: list[np.ndarray], length: int) -> np.ndarray:
    """Cycle the clips' variants (forward, reversed, resampled) to ``length`` frames."""
    parts, total = [], 0
    variants = _variants(clips)
    k = 0
    while total < length:
        v = variants[k % len(variants)]
        parts.append(v)
        total += v.shape[0]
        k += 1
    return np.concatenate(parts)[:length]


def load_performances(testdata: Path, progress: Progress | None = None) -> tuple[list, list]:
    """Mean-centred canonical mouth geometry (f, m, 3) of the target and source clips."""
    from vdub_studio.capture import canonical_mesh
    from vdub_studio.synthesis.retrieval import mouth_region_indices

    progress = progress or null_progress()
    region = mouth_region_indices(canonical_mesh().vertices)
    names = TARGET_CLIPS + SOURCE_CLIPS
    geos = []
    for i, name in enumerate(names):
        geos.append(_clip_geometry(Path(testdata) / "video" / name,
                                   region, progress.sub(i / len(names), (i + 1) / len(names))))
    return geos[: len(TARGET_CLIPS)], geos[len(TARGET_CLIPS):]


def _edit(P_S: np.ndarray, t0: int, t1: int) -> np.ndarray:
    """An edit of ``P_S[t0:t1]``: those frames replaced by frames from elsewhere in the shot."""
    out = P_S.copy()
    src = (t0 + P_S.shape[0] // 2) % max(1, P_S.shape[0] - (t1 - t0))
    out[t0:t1] = P_S[src: src + (t1 - t0)]
    return out


def _dense_estimate(P_T: np.ndarray, P_S: np.ndarray, steps: int = 24) -> float:
    """Seconds dense DP would take on all of ``P_S``: setup plus per-frame cost, measured
    as the difference of runs on ``steps`` and ``2 * steps`` frames."""
    from vdub_studio.synthesis.retrieval import solve_dense

    short = solve_dense(P_T, P_S[:steps]).seconds
    long = solve_dense(P_T, P_S[: 2 * steps]).seconds
    per_frame = max(long - short, 0.0) / steps
    return short + per_frame * (P_S.shape[0] - steps)


def _local_resolve_ms(P_T: np.ndarray, P_S: np.ndarray, exact, edits: int = 5) -> list[float]:
    from vdub_studio.synthesis.retrieval import resolve_window

    f = P_S.shape[0]
    times = []
    for e in range(edits):
        t0 = int((e + 0.5) * f / edits)
        t1 = min(f, t0 + 5)
        start = time.perf_counter()
        resolve_window(P_T, _edit(P_S, t0, t1), exact, t0, t1)
        times.append(1e3 * (time.perf_counter() - start))
    return times


def calibrate(targets, sources, f: int = 500, units=(10.0, 30.0, 50.0, 100.0, 300.0, 1000.0)) -> list[dict]:
    """Repeat / advance / jump fractions of the optimum against the feature unit.

    ``motion_unit`` is the target's median frame-to-frame motion in feature units;
    the last row is the raw geometry in centimetres for comparison (the freeze trap).
    """
    from vdub_studio.synthesis.retrieval import mouth_features, solve_retrieval

    T, S = build_sequence(targets, f), build_sequence(sources, f)
    rows = []
    for unit in units:
        pca = mouth_features(T, motion_unit=unit)
        r = solve_retrieval(pca.features, pca.project(S))
        rows.append({"motion_unit": unit, "repeat_fraction": r.repeat_fraction,
                     "advance_fraction": r.advance_fraction, "jump_fraction": r.jump_fraction,
                     "distinct_frames": int(len(np.unique(r.indices)))})
    pca = mouth_features(T)
    raw = solve_retrieval(pca.features / pca.scale, pca.project(S) / pca.scale)
    rows.append({"motion_unit": "raw cm", "repeat_fraction": raw.repeat_fraction,
                 "advance_fraction": raw.advance_fraction, "jump_fraction": raw.jump_fraction,
                 "distinct_frames": int(len(np.unique(raw.indices)))})
    return rows


def run(*, testdata: Path, progress: Progress | None = None, sizes=SIZES) -> dict:
    """Run the benchmark (see the module docstring); returns JSON-ready figures."""
    from vdub_studio.synthesis.retrieval import (
        mouth_features,
        solve_dense,
        solve_hyperheuristic,
        solve_retrieval,
    )
    from vdub_studio.synthesis.retrieval import _dp

    progress = progress or null_progress()
    targets, sources = load_performances(Path(testdata), progress.sub(0.0, 0.1, "tracking the clips"))
    # compile (or load) the numba kernels outside the timings
    warm = np.random.default_rng(0).normal(size=(40, 3)) * 100
    solve_retrieval(warm, warm[::-1])
    rows = []
    result: dict = {"backend": "numba" if _dp.HAVE_NUMBA else "numpy",
                    "target_clips": list(TARGET_CLIPS), "source_clips": list(SOURCE_CLIPS)}
    equal_all, le_all = True, True
    total = float(sum(s * s for s in sizes))
    done = 0.0
    for f in sizes:
        sub = progress.sub(0.1 + 0.9 * done / total, 0.1 + 0.9 * (done + f * f) / total, f"f = {f}")
        done += f * f
        pca = mouth_features(build_sequence(targets, f))
        P_T, P_S = pca.features, pca.project(build_sequence(sources, f))
        exact = solve_retrieval(P_T, P_S, progress=sub.sub(0.0, 0.4))
        heur = solve_hyperheuristic(P_T, P_S, seed=0, progress=sub.sub(0.4, 0.7))
        row = {
            "f": f, "n": f, "k": pca.n_components, "explained_variance": pca.explained_total,
            "exact_energy": exact.energy, "exact_seconds": exact.seconds,
            "heuristic_energy": heur.energy, "heuristic_seconds": heur.seconds,
            "heuristic_excess": heur.energy / exact.energy - 1.0,
            "exact_energy_le_heuristic": bool(exact.energy <= heur.energy * (1 + 1e-12)),
            "repeat_fraction": exact.repeat_fraction, "advance_fraction": exact.advance_fraction,
            "jump_fraction": exact.jump_fraction,
            "heuristic_repeat_fraction": heur.repeat_fraction,
            "heuristic_jump_fraction": heur.jump_fraction,
            "energy_terms": {"b": float(exact.d_b.sum()), "m": float(exact.d_m.sum()),
                             "f": float(exact.d_f.sum())},
        }
        le_all &= row["exact_energy_le_heuristic"]
        if f <= 1000:
            dense = solve_dense(P_T, P_S, progress=sub.sub(0.7, 0.95))
            row["dense_seconds"] = dense.seconds
            row["dense_energy"] = dense.energy
            row["dense_over_exact_time"] = dense.seconds / exact.seconds
            if f <= 500:
                row["exact_equals_bruteforce"] = bool(
                    abs(exact.energy - dense.energy) <= 1e-9 * abs(dense.energy))
                equal_all &= row["exact_equals_bruteforce"]
        else:
            est = _dense_estimate(P_T, P_S)
            row["dense_seconds_estimate"] = est
            row["dense_over_exact_time_estimate"] = est / exact.seconds
        if f == max(sizes):
            ms = _local_resolve_ms(P_T, P_S, exact)
            row["local_resolve_ms"] = float(np.median(ms))
            row["local_resolve_ms_max"] = float(np.max(ms))
        rows.append(row)
        sub.update(1.0, None)
    result["calibration"] = calibrate(targets, sources)
    last = rows[-1]
    F = last["f"]
    result.update({
        f"exact_seconds_{F}": last["exact_seconds"],
        f"heuristic_seconds_{F}": last["heuristic_seconds"],
        "exact_equals_bruteforce": equal_all,
        "exact_energy_le_heuristic": le_all,
        "local_resolve_ms": last["local_resolve_ms"],
        "local_resolve_ms_max": last["local_resolve_ms_max"],
        "repeat_fraction": last["repeat_fraction"],
        "advance_fraction": last["advance_fraction"],
        "jump_fraction": last["jump_fraction"],
        f"dense_seconds_{F}_estimate": last.get("dense_seconds_estimate", last.get("dense_seconds")),
        "per_size": rows,
    })
    return result
