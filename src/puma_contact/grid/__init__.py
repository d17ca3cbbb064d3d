"""Grids of experiments: compare, sweep, the local and Dask backends, figures, smoke, feasibility."""

import os


def default_jobs() -> int:
    """Worker processes of a grid by default: one per core. Here, not in backends.py, so that
    the command line's --help imports no simulation."""
    return os.cpu_count() or 1


# tune's option lists, here so that the command line's help needs no optuna or numba.
# The metrics a tune can minimise (each a number every run computes).
OBJECTIVES = (
    "i_rse",
    "i_rse_joint",
    "i_rse_force",
    "force_rms",
    "force_max",
    "rms_e1",
    "rms_e2",
    "rms_e3",
    "settling_time",
    "saturation_share",
    "contact_lost_time",
)
RECORD = ("none", "metrics", "full")  # no recording | the best trial's | every trial's
# A grid's option lists, here for the same reason: backends.py and figures.py import numpy.
BACKENDS = ("local", "dask")  # a process pool on this machine | a Dask cluster
FORMATS = ("png", "svg", "pdf")  # of the figures
