"""``python -m fwstab.sync``: the same as ``fwstab sync`` (:mod:`fwstab.apps.sync`)."""

from fwstab.apps.sync import main

if __name__ == "__main__":
    main()
