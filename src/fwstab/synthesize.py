"""``python -m fwstab.synthesize``: the same as ``fwstab synthesize`` (:mod:`fwstab.apps.synthesize`)."""

from fwstab.apps.synthesize import main

if __name__ == "__main__":
    main()
