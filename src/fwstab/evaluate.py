"""``python -m fwstab.evaluate``: the same as ``fwstab evaluate`` (:mod:`fwstab.apps.evaluate`)."""

from fwstab.apps.evaluate import main

if __name__ == "__main__":
    main()
