"""Launching a run's processes: the child commands, the router, guards, output paths, signals, security."""
