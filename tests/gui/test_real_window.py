"""The application in a real X window (Xvfb, platform xcb) on the GRID project, with screenshots.

At 1600x1000 after the analysis, and at 1280x720 starting from the layout a
1600x1000 window saved: the viewers keep at least 60 % of the width (from the
widgets' geometry) and the status bar lies inside the window.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import require

from conftest import ROOT_DIR


@pytest.mark.integration
@pytest.mark.slow
def test_main_window_in_real_x_window(testdata, tmp_path):
    """Own Xvfb screen (pytest-xvfb's session screen is 800x600 at 16 bits: too small to judge a window)."""
    from pyvirtualdisplay import Display

    from vdub_studio.core.project import Project

    video = testdata / "video"
    target, dubber = require(video / "grid_bbaf2n.mpg"), require(video / "grid_pwij3p.mpg")
    if shutil.which("import") is None:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail("imagemagick's import is not installed (scripts/dev.sh installs it)")
        pytest.skip("imagemagick's import is not installed")
    folder = tmp_path / "grid.vdub"
    Project.create(folder, target, dubber, script="place white in j three please")
    shot, root, small = tmp_path / "window.png", tmp_path / "root.png", tmp_path / "window_1280.png"

    def screenshot(size, out, *args):
        with Display(backend="xvfb", size=size, color_depth=24, manage_global_env=False) as disp:
            env = dict(os.environ, QT_QPA_PLATFORM="xcb", DISPLAY=disp.new_display_var)
            env.pop("QT_QPA_PLATFORM_PLUGIN_PATH", None)
            res = subprocess.run([sys.executable, "-m", "vdub_studio.gui.screenshot", str(folder), str(out),
                                  "--size", f"{size[0]}x{size[1]}", *args],
                                 env=env, cwd=ROOT_DIR, capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr[-3000:]
        return dict(kv.split("=", 1) for kv in res.stdout.strip().splitlines()[-1].split(" ") if "=" in kv)

    facts = screenshot((1600, 1000), shot, "--root", str(root), "--analyse", "--dock", "3D")
    assert facts["platform"] == "xcb"            # a real window, not offscreen
    assert facts["frame_shown"] == "True"        # the preview worker delivered the frame
    assert int(facts["events"]) >= 1             # the closure events of "place ... please"
    # the shaded pyvista 3D view (mesa llvmpipe under Xvfb) drew the analysed meshes
    assert facts["mesh_backend"] == "vtk" and facts["mesh_shown"] == "True"
    assert facts["window"] == "1600x1000" and float(facts["viewer_fraction"]) >= 0.6
    assert facts["status_bar_inside"] == "True"
    small_facts = screenshot((1280, 720), small, "--analyse", "--saved-layout", "1600x1000", "--mouth")
    assert small_facts["window"] == "1280x720" and float(small_facts["viewer_fraction"]) >= 0.6
    assert small_facts["status_bar_inside"] == "True" and small_facts["mouth_framed"] == "True"
    from PySide6.QtGui import QImage

    for png in (shot, root, small):
        img = QImage(str(png))
        assert not img.isNull() and img.width() >= 1000
        # not a blank screen: many distinct colours
        arr = np.frombuffer(img.convertToFormat(QImage.Format.Format_RGB32).constBits(), np.uint8)
        assert len(np.unique(arr[::97])) > 50
