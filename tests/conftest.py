"""Shared fixtures: where the real test material lives."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def testdata_dir() -> Path:
    """``$VDUB_TESTDATA``, else ``../shared/testdata`` beside the project."""
    env = os.environ.get("VDUB_TESTDATA")
    return Path(env) if env else ROOT.parent / "shared" / "testdata"


@pytest.fixture(scope="session")
def testdata() -> Path:
    """The real clips; missing material fails under CI and skips elsewhere."""
    d = testdata_dir()
    if not (d / "video").is_dir():
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"test material not found at {d} (set VDUB_TESTDATA)")
        pytest.skip(f"test material not found at {d}")
    return d


def require(path: Path) -> Path:
    """Return ``path``, failing under CI (skipping elsewhere) when it does not exist."""
    if not path.exists():
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"missing test clip {path}")
        pytest.skip(f"missing test clip {path}")
    return path


@pytest.fixture(autouse=True, scope="session")
def _private_config_dir(tmp_path_factory):
    """Keep the local signing certificate the exports make out of the user's own config folder.

    Set in the environment, so that the command-line runs in subprocesses use it too.
    """
    if "VDUB_CONFIG_DIR" not in os.environ:
        os.environ["VDUB_CONFIG_DIR"] = str(tmp_path_factory.mktemp("vdub-config"))
    yield


def pytest_addoption(parser):
    parser.addoption("--run-bundle", action="store_true", default=False,
                     help="run the smoke tests of the built desktop bundle (marker: bundle)")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--run-bundle"):
        return
    skip = pytest.mark.skip(reason="the desktop bundle is tested only when asked: --run-bundle (scripts/dev.sh bundle)")
    for item in items:
        if "bundle" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def stage_calls(monkeypatch):
    """Every stage the graph runs in this process, as ``(stage, detect)`` pairs, in order.

    The graph's :func:`~vdub_studio.pipeline.graph.run` reads its stage table
    at each call, so a counting copy of it sees every run (a child process's
    runs are not counted: that is the point of the tests that use it).
    """
    from dataclasses import replace

    from vdub_studio.pipeline import graph

    calls: list[tuple[str, bool]] = []

    def counting(stage):
        def fn(project, state, options, progress):
            calls.append((stage.name, options.detect))
            return stage.fn(project, state, options, progress)
        return replace(stage, fn=fn)

    monkeypatch.setattr(graph, "STAGES", tuple(counting(s) for s in graph.STAGES))
    return calls


def motion_runs(calls) -> list[bool]:
    """The motions computed among ``stage_calls`` (one retrieval each), by whether they detected events."""
    return [detect for name, detect in calls if name == "retrieval"]
