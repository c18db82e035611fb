"""Fixtures of the capture tests: synthetic faces and the real model bundle."""

from __future__ import annotations

import pytest
from tests.capture.capture_synth import make_mesh

from vdub_studio.capture.canonical import CanonicalMesh


@pytest.fixture(scope="session")
def synthetic_mesh() -> CanonicalMesh:
    """A random face-sized canonical mesh (see :func:`capture_synth.make_mesh`)."""
    return make_mesh()


@pytest.fixture(scope="session")
def model_path():
    """The real FaceLandmarker bundle (user cache; fetched once if missing)."""
    from vdub_studio.capture.models import face_landmarker_path
    from vdub_studio.core.errors import ModelError

    try:
        return face_landmarker_path()
    except ModelError as exc:  # pragma: no cover - offline machine without a cached model
        pytest.skip(str(exc))
