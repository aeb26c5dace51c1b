"""``method=vidstab``: ffmpeg's vid.stab (``vidstabdetect`` + ``vidstabtransform``), the 2D feature-path
baseline without IMU (SPEC 9). It does not use our warp or zoom: vid.stab estimates per-frame 2D transforms
from the video, smooths them (``smoothing`` frames each side) and applies them with its own interpolation and
zoom. Needs an ``ffmpeg`` built with libvidstab on the PATH (Debian's is); otherwise one clear error line.

Two passes: detection writes a transforms file into a temporary folder, the transform pass encodes with the
same encoder settings as our warp (libx264, preset, CRF), the input's frame timestamps (``-fps_mode
passthrough``) and the audio copied. The output is written under a temporary name and renamed at the end.
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from fwstab.errors import FwstabError
from fwstab.io.atomic import atomic_file
from fwstab.io.ffmpeg import find_ffmpeg
from fwstab.io.video import container_frame_times
from fwstab.methods.contract import ExternalJob, ExternalMethod


class ToolMissing(FwstabError):
    """An external program the chosen method needs is not installed (reported on one line, exit 2)."""


@dataclass(frozen=True)
class VidStabStats:
    frames: int
    seconds: float
    out: Path
    side_by_side: Path | None

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("nan")


def vidstab_available(ffmpeg: str = "ffmpeg") -> tuple[bool, str]:
    """``(available, executable or reason)``: is there an ``ffmpeg`` with the vid.stab filters (the system one,
    else the bundled build, :func:`fwstab.io.ffmpeg.find_ffmpeg`)?"""
    exe, why = find_ffmpeg(ffmpeg, ("vidstabdetect", "vidstabtransform"))
    return (True, exe) if exe else (False, why)


class VidStab(ExternalMethod):
    """Config target of ``conf/method/vidstab.yaml`` (options are vid.stab's, same names and defaults except
    ``smoothing``: frames each side of the low-pass window, and ``optzoom``: 1 = static zoom that hides
    borders)."""

    def __init__(
        self,
        shakiness: int = 5,
        accuracy: int = 15,
        stepsize: int = 6,
        mincontrast: float = 0.25,
        smoothing: int = 10,
        optzoom: int = 1,
        zoom: float = 0.0,
        interpol: str = "bicubic",
        crop: str = "black",
        ffmpeg: str = "ffmpeg",
    ) -> None:
        self.detect = {
            "shakiness": int(shakiness),
            "accuracy": int(accuracy),
            "stepsize": int(stepsize),
            "mincontrast": float(mincontrast),
        }
        self.transform = {
            "smoothing": int(smoothing),
            "optzoom": int(optzoom),
            "zoom": float(zoom),
            "interpol": str(interpol),
            "crop": str(crop),
        }
        self.ffmpeg = str(ffmpeg)

    def __repr__(self) -> str:
        return f"VidStab({self.detect}, {self.transform})"

    def _exe(self) -> str:
        ok, why = vidstab_available(self.ffmpeg)
        if not ok:
            raise ToolMissing(
                f"method=vidstab needs ffmpeg with libvidstab: {why} (install it, e.g. apt-get install ffmpeg, "
                "or choose another method)"
            )
        return why

    @staticmethod
    def _run(cmd: list[str], what: str) -> None:
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            tail = " ".join((r.stderr or "").strip().splitlines()[-2:])
            raise FwstabError(f"ffmpeg {what} failed (exit {r.returncode}): {tail}")

    def stabilize_video(self, job: ExternalJob) -> VidStabStats:
        """Stabilize ``job.video`` into ``job.out`` (and ``job.side_by_side``: input | output), atomically."""
        video, out, encoder, overwrite, side_by_side = job.video, job.out, job.encoder, job.overwrite, job.side_by_side
        audio = job.audio
        exe = self._exe()
        t0 = time.perf_counter()
        base = [exe, "-hide_banner", "-nostdin", "-loglevel", "error", "-y"]
        enc = ["-c:v", encoder.codec, "-preset", encoder.preset, "-crf", str(encoder.crf), "-pix_fmt", "yuv420p"]
        with tempfile.TemporaryDirectory(prefix="fwstab-vidstab-") as tmpdir:
            trf = Path(tmpdir) / "transforms.trf"
            opts = ":".join(f"{k}={v}" for k, v in self.detect.items())
            self._run(
                [*base, "-i", str(video), "-vf", f"vidstabdetect={opts}:result={_esc(trf)}", "-f", "null", "-"],
                "vidstabdetect",
            )
            opts = ":".join(f"{k}={v}" for k, v in self.transform.items())
            with atomic_file(out, overwrite=overwrite) as tmp:
                self._run(
                    [
                        *base,
                        "-i",
                        str(video),
                        "-vf",
                        f"vidstabtransform=input={_esc(trf)}:{opts}",
                        "-fps_mode",
                        "passthrough",
                        *enc,
                        *(["-c:a", "copy"] if audio else ["-an"]),
                        "-map",
                        "0:v:0",
                        *(["-map", "0:a?"] if audio else []),
                        str(tmp),
                    ],
                    "vidstabtransform",
                )
        if side_by_side is not None:
            with atomic_file(side_by_side, overwrite=overwrite) as tmp:
                graph = "[0:v]scale=trunc(iw/4)*2:-2[a];[1:v]scale=trunc(iw/4)*2:-2[b];[a][b]hstack=inputs=2"
                self._run(
                    [
                        *base,
                        "-i",
                        str(video),
                        "-i",
                        str(out),
                        "-filter_complex",
                        graph,
                        "-an",
                        "-fps_mode",
                        "passthrough",
                        *enc,
                        str(tmp),
                    ],
                    "side-by-side",
                )
        n = len(container_frame_times(out)[0])
        return VidStabStats(n, time.perf_counter() - t0, Path(out), side_by_side)


def _esc(p: Path) -> str:
    """A path inside an ffmpeg filter argument (``:`` and ``\\`` escaped)."""
    return str(p).replace("\\", "\\\\").replace(":", "\\:")
