r"""``fwstab import``: import one recording (video + IMU log) as a clip folder (SPEC 3).

Examples::

    fwstab import import_format=gcsv imu=flight.gcsv video=flight.mp4 lens=lens.json \
        out=data/flights/clips/flight-001
    fwstab import import_format=telemetry video=../shared/data/real/gopro-karma/karma.mp4 \
        'lens={model: fisheye, fx: 300, fy: 300, cx: 426.5, cy: 239.5, dist: [0, 0, 0, 0]}' out=clips/karma
    fwstab import import_format=csv imu=gyro.csv import_format.gyro_unit=deg/s video=v.mp4 ...

The format group (``conf/import_format/``) names the loader (``_target_``, a ``load_<fmt>`` of
:mod:`fwstab.data.importers`, partially applied with the format's own options); the common options are in
``conf/import.yaml``: ``video, lens, orientation, readout, time_offset`` become the
:class:`~fwstab.data.importers.RecordingOptions`, the others go to
:func:`~fwstab.data.importers.import_recording`. Unknown keys are refused.
Config and input errors are one line on stderr, exit status 2 (:mod:`fwstab.apps.hydra_app`).
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any

from hydra.utils import instantiate
from omegaconf import DictConfig, ListConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.data.importers import RecordingOptions, import_recording
from fwstab.errors import InputError

#: the other keys of ``conf/import.yaml`` passed on to :func:`import_recording`
IMPORT_KEYS = ("imu", "category", "licence", "overwrite", "coverage_tolerance")


def _plain(v: Any) -> Any:
    return OmegaConf.to_container(v, resolve=True) if isinstance(v, (DictConfig, ListConfig)) else v


def run_import(cfg: DictConfig) -> Path:
    """Import the recording described by ``cfg`` (see ``conf/import.yaml``); returns the clip folder."""
    if OmegaConf.is_missing(cfg, "out"):
        raise InputError(None, "out=<clip folder to write> is required")
    load = instantiate(cfg.import_format)
    options = RecordingOptions(**{f.name: _plain(cfg[f.name]) for f in fields(RecordingOptions)})
    search = instantiate(cfg.orientation_search) if cfg.orientation_search else None
    kw = {k: _plain(cfg[k]) for k in IMPORT_KEYS}
    out = import_recording(load, str(cfg.out), options, find_orientation=search, **kw)
    print(f"wrote clip {out}")
    return Path(out)


main = hydra_app("import")(run_import)


if __name__ == "__main__":
    main()
