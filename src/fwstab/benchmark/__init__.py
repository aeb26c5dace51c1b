"""The benchmarks, each a ``fwstab benchmark <name>`` command: ``suite`` (the default; the paper's tables and
figures over a dataset split, :mod:`~fwstab.benchmark.suite`, written by :mod:`~fwstab.benchmark.report`),
``throughput`` (whole ``stabilize`` processes against the ``ffmpeg`` CLI, :mod:`~fwstab.benchmark.throughput`
with :mod:`~fwstab.benchmark.process`), ``training`` (training-step speed, :mod:`~fwstab.benchmark.training`)."""
