"""``python -m fwstab.benchmark_throughput``: ``fwstab benchmark throughput`` (:mod:`fwstab.benchmark.throughput`)."""

from fwstab.benchmark.throughput import main

if __name__ == "__main__":
    main()
