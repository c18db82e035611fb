"""Curve exports on a constructed motion result."""

from __future__ import annotations

import csv
from types import SimpleNamespace

import numpy as np

from vdub_studio.core.performance import ARKIT_NAMES
from vdub_studio.core.performance import head_angles
from vdub_studio.pipeline.exports import LIVELINK_SHAPES, write_curves_csv, write_livelink_csv


def _motion(f=6):
    rng = np.random.default_rng(1)
    beta = rng.uniform(0, 1, (f, len(ARKIT_NAMES)))
    enf = SimpleNamespace(beta=beta, enforced=np.arange(f) % 2 == 0, gap=np.linspace(0, 0.2, f))
    tr = SimpleNamespace(raw=beta * 0.5, final=beta * 0.9)
    ret = SimpleNamespace(indices=np.arange(f)[::-1], d_b=np.ones(f), d_m=np.zeros(f), d_f=np.zeros(f))
    return SimpleNamespace(enforcement=enf, transfer=tr, retrieval=ret), beta


def test_head_angles_of_known_rotations():
    frontal = np.diag([1.0, -1.0, -1.0])[None]
    assert np.allclose(head_angles(frontal), 0.0)
    a = 0.3  # turn about the vertical axis
    ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    yaw, pitch, roll = head_angles((np.diag([1.0, -1.0, -1.0]) @ ry)[None])[0]
    assert abs(yaw - a) < 1e-6 and abs(pitch) < 1e-6 and abs(roll) < 1e-6      # towards the image's right
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])   # a tilt
    yaw, pitch, roll = head_angles((np.diag([1.0, -1.0, -1.0]) @ rz)[None])[0]
    assert abs(yaw) < 1e-6 and abs(pitch) < 1e-6 and abs(roll - a) < 1e-6


def test_curves_csv_round_trip(tmp_path):
    motion, beta = _motion()
    out = write_curves_csv(tmp_path / "c.csv", motion, fps=25.0, names=ARKIT_NAMES)
    rows = list(csv.DictReader(open(out)))
    assert len(rows) == 6
    assert float(rows[3]["jawOpen"]) == round(beta[3, ARKIT_NAMES.index("jawOpen")], 5)
    assert float(rows[3]["raw:jawOpen"]) == round(0.5 * beta[3, ARKIT_NAMES.index("jawOpen")], 5)
    assert rows[3]["retrieved_frame"] == "2" and rows[0]["enforced"] == "1"


def test_livelink_layout(tmp_path):
    motion, beta = _motion()
    track = SimpleNamespace(rotation=np.repeat(np.diag([1.0, -1.0, -1.0])[None], 6, axis=0))
    out = write_livelink_csv(tmp_path / "ll.csv", motion, track, fps=25.0, names=ARKIT_NAMES)
    rows = list(csv.reader(open(out)))
    assert rows[0][:4] == ["Timecode", "BlendShapeCount", "EyeBlinkLeft", "EyeLookDownLeft"]
    assert rows[0][-9:-6] == ["HeadYaw", "HeadPitch", "HeadRoll"] and len(rows[0]) == 2 + 61
    assert rows[2][0] == "00:00:00:01.000" and rows[2][1] == "61"
    jaw = rows[0].index("JawOpen")
    assert float(rows[2][jaw]) == round(beta[1, ARKIT_NAMES.index("jawOpen")], 6)
    assert float(rows[2][rows[0].index("TongueOut")]) == 0.0
    assert len(LIVELINK_SHAPES) == 52
