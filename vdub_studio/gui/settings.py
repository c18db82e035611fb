"""Application preferences: one typed object, created at start-up and passed down.

Preferences belong to the user, not to a project; they live in QSettings.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from PySide6.QtCore import QByteArray, QSettings

from vdub_studio.core.resources import default_settings


#: The shipped defaults (resources/default_settings.json): the one place they are written.
_DEFAULTS = default_settings()


@dataclass
class AppSettings:
    """What the editor remembers between sessions."""

    autosave_s: int = int(_DEFAULTS["autosave_s"])                 #: seconds between autosaves of a dirty project
    recent_projects: list[str] = field(default_factory=lambda: [str(p) for p in _DEFAULTS["recent_projects"]])
    max_recent: int = int(_DEFAULTS["max_recent"])
    audio_enabled: bool = bool(_DEFAULTS["audio_enabled"])         #: play the dub through sounddevice when a device exists
    preview_neighbours: int = int(_DEFAULTS["preview_neighbours"])  #: frames rendered ahead after the current one
    spectrogram_max_hz: float = float(_DEFAULTS["spectrogram_max_hz"])
    boundary_context_s: float = float(_DEFAULTS["boundary_context_s"])  #: "play around boundary" span
    jobs_in_process: bool = bool(_DEFAULTS["jobs_in_process"])     #: run analysis/export in a child process (no GIL stalls)
    analyse_on_create: bool = bool(_DEFAULTS["analyse_on_create"])  #: a new project starts its analysis by itself
    vtk_3d: bool = bool(_DEFAULTS["vtk_3d"])                       #: shaded pyvista 3D view when OpenGL works
    time_display: str = str(_DEFAULTS["time_display"])             #: positions as "timecode", "frames" or "seconds"
    reel_workers: int = int(_DEFAULTS["reel_workers"])             #: parallel shots of a batch from the Shots dock (Ray)
    window_geometry: bytes = b""
    window_state: bytes = b""
    window_maximised: bool = bool(_DEFAULTS["window_maximised"])   #: the window was maximised when it closed
    organisation: str = field(default="VDub Studio", repr=False)
    application: str = field(default="VDub Studio", repr=False)

    def add_recent(self, path: str) -> None:
        """Put ``path`` first in the recent list."""
        self.recent_projects = [path] + [p for p in self.recent_projects if p != path]
        del self.recent_projects[self.max_recent:]

    def _qsettings(self) -> QSettings:
        return QSettings(self.organisation, self.application)

    @classmethod
    def load(cls, organisation: str = "VDub Studio", application: str = "VDub Studio") -> "AppSettings":
        """Read the stored preferences (defaults for anything missing or malformed)."""
        s = cls(organisation=organisation, application=application)
        q = s._qsettings()
        for f in fields(cls):
            if f.name in ("organisation", "application") or not q.contains(f.name):
                continue
            raw = q.value(f.name)
            default = getattr(s, f.name)
            try:
                if isinstance(default, bool):
                    val = raw in (True, "true", "1", 1)
                elif isinstance(default, bytes):
                    val = bytes(raw.data()) if isinstance(raw, QByteArray) else bytes(raw or b"")
                elif isinstance(default, list):
                    val = [str(x) for x in (raw if isinstance(raw, list) else [raw] if raw else [])]
                else:
                    val = type(default)(raw)
            except (TypeError, ValueError):
                continue
            setattr(s, f.name, val)
        return s

    def save(self) -> None:
        """Write the preferences."""
        q = self._qsettings()
        for f in fields(self):
            if f.name in ("organisation", "application"):
                continue
            v = getattr(self, f.name)
            q.setValue(f.name, QByteArray(v) if isinstance(v, bytes) else v)
        q.sync()
