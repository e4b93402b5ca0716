"""The compiled kernels' cache follows the sources: a change to any file of the package, even
a helper that a kernel in another file inlines, makes a fresh cache, so no stale machine code
runs; a NUMBA_CACHE_DIR the user set is kept."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from sim_backend.kernel_cache import SET_BY_US, sources_digest

KERNEL = """
import numba
from pkg.helper import scale

@numba.njit(cache=True)
def kernel(x):
    return scale(x)
"""
HELPER = """
import numba

@numba.njit(inline="always")
def scale(x):
    return x * {factor}
"""
RUN = """
import os, sys
sys.path.insert(0, {root!r})
from sim_backend.kernel_cache import SET_BY_US, sources_digest
from pathlib import Path
os.environ["NUMBA_CACHE_DIR"] = str(Path({cache!r}) / sources_digest(Path({root!r}) / "pkg"))
from pkg.kernel import kernel
print(kernel(3.0))
"""


def write_package(root: Path, factor: int) -> None:
    """A package whose kernel (kernel.py) inlines a helper of another file (helper.py)."""
    package = root / "pkg"
    package.mkdir(exist_ok=True)
    (package / "__init__.py").write_text("")
    (package / "kernel.py").write_text(KERNEL)
    (package / "helper.py").write_text(HELPER.format(factor=factor))


def run_kernel(root: Path, cache: Path) -> str:
    script = RUN.format(root=str(root), cache=str(cache))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_a_changed_helper_in_another_file_gets_a_fresh_cache(tmp_path):
    write_package(tmp_path, factor=2)
    cache = tmp_path / "cache"
    assert run_kernel(tmp_path, cache) == "6.0"
    assert run_kernel(tmp_path, cache) == "6.0"  # from the cache
    write_package(tmp_path, factor=5)  # only the helper's file changes
    assert run_kernel(tmp_path, cache) == "15.0"
    assert len(list(cache.iterdir())) == 2  # one cache per source version


def test_the_digest_covers_every_source_file_and_its_path(tmp_path):
    write_package(tmp_path, factor=2)
    first = sources_digest(tmp_path)
    (tmp_path / "pkg" / "helper.py").write_text(HELPER.format(factor=3))
    second = sources_digest(tmp_path)
    (tmp_path / "pkg" / "helper.py").rename(tmp_path / "pkg" / "helpers.py")
    assert len({first, second, sources_digest(tmp_path)}) == 3


def environment_after_import(**variables: str) -> str:
    """NUMBA_CACHE_DIR as a fresh interpreter sees it after importing sim_backend."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", SET_BY_US)}
    env |= variables
    script = "import os, sim_backend; print(os.environ['NUMBA_CACHE_DIR'])"
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True
    )
    return done.stdout.strip()


def test_the_package_caches_under_its_source_digest_unless_the_user_chose(tmp_path):
    import sim_backend

    digest = sources_digest(Path(sim_backend.__file__).parent)
    chosen = environment_after_import(KILOSTATION_KERNEL_CACHE=str(tmp_path))
    assert chosen == str(tmp_path / digest)
    assert environment_after_import(NUMBA_CACHE_DIR=str(tmp_path / "mine")) == str(
        tmp_path / "mine"
    )
    inherited = {"NUMBA_CACHE_DIR": str(tmp_path / "other"), SET_BY_US: str(tmp_path / "other")}
    again = environment_after_import(KILOSTATION_KERNEL_CACHE=str(tmp_path), **inherited)
    assert again == str(tmp_path / digest)  # a parent's choice, for its sources: worked out anew
