"""Conducting a run: the swarm run, the conductor and its clocks, the fault desk, the reference runner."""
