"""``python -m fwstab.prepare``: the same as ``fwstab prepare`` (:mod:`fwstab.apps.prepare`)."""

from fwstab.apps.prepare import main

if __name__ == "__main__":
    main()
