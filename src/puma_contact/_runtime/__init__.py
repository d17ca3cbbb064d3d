"""What runs before and beside the package: numba's cache kept in step with the sources
(`compile_cache`) and the signals held while the command line loads (`early`). Private; it
imports nothing of the package, so that `puma_contact/__init__.py` can load it first."""
