"""The PC -> overhead-controller (OHC) serial protocol and the robots' message formats.

- ``packets``: the 132-byte packets (frozen dataclasses, validated when built) and their parser;
  ``decoder``: the OHC firmware's sliding-window rule over a byte stream.
- ``messages``, ``calib``, ``gps``, ``crc``: robot messages, calibration payloads, GPS entries.
- ``program``: Intel-HEX images in the robots' page layout; ``upload``: programming in passes.
- ``ports``, ``link``, ``pacing``: finding and driving the OHC; ``debug_serial``: robot output.

A leaf package: it imports nothing else of kilostation.
"""
