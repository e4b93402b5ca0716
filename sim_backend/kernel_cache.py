"""Where numba caches the compiled kernels: one folder per version of sim_backend's sources.

numba reuses a kernel's cached machine code as long as the kernel's own file is unchanged, so
a kernel that inlines a helper from another file would run the old helper after that file
changed, with no error. Keying the cache folder by a hash of every Python source of the
package makes any change start a fresh cache. The folder is under the user's cache directory
(``$XDG_CACHE_HOME`` or ``~/.cache``, then ``kilostation/kernels/<hash>``; ``$KILOSTATION_KERNEL_CACHE``
moves it); a ``NUMBA_CACHE_DIR`` the user set wins, and an unwritable folder makes numba fall
back to caching next to the sources.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
ROOT_VARIABLE = "KILOSTATION_KERNEL_CACHE"
SET_BY_US = "KILOSTATION_KERNEL_CACHE_SET"  # the NUMBA_CACHE_DIR configure() chose, for children


def sources_digest(root: Path = PACKAGE) -> str:
    """A short hash of every ``.py`` file below ``root``: their paths and contents."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_root() -> Path:
    """The folder that holds one kernel cache per source version."""
    if os.environ.get(ROOT_VARIABLE):
        return Path(os.environ[ROOT_VARIABLE])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "kilostation" / "kernels"


def configure() -> Path | None:
    """Point numba's cache at this source version's folder (also for child processes, through
    the environment); None when the user set ``NUMBA_CACHE_DIR`` themselves. A child that
    inherited the folder a parent chose works it out again: it may run other sources."""
    chosen = os.environ.get("NUMBA_CACHE_DIR")
    if chosen and chosen != os.environ.get(SET_BY_US):
        return None
    folder = cache_root() / sources_digest()
    os.environ["NUMBA_CACHE_DIR"] = os.environ[SET_BY_US] = str(folder)
    if "numba" in sys.modules:  # numba read its configuration already: tell it directly
        from numba.core import config

        config.CACHE_DIR = str(folder)
    return folder
