"""Grids of experiments: compare, sweep, the local and Dask backends, figures, smoke, feasibility."""
