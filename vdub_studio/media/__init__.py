"""Media I/O with PyAV: probe, decode onto a constant-rate timeline, read audio, encode.

Everything streams frame by frame; no function holds a whole shot's frames in memory.
"""

from vdub_studio.media.audio import AudioSource, as_audio_source, iter_audio, read_audio, resample_samples
from vdub_studio.media.decode import VideoReader, frame_to_rgb, iter_frames
from vdub_studio.media.encode import FORMATS, VideoWriter, format_for, transcode_passthrough
from vdub_studio.media.probe import AudioStreamInfo, MediaInfo, probe, snap_rate
from vdub_studio.media.timeline import map_times, timeline_mapping

__all__ = [
    "AudioSource",
    "AudioStreamInfo",
    "FORMATS",
    "MediaInfo",
    "VideoReader",
    "VideoWriter",
    "as_audio_source",
    "format_for",
    "frame_to_rgb",
    "iter_audio",
    "iter_frames",
    "map_times",
    "probe",
    "read_audio",
    "resample_samples",
    "snap_rate",
    "timeline_mapping",
    "transcode_passthrough",
]
