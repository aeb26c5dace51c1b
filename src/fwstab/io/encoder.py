"""Video encoder settings shared by our transcode pipeline and external tools (vid.stab through ffmpeg)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EncoderSettings:
    """Video encoder options: ``codec`` (libx264), x264 ``preset`` and ``crf``, ``threads`` (0 = the
    codec's default, all cores)."""

    codec: str = "libx264"
    preset: str = "veryfast"
    crf: int = 18
    threads: int = 0
