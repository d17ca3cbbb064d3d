"""The numpy implementation of the loop, plant and controllers as it stood before the compiled
fast path (issue 12), kept only as the reference that the equivalence tests compare the
fast path against, tick by tick and step by step. Not used by the package.

Frozen: it is not edited to follow the package. A term added to a controller or the plant
since gets a closed-form test of its own (as in tests/control/test_arhfpc_parts.py), not a
copy here; the equivalence tests (tests/experiment/test_fast_path.py) compare only the
signals both record."""
