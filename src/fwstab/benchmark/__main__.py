"""``python -m fwstab.benchmark``: ``fwstab benchmark`` (the suite, :mod:`fwstab.benchmark.suite`)."""

from fwstab.benchmark.suite import main

if __name__ == "__main__":
    main()
