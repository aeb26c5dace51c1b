"""``python -m fwstab.live``: the same as ``fwstab live`` (:mod:`fwstab.apps.live`)."""

from fwstab.apps.live import main

if __name__ == "__main__":
    main()
