"""Fixtures of the render tests."""

from __future__ import annotations

import pytest
from render_synth import grid_mesh


@pytest.fixture
def mesh():
    return grid_mesh()
