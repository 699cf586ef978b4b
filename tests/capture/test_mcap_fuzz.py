"""A damaged session.mcap is read up to the damage or rejected with DummyarmError, never a traceback."""

import pytest
from dummyarm.errors import DummyarmError
from dummyarm.session import msgs
from dummyarm.session.mcapfile import McapSessionWriter
from dummyarm.session.mcapread import read
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st


@pytest.fixture(scope="module")
def good_mcap(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / "session.mcap"
    w = McapSessionWriter(path, 0)
    for i in range(300):
        w.raw("serial", bytes([2, 1, i % 256, 7, 0]), i * 10_000_000)
        w.write(
            msgs.JOINTS_TOPIC,
            msgs.JOINT_STATE[0],
            msgs.joint_state(i, ["a", "b"], [0.1, i * 1.0]),
            i * 10_000_000,
        )
        if i % 100 == 99:
            w.flush()
    w.close()
    return path.read_bytes()


def _read(tmp_path, data):
    p = tmp_path / "damaged.mcap"
    p.write_bytes(data)
    try:
        return read(p)
    except DummyarmError:
        return None


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    cut=st.integers(min_value=0, max_value=10**6),
    flips=st.lists(st.tuples(st.integers(0, 10**6), st.integers(1, 255)), max_size=4),
)
def test_truncated_or_flipped_files_are_read_up_to_the_damage_or_rejected(tmp_path, good_mcap, cut, flips):
    data = bytearray(good_mcap[: cut % (len(good_mcap) + 1)])
    for pos, xor in flips:
        if data:
            data[pos % len(data)] ^= xor
    contents = _read(tmp_path, bytes(data))
    if contents is not None:
        n = len(contents.topics.get(msgs.JOINTS_TOPIC, []))
        assert n <= 300
        if not flips and len(data) < len(good_mcap):
            assert not contents.complete and contents.problem


def test_an_intact_file_reads_completely(tmp_path, good_mcap):
    contents = _read(tmp_path, good_mcap)
    assert contents.complete and contents.problem is None
    assert len(contents.topics[msgs.JOINTS_TOPIC]) == 300
