"""One experiment: the closed loop, its runner with the recorders, metrics, faults and summary."""
