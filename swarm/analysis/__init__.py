"""Analysis of a run: trajectories, metrics and the paper's design conditions."""
