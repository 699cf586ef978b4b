"""Fixtures: one capture session over the real wire paths, shared by the read-back tests."""

import pytest
from mcap.reader import make_reader

from tests.support.capture_helpers import at_least, capture

# The damage tests flip bits inside one MCAP chunk of several. The capture closes a chunk at each
# of its wall-clock flushes, so a loaded host, whose loop wakes late, puts the same samples in
# fewer chunks: the session is recorded again, twice as long, until it has this many.
MIN_CHUNKS = 3
MAX_SAMPLES = 3200


def _chunk_count(session_dir) -> int:
    with open(session_dir / "session.mcap", "rb") as f:
        return len(make_reader(f).get_summary().chunk_indexes)


@pytest.fixture(scope="module")
def fri_session(tmp_path_factory):
    samples = 200
    while True:
        out = tmp_path_factory.mktemp("fri") / "session"
        result = capture(out, "fri", at_least(dummy_samples=samples, robot_samples=samples))
        if _chunk_count(out) >= MIN_CHUNKS or samples >= MAX_SAMPLES:
            return out, result
        samples *= 2
