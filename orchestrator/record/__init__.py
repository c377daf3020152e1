"""Recording a run: the MCAP recorder process, reading recordings back, replaying them as trajectories."""
