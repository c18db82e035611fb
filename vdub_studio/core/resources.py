"""The files the application ships with: the top-level ``resources/`` folder.

Installed, the folder is the package data ``vdub_studio.resources`` (see
``pyproject.toml``) and is read through :mod:`importlib.resources`, so it works
from a wheel, a zip or a frozen bundle alike; in a source checkout, where that
package does not exist, the folder beside ``vdub_studio/`` is read.
"""

from __future__ import annotations

import json
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

__all__ = ["resource_root", "read_resource", "default_settings", "APP_ICON"]

#: The application and desktop-entry icon.
APP_ICON = "icons/vdub-studio.svg"


def resource_root() -> Traversable:
    """The resources folder (package data when installed, the checkout's folder otherwise)."""
    try:
        return resources.files("vdub_studio.resources")
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "resources"


def read_resource(name: str) -> bytes:
    """The bytes of the resource ``name`` (a ``/``-separated path inside the folder).

    Raises
    ------
    FileNotFoundError
        If there is no such resource.
    """
    node = resource_root()
    for part in name.split("/"):
        node = node.joinpath(part)
    if not node.is_file():
        raise FileNotFoundError(f"resource {name!r} is missing from {resource_root()}")
    return node.read_bytes()


def default_settings() -> dict:
    """The editor's preferences before the user changes any (``default_settings.json``).

    Examples
    --------
    >>> default_settings()["autosave_s"]
    60
    """
    return json.loads(read_resource("default_settings.json").decode("utf-8"))
