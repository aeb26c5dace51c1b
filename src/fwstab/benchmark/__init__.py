"""The benchmarks, each a ``fwstab benchmark <name>`` command: ``suite`` (the default; the paper's tables and
figures over a dataset split, :mod:`~fwstab.benchmark.suite`, written by :mod:`~fwstab.benchmark.report`),
``throughput`` (whole ``stabilize`` processes against the ``ffmpeg`` CLI, :mod:`~fwstab.benchmark.throughput`
with :mod:`~fwstab.benchmark.process`), ``training`` (training-step speed, :mod:`~fwstab.benchmark.training`).

The path-level ones render no video and score the ground truth of planned paths on synthetic clips
(:mod:`~fwstab.benchmark.pathlevel`): ``paths`` (:mod:`~fwstab.benchmark.paths`), ``oracle`` (the bound inside a
crop budget, :mod:`~fwstab.benchmark.oracle`), ``bands`` (:mod:`~fwstab.benchmark.bands`), ``floor`` (the sensing
floor, :mod:`~fwstab.benchmark.floor`). Beside them: ``sync`` (the offset estimate's error,
:mod:`~fwstab.benchmark.sync`), ``phases`` (one stabilize run's timeline, :mod:`~fwstab.benchmark.phases`),
``exact-stability`` (:mod:`~fwstab.benchmark.exact_stability`) and ``objective`` (the training losses against the
ground truth, :mod:`~fwstab.benchmark.objective`)."""
