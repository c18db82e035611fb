"""``provenance`` benchmark: the cost of signing an export's content credentials, against an ffmpeg transcode.

For every test clip (and the first clip joined 8 times, about half a minute),
side by side in one run: ffmpeg transcodes the clip to H.264 MP4 (the
baseline, its ``-benchmark`` ``rtime``), then :func:`~vdub_studio.pipeline.provenance.attach_provenance`
signs that MP4 (build the manifest, hash the file, write the signed copy,
rename it onto the export; local certificate, no time-stamp server). The
ratio is signing time over transcode time: the share signing adds to an
export that is at least as slow as a plain transcode. ``overhead_ratio`` is
the largest over the clips.
"""

from __future__ import annotations

import re
import subprocess
import tempfile
import time
from pathlib import Path

from vdub_studio.bench import CLIPS
from vdub_studio.core.errors import MediaError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.project import Project

_RTIME = re.compile(r"bench: utime=[\d.]+s stime=[\d.]+s rtime=([\d.]+)s")


def _transcode(src: Path, out: Path, *, concat: int = 1) -> float:
    inputs = ["-stream_loop", str(concat - 1)] if concat > 1 else []
    cmd = ["ffmpeg", "-nostdin", "-hide_banner", "-loglevel", "info", "-benchmark", "-y", *inputs, "-i", str(src),
           "-c:v", "libx264", "-crf", "18", "-preset", "medium", "-pix_fmt", "yuv420p", "-threads", "2",
           "-c:a", "aac", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    found = _RTIME.findall(proc.stderr)
    if proc.returncode != 0 or not found:
        raise MediaError(f"ffmpeg failed on the provenance benchmark: {proc.stderr.strip().splitlines()[-1:]}")
    return float(found[-1])


def run(*, testdata: Path, progress: Progress | None = None) -> dict:
    """Figures per clip: ``transcode_s``, ``sign_s``, ``ratio``, ``mb``; and the largest ratio."""
    from vdub_studio.pipeline.provenance import attach_provenance
    from vdub_studio.pipeline.signing import credentials

    progress = progress or null_progress()
    creds = credentials()
    cases = [(c, 1) for c in CLIPS if (testdata / "video" / c).is_file()]
    if not cases:
        raise MediaError(f"no test clips in {testdata / 'video'}")
    cases.append((cases[0][0], 8))
    out: dict = {"clips": {}}
    with tempfile.TemporaryDirectory(prefix="vdub-bench-prov-") as tmp:
        tmp = Path(tmp)
        for i, (name, concat) in enumerate(cases):
            clip = testdata / "video" / name
            mp4 = tmp / f"{i}.mp4"
            transcode_s = _transcode(clip, mp4, concat=concat)
            project = Project.create(tmp / f"{i}.vdub", clip, clip)
            t0 = time.perf_counter()
            attach_provenance(project, mp4, "mp4", frames=(0, 0), altered=False, creds=creds)
            sign_s = time.perf_counter() - t0
            key = name if concat == 1 else f"{name} x{concat}"
            out["clips"][key] = {"transcode_s": round(transcode_s, 3), "sign_s": round(sign_s, 3),
                                 "ratio": round(sign_s / transcode_s, 4), "mb": round(mp4.stat().st_size / 1e6, 2)}
            progress.update(i + 1, len(cases), message=key)
    out["overhead_ratio"] = max(c["ratio"] for c in out["clips"].values())
    return out
