"""The agent's clocks: the lockstep and realtime loops and the process priority they run at."""
