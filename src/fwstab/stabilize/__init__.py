"""Stabilize a flight (SPEC 5.8, 9): ``fwstab stabilize input=... method=... out=...``.

- :mod:`fwstab.stabilize.api`: :func:`stabilize_source`, the library API (input, sync, method, zoom, warp,
  outputs, bad-input rules);
- :mod:`fwstab.stabilize.options`: its typed options (:class:`StabilizeOptions`, :class:`WarpOptions`;
  :class:`~fwstab.io.encoder.EncoderSettings`);
- :mod:`fwstab.apps.stabilize`: the Hydra app composing them from ``conf/stabilize.yaml``;
- :mod:`fwstab.stabilize.batch`: many flights in one run (``input=<folder | glob> out=<folder>``): which
  inputs, their logs, their outputs (the summary's rows: :mod:`fwstab.stabilize.summary`);
- :mod:`fwstab.stabilize.autosync`: the IMU offset when none is given;
- :mod:`fwstab.stabilize.pipeline`: streaming decode -> warp -> encode in threads (YUV 4:2:0 planes warped
  directly, audio remuxed, atomic output).

The methods themselves live in :mod:`fwstab.methods`; the input (:class:`~fwstab.data.source.Source`) in
:mod:`fwstab.data.source`.
"""

from fwstab.io.encoder import EncoderSettings
from fwstab.stabilize.api import StabilizeResult, stabilize_source
from fwstab.stabilize.options import StabilizeOptions, WarpOptions

__all__ = ["EncoderSettings", "StabilizeOptions", "StabilizeResult", "WarpOptions", "stabilize_source"]
