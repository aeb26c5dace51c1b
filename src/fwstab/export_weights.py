"""``python -m fwstab.export_weights``: the same as ``fwstab export-weights`` (:mod:`fwstab.apps.export_weights`)."""

from fwstab.apps.export_weights import main

if __name__ == "__main__":
    main()
