"""Hypothesis profiles: "ci" replays the same examples on every run, "dev" explores new ones.

"ci" is loaded when the environment variable CI is set (``.ci/run`` runs with CI=true), "dev"
otherwise; HYPOTHESIS_PROFILE names either one instead. A test's own ``@settings`` (such as
``max_examples``) still applies on top of the profile.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import pytest
from hypothesis import HealthCheck, settings

PROFILES = ("ci", "dev")

# derandomize: the examples follow from each test alone, so a CI run cannot fail by chance
# (it also keeps no example database). too_slow is a wall-clock check, so it is off too.
settings.register_profile(
    "ci",
    settings.get_profile("default"),
    derandomize=True,
    print_blob=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", settings.get_profile("default"))  # a fresh random search


def profile_name(environ: Mapping[str, str]) -> str:
    """The profile to load: HYPOTHESIS_PROFILE if set, else "ci" if CI is set, else "dev"."""
    name = environ.get("HYPOTHESIS_PROFILE") or ("ci" if environ.get("CI") else "dev")
    if name not in PROFILES:
        raise pytest.UsageError(f"HYPOTHESIS_PROFILE={name!r}: the profiles are ci and dev")
    return name


settings.load_profile(profile_name(os.environ))


@pytest.fixture(scope="session")
def ray_cluster():
    """One local Ray of two CPUs for the whole test session (Ray takes seconds to start);
    executors find it running and use it as it is."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="session", autouse=True)
def build_folders(tmp_path_factory):
    """C builds go to fresh folders: the native runtime's library cache, and the firmware
    build folder the program registry reads (a checkout's own builds never leak in)."""
    from sim_backend.native.build import CACHE_ENV
    from sim_backend.programs.builds import BUILD_ENV

    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(CACHE_ENV, str(tmp_path_factory.mktemp("native-cache")))
        patch.setenv(BUILD_ENV, str(tmp_path_factory.mktemp("firmware-build")))
        yield
