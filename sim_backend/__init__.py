"""Everything simulated: the particle study, the Kilobot world, the virtual lab."""

from sim_backend.kernel_cache import configure as _configure_kernel_cache

_configure_kernel_cache()  # before any kernel is compiled or loaded
