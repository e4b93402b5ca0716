"""Fitting the simulator to a lab's own runs (``kilostation trial fit``): pure functions on arrays.

``priors`` names the parameters fitted and their priors, ``abc`` is sequential ABC (population
Monte Carlo with a tolerance schedule) over summary statistics, ``summaries`` computes those
statistics from aligned runs (matching's own measures), ``spec_file`` writes the fitted
spec, ``outputs`` the fit's files, ``tracks`` measures the robots' motion
from a real run's tracks, ``simulator`` runs a batch of parameter draws in one batched world,
``fit`` puts them together.
"""
