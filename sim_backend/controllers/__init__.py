"""Robot programs for the simulated world: the controller interface and the four thesis controllers."""
