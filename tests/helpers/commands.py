"""The console scripts (``tiltquad``, ``dask``) of the interpreter running the tests."""

from __future__ import annotations

import os
import shutil
import sys
import sysconfig
from pathlib import Path


def console_script(name: str) -> str:
    """The path of console script ``name`` installed for ``sys.executable``: looked up next to
    the interpreter, then in its install scheme's scripts folder (e.g. ``/usr/local/bin`` for
    Debian's ``/usr/bin/python3``), then on ``PATH``; the folder of the interpreter if none has
    it (the caller's ``is_file`` check or run then names the missing command)."""
    here = Path(sys.executable).parent
    folders = (str(here), sysconfig.get_path("scripts"), os.environ.get("PATH", ""))
    return shutil.which(name, path=os.pathsep.join(f for f in folders if f)) or str(here / name)
