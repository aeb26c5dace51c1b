"""``python -m fwstab.train``: the same as ``fwstab train`` (:mod:`fwstab.apps.train`)."""

from fwstab.apps.train import main

if __name__ == "__main__":
    main()
