"""The 3D view: pyqtgraph wireframes where no GL context exists, shaded pyvista in a real X window."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from conftest import ROOT_DIR
from test_main_window import project_dir, window  # noqa: F401 - fixtures

VTK_SCRIPT = textwrap.dedent("""
    import numpy as np
    from fractions import Fraction
    from types import SimpleNamespace
    from vdub_studio.gui.app import ensure_app
    app = ensure_app(["t"])
    from vdub_studio.core.timebase import Timebase
    from vdub_studio.gui.mesh_view import gl_available, make_mesh_view
    from vdub_studio.gui.timeline import TimeSelectionModel
    assert gl_available()
    n = 10
    rng = np.random.default_rng(0)
    canon = rng.normal(size=(n, 468, 3)).astype(np.float32) + np.arange(n)[:, None, None]
    session = SimpleNamespace(target_track=SimpleNamespace(n_frames=n, valid=np.ones(n, bool), canonical=canon))
    model = TimeSelectionModel(Timebase(Fraction(25), n))
    view = make_mesh_view(session, model)
    assert view.backend == "vtk", view.status.text()
    assert view.status.text() == "not available: synthesised"
    view.resize(600, 400)
    view.show()
    view.set_geometry(canon * 1.1)
    model.set_frame(4)
    app.processEvents()
    assert np.allclose(view.meshes_pd["captured"].points, canon[4])
    assert np.allclose(view.meshes_pd["synthesised"].points, canon[4] * 1.1, atol=1e-5)
    img = view.plotter.screenshot(return_img=True)
    print("std", float(img.std()), "status", repr(view.status.text()))
    view.close_view()
""")


def test_offscreen_falls_back_to_wireframes(qtbot, window):
    from vdub_studio.gui.mesh_view import gl_available, make_mesh_view

    assert not gl_available()                      # the offscreen platform has no OpenGL
    assert window.mesh_view.backend == "pyqtgraph"
    view = make_mesh_view(window.session, window.model)
    qtbot.addWidget(view)
    assert view.backend == "pyqtgraph" and hasattr(view, "wires")


@pytest.mark.slow
def test_vtk_view_follows_the_playhead_under_xvfb():
    from pyvirtualdisplay import Display

    with Display(backend="xvfb", size=(800, 600), color_depth=24, manage_global_env=False) as disp:
        env = dict(os.environ, QT_QPA_PLATFORM="xcb", DISPLAY=disp.new_display_var)
        env.pop("QT_QPA_PLATFORM_PLUGIN_PATH", None)
        res = subprocess.run([sys.executable, "-c", VTK_SCRIPT], env=env, cwd=ROOT_DIR, capture_output=True,
                             text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    std = float(res.stdout.split("std ")[1].split()[0])
    assert std > 5.0                                  # both meshes drawn, not a blank viewport
    assert "status ''" in res.stdout
