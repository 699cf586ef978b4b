"""Fixtures: one capture session over the real wire paths, shared by the read-back tests."""

import pytest

from tests.support.capture_helpers import at_least, capture


@pytest.fixture(scope="module")
def fri_session(tmp_path_factory):
    out = tmp_path_factory.mktemp("fri") / "session"
    result = capture(out, "fri", at_least(dummy_samples=200, robot_samples=200))
    return out, result
