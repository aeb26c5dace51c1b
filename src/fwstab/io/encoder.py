"""Video encoder settings shared by our transcode pipeline and external tools (vid.stab through ffmpeg)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from fwstab.errors import InputError

#: x264's / x265's presets, fastest first
X26X_PRESETS = (
    "ultrafast",
    "superfast",
    "veryfast",
    "faster",
    "fast",
    "medium",
    "slow",
    "slower",
    "veryslow",
    "placebo",
)


@dataclass(frozen=True)
class EncoderSettings:
    """Video encoder options: ``codec`` (libx264), x264 ``preset`` and ``crf``, ``threads`` (0 = the
    codec's default, all cores). :meth:`check` opens the encoder once on a tiny frame size, so a codec the
    installed FFmpeg lacks or an option it refuses is one error line before any frame is decoded."""

    codec: str = "libx264"
    preset: str = "veryfast"
    crf: int = 18
    threads: int = 0

    def check(self) -> EncoderSettings:
        """``self``, or :class:`~fwstab.errors.InputError` naming the option FFmpeg refuses."""
        import av

        if isinstance(self.crf, bool) or not isinstance(self.crf, int | float) or not math.isfinite(self.crf):
            raise InputError(None, f"encoder.crf must be a number, got {self.crf!r}")
        if not 0 <= float(self.crf) <= 63:
            raise InputError(None, f"encoder.crf must be in 0..63 (x264: 0..51), got {self.crf}")
        if not isinstance(self.threads, int) or isinstance(self.threads, bool) or self.threads < 0:
            raise InputError(None, f"encoder.threads must be an integer >= 0, got {self.threads!r}")
        try:
            av.codec.Codec(str(self.codec), "w")
        except Exception:  # UnknownCodecError, or a decoder-only name
            raise InputError(None, f"encoder.codec: FFmpeg has no encoder {self.codec!r} (e.g. libx264)") from None
        if str(self.codec).startswith("libx26") and str(self.preset) not in X26X_PRESETS:
            # (checked here: x264 prints its own complaint to the terminal before FFmpeg can catch it)
            raise InputError(None, f"encoder.preset must be one of {', '.join(X26X_PRESETS)}, got {self.preset!r}")
        ctx = av.CodecContext.create(str(self.codec), "w")
        ctx.width, ctx.height, ctx.pix_fmt = 64, 64, "yuv420p"
        ctx.time_base = Fraction(1, 30)
        ctx.options = {"preset": str(self.preset), "crf": str(self.crf)}
        av.logging.set_libav_level(av.logging.PANIC)  # the codec's own complaint would be a second line
        try:
            ctx.open()
        except Exception as err:
            what = f"preset={self.preset!r} crf={self.crf}"
            raise InputError(None, f"encoder: {self.codec} refuses {what} ({type(err).__name__})") from None
        finally:
            av.logging.set_libav_level(av.logging.INFO)  # FFmpeg's default
        return self
