"""The typed options of :func:`fwstab.stabilize.api.stabilize_source` (defaults as ``conf/stabilize.yaml``).

The Hydra app builds them from its config with :func:`options_from_config` (a typo is one error line naming
the key); Python callers construct them directly, e.g.
``StabilizeOptions(overwrite=True, path_plot=False, warp=WarpOptions(kernel="opencv"))``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from omegaconf import DictConfig, OmegaConf

from fwstab.config import to_dataclass
from fwstab.errors import FwstabError, InputError
from fwstab.io.encoder import EncoderSettings
from fwstab.warp.zoom import ZoomPolicy

SYNC_MODES = ("auto", "meta")


@dataclass(frozen=True)
class WarpOptions:
    """The shared warp: ``kernel`` (auto | native | opencv), ``rows`` real-camera rows sampled per frame
    (rolling shutter), ``map_step`` (px coarse-map grid, a multiple of 4, or "auto"), ``map_sparse`` (the
    geometry on every n-th coarse point, or "auto"), ``fixed_point`` (OpenCV kernel: CV_16SC2 maps),
    ``batch`` (frames per coarse-map batch), ``lens_correction`` (0..1: 1 = rectilinear output, 0 = the
    input's own projection, :class:`fwstab.warp.core.OutputLens`), ``zoom`` (a zoom policy from
    ``conf/warp/zoom``; None = adaptive with its defaults)."""

    kernel: str = "auto"
    rows: int = 17
    map_step: int | str = "auto"
    map_sparse: int | str = "auto"
    fixed_point: bool = False
    batch: int = 8
    lens_correction: float = 1.0
    zoom: ZoomPolicy | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.lens_correction) <= 1.0:
            raise InputError(None, f"warp.lens_correction must be in [0, 1], got {self.lens_correction}")
        if not _is_int(self.rows) or self.rows < 2:
            raise InputError(None, f"warp.rows must be an integer >= 2 (rows sampled per frame), got {self.rows!r}")
        if self.map_step != "auto" and (not _is_int(self.map_step) or self.map_step <= 0 or self.map_step % 4):
            raise InputError(None, f"warp.map_step must be auto or a positive multiple of 4, got {self.map_step!r}")
        if self.map_sparse != "auto" and (not _is_int(self.map_sparse) or self.map_sparse < 1):
            raise InputError(None, f"warp.map_sparse must be auto or an integer >= 1, got {self.map_sparse!r}")
        if not _is_int(self.batch) or self.batch < 1:
            raise InputError(None, f"warp.batch must be an integer >= 1, got {self.batch!r}")


@dataclass(frozen=True)
class StabilizeOptions:
    """Everything :func:`~fwstab.stabilize.api.stabilize_source` needs besides the input, the method and the
    output; see ``conf/stabilize.yaml`` for each key. ``imu``, ``lens`` (bare video), ``orientation``,
    ``readout`` and ``time_offset`` (overrides of a clip's ``meta.yaml``) describe the input when it is given
    as a path (:data:`INPUT_KEYS`); an already loaded :class:`~fwstab.data.source.Source` carries them itself,
    and ``sync`` then decides whether its offset is kept (``"meta"``) or estimated (``"auto"``)."""

    imu: str | None = None
    frames: str | None = None
    lens: Any = None
    orientation: str | None = None
    readout: float | None = None
    time_offset: float | None = None
    sync: str = "auto"
    repair: str = "auto"
    sync_window_s: float | None = 10.0
    sync_pairs: int | None = 300
    overwrite: bool = False
    allow_partial: bool = False
    allow_eis: bool = False
    coverage_tolerance: float | None = None
    output_size: Any = None
    audio: bool = True
    side_by_side: bool = False
    side_by_side_scale: float = 0.5
    path_plot: bool = True
    stream_path: bool = False
    queue_size: int = 4
    opencv_threads: int | None = 1
    torch_threads: int | None = 1
    horizon_lock: float = 0.0
    pitch_lock: float = 0.0
    warp: WarpOptions = field(default_factory=WarpOptions)
    encoder: EncoderSettings = field(default_factory=EncoderSettings)

    def __post_init__(self) -> None:
        if self.sync not in SYNC_MODES:
            raise InputError(None, f"sync must be auto or meta, got {self.sync!r}")
        if self.repair not in ("auto", "off"):
            raise InputError(None, f"repair must be auto or off, got {self.repair!r}")
        check_sync_pairs(self.sync_pairs)
        scale = self.side_by_side_scale
        if isinstance(scale, bool) or not isinstance(scale, int | float) or not 0.05 <= float(scale) <= 4.0:
            raise InputError(None, f"side_by_side_scale must be in [0.05, 4], got {scale!r}")
        if not _is_int(self.queue_size) or self.queue_size < 1:
            raise InputError(None, f"queue_size must be an integer >= 1, got {self.queue_size!r}")
        for name in ("horizon_lock", "pitch_lock"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not 0.0 <= float(v) <= 1.0:
                raise InputError(None, f"{name} must be in [0, 1], got {v!r}")


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def check_sync_pairs(max_pairs: Any) -> None:
    """One error line unless ``max_pairs`` (``sync_pairs``) is None or an integer of at least 10."""
    if max_pairs is not None and not (isinstance(max_pairs, int) and max_pairs >= 10):
        raise InputError(None, f"sync_pairs must be at least 10 or null, got {max_pairs}")


#: the options that describe the input (given to :func:`~fwstab.data.source.load_source`)
INPUT_KEYS = ("imu", "frames", "lens", "orientation", "readout", "time_offset")
#: the app's config keys that are not options
APP_KEYS = ("input", "out", "method", "hydra", "batch")


def options_from_config(cfg: DictConfig) -> StabilizeOptions:
    """:class:`StabilizeOptions` from the stabilize app's config (its ``warp.zoom`` instantiated)."""
    from hydra.utils import instantiate

    node = OmegaConf.to_container(cfg, resolve=True)
    for k in APP_KEYS:
        node.pop(k, None)
    warp = dict(node.pop("warp", {}) or {})
    zoom = warp.pop("zoom", None)
    opts = to_dataclass(StabilizeOptions, node, "stabilize")
    wopts = to_dataclass(WarpOptions, warp, "stabilize.warp")
    from hydra.errors import InstantiationException

    try:
        policy = None if zoom is None else instantiate(zoom)
    except InstantiationException as err:
        cause = err.__cause__ or err.__context__
        if isinstance(cause, FwstabError):
            raise cause from None
        raise
    if policy is not None and not isinstance(policy, ZoomPolicy):
        raise InputError(None, f"warp.zoom: {type(policy).__name__} is not a zoom policy (conf/warp/zoom/)")
    return replace(opts, warp=replace(wopts, zoom=policy))
