"""The pipeline's Session and the GUI tests' fake implement the editing-session protocol, member by member."""

from __future__ import annotations

import inspect
import typing

import pytest
from conftest import FakeSession

from vdub_studio.pipeline import editing
from vdub_studio.pipeline.editing import EditingSession
from vdub_studio.pipeline.session import Session

PROTOCOL_METHODS = sorted(n for n, v in vars(EditingSession).items()
                          if callable(v) and not n.startswith("_"))
PROTOCOL_PROPERTIES = sorted(n for n, v in vars(EditingSession).items() if isinstance(v, property))
PROTOCOL_ATTRIBUTES = sorted(EditingSession.__annotations__)


def _hints(fn) -> dict:
    """Resolved annotations of ``fn`` (the string annotations of ``from __future__ import annotations``)."""
    return typing.get_type_hints(fn, globalns={**vars(editing), **getattr(fn, "__globals__", {})})


def _shape(fn) -> list[tuple]:
    """Parameter names, kinds and defaults (``self`` aside)."""
    sig = inspect.signature(fn)
    return [(p.name, p.kind, p.default) for p in list(sig.parameters.values())[1:]]


def test_the_protocol_is_what_the_editor_uses():
    # the members the window, the controllers and the views call (a name missing here fails the others)
    assert {"apply", "revert", "edit", "refresh", "invalidate", "invalidate_interior", "composite_frame",
            "motion_view", "analyse", "adopt_analysis", "motion_key", "export", "export_formats", "metrics",
            "clip_frame", "source_frame", "dubber_index", "dub_start", "dub_audio", "save",
            "close"} == set(PROTOCOL_METHODS)
    assert PROTOCOL_PROPERTIES == ["alignment", "analysed"]
    assert PROTOCOL_ATTRIBUTES == sorted(["project", "document", "timebase", "target_info", "dubber_info",
                                          "target_track", "dubber_track", "summary"])


@pytest.mark.parametrize("cls", [Session, FakeSession], ids=["Session", "FakeSession"])
@pytest.mark.parametrize("name", PROTOCOL_METHODS)
def test_methods_agree_with_the_protocol(cls, name):
    want, got = getattr(EditingSession, name), getattr(cls, name)
    assert _shape(got) == _shape(want), f"{cls.__name__}.{name} takes other parameters than the protocol"
    assert _hints(got) == _hints(want), f"{cls.__name__}.{name} is annotated otherwise than the protocol"


@pytest.mark.parametrize("cls", [Session, FakeSession], ids=["Session", "FakeSession"])
@pytest.mark.parametrize("name", PROTOCOL_PROPERTIES)
def test_properties_agree_with_the_protocol(cls, name):
    got = inspect.getattr_static(cls, name)
    assert isinstance(got, property)
    assert _hints(got.fget)["return"] == _hints(getattr(EditingSession, name).fget)["return"]


def test_instances_hold_the_protocol_attributes(session, tmp_path):
    """The fake's instance attributes (the real session's are checked on a real project in tests/pipeline)."""
    for name in PROTOCOL_ATTRIBUTES:
        assert hasattr(session, name), name
    assert session.analyse.__doc__ and session.analysed is False


def test_the_fake_was_once_out_of_step_and_would_be_caught():
    """What the issue found (the fake's ``analyse`` returned None, the real one a tuple) now fails here."""
    class Drifted(FakeSession):
        def analyse(self, progress=None, *, apply_events: bool = True, until: str = "retrieval") -> None:
            return None

    with pytest.raises(AssertionError):
        test_methods_agree_with_the_protocol(Drifted, "analyse")
