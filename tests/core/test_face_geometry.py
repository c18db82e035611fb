"""The face-geometry module: its tables, its measures, and that nobody else defines landmark tables."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from vdub_studio.core import face_geometry as fg

PACKAGE = Path(fg.__file__).resolve().parents[1]
#: Layers allowed to name landmarks: the geometry itself and the capture that produces the mesh.
OWNERS = ("core", "capture")
KNOWN = set(fg.LIP_INDICES) | set(fg.NOSE_TIP) | set(fg.EYE_CORNERS) | set(fg.JAW_CONTOUR) | set(fg.JAW_ANCHOR)


def test_tables_are_consistent():
    assert len(fg.LIP_INDICES) == 40 and len(fg.INNER_LIPS) == 20
    assert set(fg.INNER_LIPS) == set(fg.INNER_UPPER) | set(fg.INNER_LOWER)
    assert fg.INNER_LIPS[:11] == fg.INNER_UPPER and fg.INNER_LIPS[11:] == fg.INNER_LOWER[-2:0:-1]
    for up, lo in fg.GAP_PAIRS:
        assert up in fg.INNER_UPPER and lo in fg.INNER_LOWER
    assert fg.MOUTH_CORNERS == (61, 291) and fg.INNER_CORNERS == (78, 308) and fg.MOUTH_CENTRE == (13, 14)
    assert not set(fg.UPPER_LIP) & set(fg.LOWER_LIP)
    every = fg.LIP_INDICES + fg.NOSE_TIP + fg.EYE_CORNERS + fg.JAW_CONTOUR + fg.JAW_ANCHOR
    assert max(every) < fg.N_VERTICES


def test_gap_is_signed_scale_free_and_linear():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(4, 468, 3))
    g = fg.inner_lip_gap(v)
    np.testing.assert_allclose(fg.inner_lip_gap(v * 2.5), g)
    np.testing.assert_allclose(fg.inner_lip_gap(v, normalise=False), (fg.gap_operator() * v).sum(axis=(1, 2)))
    flipped = v.copy()
    for a, b in fg.GAP_PAIRS:
        flipped[:, [a, b]] = v[:, [b, a]]
    np.testing.assert_allclose(fg.inner_lip_gap(flipped), -g)       # lower lip above the upper: negative
    # pixel landmarks (y down) measure the same with up=(0, -1, 0)
    px = v * np.array([1.0, -1.0, 1.0])
    np.testing.assert_allclose(fg.inner_lip_gap(px, up=(0, -1, 0)), g)
    # moving the lower lip in depth or sideways does not open the mouth
    moved = v.copy()
    moved[:, list(fg.LOWER_LIP), 0] += 0.3
    moved[:, list(fg.LOWER_LIP), 2] -= 0.4
    np.testing.assert_allclose(fg.inner_lip_gap(moved), g)
    with pytest.raises(ValueError, match="shape"):
        fg.inner_lip_gap(np.zeros((10, 3)))


def test_mouth_width_takes_mesh_or_pixels():
    v = np.zeros((2, 468, 3))
    v[:, 291] = [[3.0, 4.0, 12.0], [6.0, 8.0, 0.0]]
    np.testing.assert_allclose(fg.mouth_width(v), [13.0, 10.0])
    np.testing.assert_allclose(fg.mouth_width(v[..., :2]), [5.0, 10.0])


def test_closed_threshold_is_never_below_the_exact_one():
    assert fg.closed_threshold(np.full(50, np.nan)) == fg.CLOSED_RATIO
    assert fg.closed_threshold(np.zeros(50)) == fg.CLOSED_RATIO       # a mouth that never opens
    assert fg.closed_threshold(np.r_[np.zeros(10), np.full(90, 2.0)]) == 0.08   # the ceiling
    assert fg.CLOSED_RATIO < fg.TRACKED_CLOSED_RATIO


def _track(canonical, valid):
    from vdub_studio.core.performance import ARKIT_NAMES, FaceTrack

    f = len(canonical)
    lm = np.zeros((f, 478, 3), np.float32)
    lm[:, :468] = canonical
    return FaceTrack(fps=25.0, width=64, height=64, landmarks=lm, raw_landmarks=lm,
                     blendshapes=np.zeros((f, len(ARKIT_NAMES)), np.float32),
                     transforms=np.tile(np.eye(4, dtype=np.float32), (f, 1, 1)), valid=valid,
                     interpolated=np.zeros(f, bool), confidence=valid.astype(np.float32),
                     canonical=canonical, rotation=np.tile(np.eye(3, dtype=np.float32), (f, 1, 1)),
                     scale=np.ones(f, np.float32), translation=np.zeros((f, 3), np.float32),
                     face_count=valid.astype(np.int16))


def test_track_measures_are_nan_without_a_face():
    c = np.random.default_rng(0).normal(size=(3, 468, 3)).astype(np.float32)
    tr = _track(c, np.array([True, False, True]))
    g, w = fg.track_lip_gap(tr), fg.track_mouth_width(tr)
    assert np.isnan(g[1]) and np.isnan(w[1])
    np.testing.assert_allclose(g[[0, 2]], fg.inner_lip_gap(c[[0, 2]]), rtol=1e-6)
    np.testing.assert_allclose(w[[0, 2]], fg.mouth_width(c[[0, 2]]), rtol=1e-6)
    assert not fg.is_closed(g, threshold=1e9)[1]            # no face: never closed, whatever the threshold


def _is_index_table(node: ast.AST) -> bool:
    """An int literal collection of distinct mesh indices, most of them landmarks the geometry module names."""
    if not isinstance(node, ast.Tuple | ast.List | ast.Set) or len(node.elts) < 2:
        return False
    values = []
    for e in node.elts:
        values.extend(e.elts if isinstance(e, ast.Tuple) else [e])     # a table of pairs counts too
    if not all(isinstance(e, ast.Constant) and type(e.value) is int for e in values):
        return False
    ints = [e.value for e in values]
    return (len(ints) >= 2 and len(set(ints)) == len(ints) and max(ints) >= 13 and all(0 <= i < fg.N_VERTICES for i in ints)
            and sum(i in KNOWN for i in ints) >= 0.5 * len(ints))


def _offenders(root: Path) -> list[str]:
    """``file:line`` of every landmark table outside the owners: a name bound to one, or an
    array indexed by one (``landmarks[t, [33, 263]]``) or by a bare landmark number (``v[78, 0]``)."""
    out: list[str] = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root)
        if rel.parts[0] in OWNERS:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Assign | ast.AnnAssign) and node.value is not None and _is_index_table(node.value):
                out.append(f"{rel.as_posix()}:{node.lineno}")
            elif isinstance(node, ast.Subscript):
                idx = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
                if any(_is_index_table(e) or (isinstance(e, ast.Constant) and type(e.value) is int
                                              and e.value >= 13 and e.value in KNOWN) for e in idx):
                    out.append(f"{rel.as_posix()}:{node.lineno}")
    return sorted(set(out), key=out.index)


def test_the_scan_finds_a_table(tmp_path):
    (tmp_path / "render").mkdir()
    (tmp_path / "render" / "x.py").write_text(
        "CORNERS = (61, 291)\ny = v[78, 0]\nz = lm[t, [33, 263, 133, 362], 1]\n"
        "ok = (0, 1, 2)\nshape = (640, 480)\ngrey = (150, 150, 150)\nf(size=(40, 3))\n")
    assert _offenders(tmp_path) == ["render/x.py:1", "render/x.py:2", "render/x.py:3"]


def test_no_module_outside_core_and_capture_defines_landmark_tables():
    assert _offenders(PACKAGE) == []
