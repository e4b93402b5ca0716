"""Parameter sweeps: a grid or a list of swarm studies, summarised in one table."""
