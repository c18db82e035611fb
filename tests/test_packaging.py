"""The installed layout: every package is listed, the resources ship and are what the code reads."""

from __future__ import annotations

import configparser
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import fields
from pathlib import Path

import pytest

from vdub_studio.core.resources import APP_ICON, default_settings, read_resource, resource_root

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_package_list_matches_the_tree():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    tree = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "vdub_studio").rglob("__init__.py")}
    assert listed == tree | {"vdub_studio.resources"}
    assert PYPROJECT["tool"]["setuptools"]["package-dir"] == {"vdub_studio.resources": "resources"}


def test_every_resource_file_is_package_data():
    patterns = PYPROJECT["tool"]["setuptools"]["package-data"]["vdub_studio.resources"]
    files = [p.relative_to(ROOT / "resources") for p in (ROOT / "resources").rglob("*") if p.is_file()]
    assert files and all(any(f.match(pat) for pat in patterns) for f in files)
    assert Path(str(resource_root())).resolve() == (ROOT / "resources").resolve()


def test_default_settings_cover_the_preferences():
    pytest.importorskip("PySide6")
    from vdub_studio.gui.settings import AppSettings

    defaults = default_settings()
    s = AppSettings()
    stored = {f.name for f in fields(AppSettings)} - {"organisation", "application", "window_geometry", "window_state"}
    assert set(defaults) == stored
    assert all(getattr(s, k) == v for k, v in defaults.items())


def test_icon_is_an_svg_named_by_the_desktop_entry():
    root = ET.fromstring(read_resource(APP_ICON))
    assert root.tag.endswith("svg") and root.get("viewBox") == "0 0 256 256"
    entry = configparser.ConfigParser(interpolation=None)
    entry.read(ROOT / "packaging" / "vdub-studio.desktop")
    assert entry["Desktop Entry"]["Icon"] == Path(APP_ICON).stem
    with pytest.raises(FileNotFoundError, match="missing"):
        read_resource("icons/absent.svg")


def test_the_window_icon_renders(qapp):
    from vdub_studio.gui.app import app_icon

    icon = app_icon()
    assert not icon.isNull() and icon.pixmap(64, 64).toImage().pixelColor(32, 6).alpha() == 255
