"""``python -m fwstab.benchmark_training``: ``fwstab benchmark training`` (:mod:`fwstab.benchmark.training`)."""

from fwstab.benchmark.training import main

if __name__ == "__main__":
    main()
