"""The thin Hydra entry point every app uses: ``main = hydra_app("synthesize")(synthesize)``.

Around ``@hydra.main`` it adds the project's error contract: a config problem (unknown key, unknown group
option, missing value) and any :class:`~fwstab.errors.FwstabError` are reported on one line,
``error: ...``, with exit status 2, instead of Hydra's multi-line report or a traceback. The overrides are
composed once up front with Hydra's compose API to find config errors (for a ``-m`` sweep, with the first
value of each swept key); then Hydra runs as usual (multirun, launchers, output folders).
"""

from __future__ import annotations

import functools
import inspect
import os
import sys
from collections.abc import Callable
from typing import Any

import hydra
from omegaconf import DictConfig

from fwstab.errors import cli_errors, stop_on_sigterm
from fwstab.utils.console import install_console
from fwstab.utils.torch_threads import limit_torch_threads

CONFIG_MODULE = "fwstab.conf"


def _first_values(args: list[str]) -> list[str]:
    from hydra.core.override_parser.overrides_parser import OverridesParser

    out = []
    for o in OverridesParser.create().parse_overrides(args):
        if o.is_hydra_override():
            continue
        if o.is_sweep_override():
            first = next(iter(o.sweep_string_iterator()))
            out.append(f"{o.get_key_element()}={first}")
        else:
            out.append(o.input_line)
    return out


def check_overrides(config_name: str, args: list[str]) -> str | None:
    """The one-line config error the overrides ``args`` would cause, or None."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    try:
        overrides = _first_values(args)
        if (config_name, tuple(overrides)) in _COMPOSED:  # composed already in this process (a launcher's check)
            return None
        GlobalHydra.instance().clear()
        with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
            compose(config_name, overrides=overrides)
    except Exception as err:  # hydra raises several types; any of them is a config error here
        msgs = [" ".join(str(e).split()) for e in (err, err.__cause__) if e is not None and str(e)]
        return "config: " + " — ".join(dict.fromkeys(msgs))
    finally:
        GlobalHydra.instance().clear()
    return None


#: the (config, overrides) composed without an error in this process: :func:`check_overrides` need not again
_COMPOSED: set[tuple[str, tuple[str, ...]]] = set()


def compose_config(config_name: str, overrides: list[str], return_hydra_config: bool = False) -> DictConfig:
    """An app's config composed in-process (Hydra's compose API), inside a running app or outside one;
    ``return_hydra_config``: with its ``hydra`` node (``hydra.runtime.choices``: the group options chosen)."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        cfg = compose(config_name, overrides=overrides, return_hydra_config=return_hydra_config)
    else:
        with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
            cfg = compose(config_name, overrides=overrides, return_hydra_config=return_hydra_config)
    _COMPOSED.add((config_name, tuple(overrides)))
    return cfg


#: Hydra's options that take a value (the next argument is not an override)
_VALUE_OPTIONS = {"--cfg", "-c", "--package", "-p", "--config-path", "-cp", "--config-name", "-cn", "--config-dir"}
_VALUE_OPTIONS |= {"-cd", "--experimental-rerun", "--info", "-i"}


def _overrides_start(argv: list[str]) -> int:
    """Where an extra override goes in ``argv``: beside the others (argparse takes the overrides as one run of
    positionals, so ``<override> -m <override>`` or ``<override> --help`` plus one more at the end fail)."""
    for i in range(1, len(argv)):
        if not argv[i].startswith("-") and argv[i - 1] not in _VALUE_OPTIONS:
            return i
    return len(argv)


#: the dependencies whose deprecation notices and routine information are noise to a user of the apps
NOISY = r"(lightning|lightning_fabric|pytorch_lightning|torch|kornia|hydra|omegaconf|matplotlib)(\..*)?"


def quiet_dependencies() -> None:
    """The apps' filter of their dependencies' noise: deprecation / future warnings raised inside them, and
    Lightning's information lines (GPU / TPU availability, tips); their warnings proper still show."""
    import logging
    import warnings

    for category in (DeprecationWarning, FutureWarning, PendingDeprecationWarning):
        warnings.filterwarnings("ignore", category=category, module=NOISY)
    for name in ("lightning.pytorch", "lightning.fabric", "lightning_fabric", "pytorch_lightning"):
        logging.getLogger(name).setLevel(logging.WARNING)


def hydra_app(
    config_name: str, torch_threads: int | None = 1
) -> Callable[[Callable[[DictConfig], Any]], Callable[[], None]]:
    """Decorate ``fn(cfg)`` into a ``main()`` for ``python -m fwstab.<app>``.

    ``torch_threads``: the data-processing apps run many small torch ops (geometry on a few thousand
    points), for which intra-op threads only add overhead, and on a loaded machine OpenMP's spinning threads
    make them many times slower (README, "Setting up"). So these apps use one thread unless
    ``OMP_NUM_THREADS`` says otherwise (set when torch is first imported: :mod:`fwstab.utils.torch_threads`);
    ``None`` keeps torch's default (training).
    """

    def deco(fn: Callable[[DictConfig], Any]) -> Callable[[], None]:
        @hydra.main(version_base="1.3", config_path=f"pkg://{CONFIG_MODULE}", config_name=config_name)
        def _run(cfg: DictConfig) -> None:
            # here, in the job: a launcher's job may run in a process of its own (joblib, Slurm)
            if torch_threads is not None and "OMP_NUM_THREADS" not in os.environ:
                limit_torch_threads(torch_threads)  # now, or when torch is first imported (a classical run: never)
            install_console()  # after Hydra has configured logging for the job
            quiet_dependencies()
            with cli_errors():
                fn(cfg)

        @functools.wraps(fn)
        def main() -> None:
            stop_on_sigterm()
            with cli_errors():  # Ctrl-C / SIGTERM before the job starts: one line too
                args = [a for a in sys.argv[1:] if not a.startswith("-")]
                if not any(a in ("--help", "-h", "--hydra-help", "--info", "--cfg", "-c") for a in sys.argv[1:]):
                    problem = check_overrides(config_name, args)
                    if problem is not None:
                        print(f"error: {problem}", file=sys.stderr)
                        raise SystemExit(2)
                if not any(a.startswith("hydra.job.name=") for a in sys.argv[1:]):
                    # the task function lives here, so Hydra would name every app "app"
                    sys.argv.insert(_overrides_start(sys.argv), f"hydra.job.name={config_name}")
                if any(a in ("--help", "-h") for a in sys.argv[1:]):
                    doc = sys.modules[fn.__module__].__doc__ or ""
                    print(inspect.cleandoc(doc) + "\n" if doc else "", end="")
                _run()

        return main

    return deco
