"""``python -m fwstab.stabilize``: the same as ``fwstab stabilize`` (:mod:`fwstab.apps.stabilize`)."""

from fwstab.apps.stabilize import main

if __name__ == "__main__":
    main()
