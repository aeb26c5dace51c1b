"""The command-line apps, one module per ``fwstab <command>`` (a thin ``@hydra.main`` over a plain function that
Python callers can use too): ``synthesize``, ``import_recording`` (``fwstab import``), ``prepare``, ``sync``,
``train`` (with ``final_eval``, its evaluation after training), ``evaluate``, ``stabilize``, ``lens``,
``export_weights``; the benchmarks are :mod:`fwstab.benchmark`. Each app's config is ``conf/<name>.yaml``;
:mod:`fwstab.apps.hydra_app` gives every app the project's error contract (one ``error:`` line, exit 2)."""
