"""The prepared-frame store keeps values on disk and gives them back exactly."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.pipeline.frame_store import FrameStore


def test_values_come_back_exactly_and_memory_is_the_file():
    rng = np.random.default_rng(0)
    with FrameStore() as store:
        vals = {j: (rng.normal(size=(40, 50, 3)).astype(np.float32), rng.integers(0, 255, (9, 2)), float(j)) for j in
                range(30)}
        for j, v in vals.items():
            store.put(("interior", j), v)
        store.put(("detail", 99), None)
        assert len(store) == 31
        assert store.nbytes >= sum(a.nbytes + b.nbytes for a, b, _ in vals.values())
        for j in (0, 17, 29):
            a, b, c = store.get(("interior", j))
            np.testing.assert_array_equal(a, vals[j][0])
            np.testing.assert_array_equal(b, vals[j][1])
            assert c == vals[j][2] and a.flags.writeable
        assert store.get(("detail", 99), "missing") is None
        assert store.get(("detail", 5), "missing") == "missing"
        store.clear()
        assert len(store) == 0 and store.nbytes == 0 and store.get(("interior", 0)) is None
    with pytest.raises(ValueError, match="closed"):
        store.put("k", np.zeros(2))
