"""Smoke test of the built desktop bundle, run where nothing of the Python environment is reachable.

Every run goes through ``env -i`` with a PATH of system folders only and a
fresh HOME, so the bundle cannot lean on the virtual environment, the user's
caches or their configuration. Build first: ``packaging/build.sh`` (or
``scripts/dev.sh bundle``, which builds and runs these).
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT, require

pytestmark = pytest.mark.bundle

BUNDLE = Path(os.environ.get("VDUB_BUNDLE_DIR", ROOT / "dist" / "vdub-studio"))
SYSTEM_PATH = "/usr/local/bin:/usr/bin:/bin"


@pytest.fixture(scope="module")
def exe():
    path = BUNDLE / "vdub-studio"
    if not path.is_file():
        pytest.fail(f"no bundle at {BUNDLE}: run packaging/build.sh first")
    return path


def run_clean(argv, home: Path, timeout: float = 900, xvfb: bool = False) -> subprocess.CompletedProcess:
    """Run ``argv`` with an empty environment but PATH (system folders), HOME, LANG and (``xvfb``) the display."""
    env = ["env", "-i", f"PATH={SYSTEM_PATH}", f"HOME={home}", "LANG=C.UTF-8"]
    cmd = env + [str(a) for a in argv]
    if xvfb:  # only the display xvfb-run made passes through env -i
        inner = " ".join(shlex.quote(c) for c in cmd[:2]) + ' DISPLAY="$DISPLAY" XAUTHORITY="$XAUTHORITY" ' + \
            " ".join(shlex.quote(c) for c in cmd[2:])
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 1600x1000x24", "sh", "-c", "exec " + inner]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def test_version_prints_version_commit_and_model_hashes(exe, tmp_path):
    from vdub_studio import __version__
    from vdub_studio.capture.models import MODEL_SHA256
    from vdub_studio.pipeline.about import speech_model_sha256

    t0 = time.perf_counter()
    r = run_clean([exe, "--version"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0] == f"vdub-studio {__version__}"
    assert f"face_landmarker.task sha256 {MODEL_SHA256} (bundled)" in r.stdout
    assert f"pocketsphinx en-us sha256 {speech_model_sha256()}" in r.stdout
    commit = next(line for line in r.stdout.splitlines() if line.startswith("commit: "))
    assert commit != "commit: unknown"
    print(f"--version in {time.perf_counter() - t0:.2f} s")


@pytest.fixture(scope="module")
def dubbed(exe, testdata, tmp_path_factory):
    """One dub of the GRID pair by the bundle: (home, output, seconds)."""
    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    dubber = require(testdata / "video" / "grid_pwij3p.mpg")
    home = tmp_path_factory.mktemp("bundle-home")
    out = home / "work" / "dub.mp4"
    t0 = time.perf_counter()
    r = run_clean([exe, "dub", target, dubber, "-o", out, "--quiet"], home)
    elapsed = time.perf_counter() - t0
    assert r.returncode == 0, r.stderr
    assert "wrote" in r.stdout
    return home, out, elapsed


def test_dub_of_the_grid_pair_runs_from_the_bundle(exe, dubbed, testdata):
    from vdub_studio.media import probe

    home, out, elapsed = dubbed
    target = testdata / "video" / "grid_bbaf2n.mpg"
    assert probe(out).timeline_frames == probe(target).timeline_frames
    r = run_clean([exe, "provenance", out], home)
    assert r.returncode == 0 and "compositeWithTrainedAlgorithmicMedia" in r.stdout, r.stdout + r.stderr
    print(f"bundle dub in {elapsed:.1f} s")


def test_editor_opens_a_project_in_a_real_window(exe, dubbed):
    if shutil.which("xvfb-run") is None:
        pytest.skip("xvfb-run is not installed")
    home, out, _ = dubbed
    shot = home / "editor.png"
    r = run_clean([exe, "--gui-screenshot", out.with_suffix(".vdub"), shot], home, xvfb=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    from PIL import Image

    img = Image.open(shot).convert("RGB")
    assert img.width >= 800 and img.height >= 500
    colours = img.resize((64, 40)).getcolors(64 * 40)
    assert colours is not None and len(colours) > 50  # a drawn editor, not a blank or black window
