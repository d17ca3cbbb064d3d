"""Compile the control loop once, before any test and before pytest-xdist starts its workers:
numba caches it on disk, so the workers and the CLI runs that tests start as subprocesses
(with time limits) find it compiled, and no two processes compile it at the same time."""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    if hasattr(config, "workerinput"):  # an xdist worker: the controller compiled it already
        return
    from puma_contact.experiment.loop import Experiment
    from puma_contact.settings import resolve

    Experiment(resolve(overrides={"duration": 0.001})).simulate()
