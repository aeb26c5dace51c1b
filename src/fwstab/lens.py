"""``python -m fwstab.lens``: the same as ``fwstab lens`` (:mod:`fwstab.apps.lens`)."""

from fwstab.apps.lens import main

if __name__ == "__main__":
    main()
