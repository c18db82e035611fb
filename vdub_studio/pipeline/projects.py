"""Opening a shot's project for a run: the project of the command line's ``dub`` and of each cut-out shot.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from vdub_studio.core.errors import VdubError
from vdub_studio.core.project import PROJECT_FILE, Project


@dataclass(frozen=True)
class DubResult:
    """What :func:`dub` produced."""

    project: Project
    output: Path
    frames: int
    shots: tuple[dict, ...] = ()   #: with ``cuts="split"``: one record per shot (see :func:`~vdub_studio.pipeline.shots.dub_parts`)


def open_or_create(project_dir: Path, target: Path, dubber: Path | None, *, dub_audio: Path | None,
                   script: str | None, target_script: str | None = None) -> tuple[Project, bool]:
    """Open ``project_dir`` if it holds a project for the same media, else create it.

    Returns the project and whether it was created now.
    """
    if (project_dir / PROJECT_FILE).is_file():
        proj = Project.load(project_dir)
        if proj.target_path() != Path(target).resolve() or proj.dubber_path() != (
                None if dubber is None else Path(dubber).resolve()):
            raise VdubError(f"{project_dir} is a project for other media; choose another --project folder")
        changed = False
        if target_script is not None and target_script != proj.target_script:
            proj.target_script, changed = target_script, True
        if script is not None and script != proj.script:
            proj.script, changed = script, True
        if dub_audio is not None and proj.dub_audio_path() != Path(dub_audio).resolve():
            proj.relink("dub_audio", dub_audio)
            changed = True
        if changed:
            proj.save()
        return proj, False
    return Project.create(project_dir, target, dubber, dub_audio=dub_audio, script=script,
                          target_script=target_script), True
