"""Trials: specs, the runner, outputs (trajectory, recording, summary)."""
