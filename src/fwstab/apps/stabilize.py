r"""``fwstab stabilize input=<clip dir | video> method=<name> out=<file.mp4>`` (SPEC 5.8, 9).

Examples::

    fwstab stabilize input=data/synth-small/clips/roll-0000 out=roll.mp4
    fwstab stabilize input=data/synth-small/clips/roll-0000 method=plain3d warp/zoom=fixed \
        side_by_side=true out=roll-plain3d.mp4
    fwstab stabilize input=flight.mp4 imu=gyro.csv lens=walksnail.json out=flight-stab.mp4
    fwstab stabilize input=flight.mp4 method=vidstab out=flight-vidstab.mp4   # needs ffmpeg

The app only composes: ``cfg.method`` -> a method (:func:`fwstab.methods.build_method`), the other keys ->
:class:`~fwstab.stabilize.options.StabilizeOptions`, then :func:`~fwstab.stabilize.api.stabilize_source`
(what it does, its outputs and its bad-input rules are described there).
"""

from __future__ import annotations

import gc

from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import compose_config, hydra_app
from fwstab.errors import InputError
from fwstab.methods import ExternalMethod, Method, build_method
from fwstab.stabilize.api import StabilizeResult, stabilize_source
from fwstab.stabilize.options import StabilizeOptions, options_from_config


def stabilize(cfg: DictConfig) -> StabilizeResult:
    """Stabilize ``cfg.input`` to ``cfg.out`` (see ``conf/stabilize.yaml``)."""
    for key in ("input", "out"):
        if OmegaConf.is_missing(cfg, key) or cfg[key] in (None, ""):
            raise InputError(None, f"{key}=<path> is required")
    options = options_from_config(cfg)
    method = build_method(cfg.method)
    # a one-shot process: what is alive now (modules, the method) lives to the end; frozen, the collector no
    # longer walks it on every full collection the transcode's short-lived objects trigger
    gc.freeze()
    return stabilize_source(str(cfg.input), method, str(cfg.out), options)


def method_and_options(overrides: list[str] | tuple[str, ...] = ()) -> tuple[Method | ExternalMethod, StabilizeOptions]:
    """The method and options the app composes for ``overrides`` (Hydra syntax: ``method=plain3d``,
    ``warp/zoom=fixed``, ``encoder.crf=20``; no ``input``/``out``), for Python callers that take their
    settings from ``conf/stabilize.yaml``."""
    cfg = compose_config("stabilize", list(overrides))
    return build_method(cfg.method), options_from_config(cfg)


def options_for(overrides: list[str] | tuple[str, ...] = ()) -> StabilizeOptions:
    """The options alone (no method built), as :func:`method_and_options` composes them."""
    return options_from_config(compose_config("stabilize", list(overrides)))


main = hydra_app("stabilize")(stabilize)
