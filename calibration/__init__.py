"""Calibration data and models: robot profiles, motor and IR models, the message model, and
their mapping into the simulator. It imports no station module (the procedures that measure
them live in ``station.procedures.calibration``)."""
