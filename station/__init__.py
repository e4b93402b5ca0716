"""kilostation: a hardware-in-the-loop lab control station for Kilobot swarms."""

__version__ = "0.1.0"
