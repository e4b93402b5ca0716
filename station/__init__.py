"""kilostation: a hardware-in-the-loop lab control station for Kilobot swarms.

Three layers, each importing only those below it (``tests/test_import_rules.py``):
``station.backend`` (the controller interface, its backends and the one opener),
``station.procedures`` (what drives a Backend: calibration, trials, the matched trial) and
``station.apps`` (the command line, the panel, the demo). ``errors`` and ``outputs`` are
shared by all three.
"""

__version__ = "0.1.0"
