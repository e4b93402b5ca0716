"""The simulator: everything simulated, and nothing of the station's interface.

``pso``: the particle study; ``world``: the vectorised Kilobot world; ``controllers`` and
``native``: the robot programs it runs (Python and C on the host); ``programs``: the program
registry; ``study``, ``sweep``, ``executors``: Monte-Carlo studies over seeded chunks;
``virtual_lab``: the virtual OHC, the physical world with its hidden truths and the virtual
camera. (The station's ``sim`` backend over this world is ``station.backend.sim``.)
"""

from sim_backend.kernel_cache import configure as _configure_kernel_cache

_configure_kernel_cache()  # before any kernel is compiled or loaded
