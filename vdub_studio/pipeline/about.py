"""What this VDub Studio is: version, source commit and the hashes of the models it runs.

``vdub-studio --version`` and the editor's About dialog print the same facts,
so a result can be traced to the exact program and models that made it
(``docs/install.md``). The commit comes from ``BUILD_COMMIT`` beside the
package (written by ``packaging/build.sh`` into a bundle), else from git in a
checkout, else ``unknown``.
"""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

from vdub_studio import __version__

#: File with the source commit, written into a bundle by packaging/build.sh.
COMMIT_FILE = "BUILD_COMMIT"
#: The speech model files the aligner reads (pocketsphinx's US English model), relative to its model folder.
SPEECH_FILES = ("en-us/en-us/feat.params", "en-us/en-us/mdef", "en-us/en-us/means", "en-us/en-us/noisedict",
                "en-us/en-us/sendump", "en-us/en-us/transition_matrices", "en-us/en-us/variances",
                "en-us/cmudict-en-us.dict", "en-us/en-us-phone.lm.bin")


def source_commit() -> str:
    """The commit this program was built from (``+dirty`` when a checkout has local changes)."""
    package = Path(__file__).resolve().parents[1]
    baked = package / COMMIT_FILE
    if baked.is_file():
        return baked.read_text(encoding="utf-8").strip() or "unknown"
    try:
        run = dict(cwd=package.parent, capture_output=True, text=True, timeout=5)
        head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], **run)
        if head.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], **run).stdout.strip()
        return head.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def speech_model_sha256() -> str:
    """One SHA-256 over the speech model files (each name and content, in :data:`SPEECH_FILES` order)."""
    from pocketsphinx import get_model_path

    root = Path(get_model_path())
    h = hashlib.sha256()
    for name in SPEECH_FILES:
        h.update(name.encode() + b"\0")
        try:
            h.update((root / name).read_bytes())
        except OSError:
            return f"missing ({root / name})"
    return h.hexdigest()


def build_info() -> dict[str, str]:
    """Version, commit and model hashes, as ``{name: text}`` in display order."""
    from vdub_studio.capture.models import MODEL_NAME, MODEL_SHA256, bundled_model, cache_dir, is_valid_model

    bundled = bundled_model()
    if bundled is not None and is_valid_model(bundled):
        where = "bundled"
    elif is_valid_model(cache_dir() / MODEL_NAME):
        where = "cached"
    else:
        where = "not fetched yet: vdub-studio models fetch"
    try:
        import c2pa

        c2pa_version = f"c2pa-python {c2pa.__version__} (c2pa-rs {c2pa.sdk_version()})"
    except (ImportError, OSError):
        c2pa_version = "not available"
    return {"version": __version__, "commit": source_commit(),
            "face model": f"face_landmarker.task sha256 {MODEL_SHA256} ({where})",
            "speech model": f"pocketsphinx en-us sha256 {speech_model_sha256()}",
            "content credentials": c2pa_version}


def version_text() -> str:
    """The lines ``vdub-studio --version`` prints."""
    info = build_info()
    return "\n".join([f"vdub-studio {info.pop('version')}"] + [f"{k}: {v}" for k, v in info.items()])
