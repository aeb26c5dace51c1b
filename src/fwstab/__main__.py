"""``python -m fwstab <command> ...``: the ``fwstab`` command (:mod:`fwstab.cli`)."""

from fwstab.cli import main

if __name__ == "__main__":
    main()
