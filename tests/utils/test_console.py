"""The apps' console: INFO on stdout as it is, WARNING / ERROR on stderr with a lower-case prefix."""

import subprocess
import sys

SCRIPT = """
import logging
from fwstab.utils.console import install_console
install_console()
install_console()  # idempotent: one handler
log = logging.getLogger("fwstab.stabilize.api")
log.info("wrote o.mp4")
log.warning("12 frames need more zoom")
log.error("bad")
logging.getLogger("fwstab").debug("hidden")
"""


def test_console_routes_levels_to_their_streams_once():
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "wrote o.mp4\n"
    assert r.stderr == "warning: 12 frames need more zoom\nerror: bad\n"
