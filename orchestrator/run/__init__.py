"""Running a swarm: up/join, launching, the conductor, the router, impairments, guards, outcomes, outputs,
bench/soak, credentials, the in-process reference runner and the scenario flags shared by the commands."""
