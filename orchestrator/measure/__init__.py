"""Measurement: the benchmark, the soak run and the HELICS co-simulation baseline."""
