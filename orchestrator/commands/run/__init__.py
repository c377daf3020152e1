"""Commands that start a run or one of its processes, and those that act on a running swarm."""
