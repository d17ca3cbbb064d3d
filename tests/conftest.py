"""Compile the control loop once before the tests: numba caches it on disk, so the CLI runs
that tests start as subprocesses (with time limits) find it compiled."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def compiled_loop() -> None:
    from puma_contact.experiment.loop import Experiment
    from puma_contact.settings import resolve

    Experiment(resolve(overrides={"duration": 0.001})).simulate()
