"""Shared twin runs: one physics-only identification per length pair, reused by the shape tests."""

from __future__ import annotations

import pytest
from dummyarm import params as hw
from dummyarm.twin.sim import Twin

# Time-compressed law for tests: the motion is quasi-static (docs/twin.md), so the path shape is
# that of the paper's 2.5 % speed while the run takes seconds.
TEST_SPEED_FRACTION = 0.4


@pytest.fixture(scope="session")
def paper_run():
    twin = Twin(hw.load().with_lengths(300.0, 200.0), speed_fraction=TEST_SPEED_FRACTION)
    return twin, twin.scripted_lift()
