"""The heap policy for large buffers: freed frame-sized blocks go back to the system."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

_CHILD = """
import json, sys
import numpy as np
from vdub_studio.core.memory import keep_large_buffers_mapped
def rss():
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) for l in fh if l.startswith("VmRSS:")) / 1024
applied = keep_large_buffers_mapped() if sys.argv[1] == "1" else False
np.ones(1 << 21).sum()   # one 16 MB block freed: glibc's dynamic threshold rises to it
before = rss()
big, pins = [], []
for _ in range(24):                  # frame-sized buffers, each followed by a small long-lived one
    big.append(np.ones(3 << 20, np.uint8))
    pins.append(np.ones(4096))
del big
print(json.dumps({"applied": applied, "grown_mb": rss() - before}))
"""


def _run(apply: bool) -> dict:
    out = subprocess.run([sys.executable, "-c", _CHILD, "1" if apply else "0"], capture_output=True, text=True,
                         timeout=120, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_freed_frame_buffers_return_to_the_system():
    kept = _run(apply=False)
    mapped = _run(apply=True)
    assert mapped["applied"] is True
    assert kept["grown_mb"] > 50          # without the policy 72 MB of freed frames stay resident
    assert mapped["grown_mb"] < 10
