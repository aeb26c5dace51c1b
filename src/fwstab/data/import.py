"""``python -m fwstab.data.import``: the older name of :mod:`fwstab.data.import_app` (kept for scripts).

``import`` is a keyword, so this module cannot be imported by name; it only runs the app's ``main``.
"""

from fwstab.data.import_app import main

if __name__ == "__main__":
    main()
