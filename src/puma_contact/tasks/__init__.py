"""The tasks: desired joint and TCP trajectories and the desired force, with their derivatives."""
