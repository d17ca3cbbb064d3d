"""The numpy implementation of the loop, plant and controllers as it stood before the compiled
fast path (issue 12), kept only as the reference that the equivalence tests compare the
fast path against, tick by tick and step by step. Not used by the package."""
