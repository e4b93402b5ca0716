"""Trials: specs, running one on any backend, its outputs (trajectory, recording, summary),
the simulated ensemble and the matched trial."""
