"""Grids of experiments: compare, sweep, the local and Dask backends, figures, smoke, feasibility."""

import os


def default_jobs() -> int:
    """Worker processes of a grid by default: one per core. Here, not in backends.py, so that
    the command line's --help imports no simulation."""
    return os.cpu_count() or 1
