"""What drives a Backend: the calibration procedures, trials, and the matched trial's comparison.

``calibration``: who is who, motors, distance tables, over any backend (their profiles and
models live in the top-level ``calibration`` package); ``trials``: trial specs, running a
trial, the simulated ensemble, the matched trial; ``matching``: comparing a real run with the
ensemble; ``recording``: the Rerun recordings of trials. Imports no application module.
"""
