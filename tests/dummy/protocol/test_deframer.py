"""The Deframer on streams split anywhere, with garbage, bit flips and random bytes."""

from __future__ import annotations

import contextlib
import random

from dummyarm.dummy import protocol as p
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.support.link_helpers import load_vectors

STREAM = b"".join(wire for _, wire, _ in load_vectors())
EXPECTED = [(n, f.get("error")) for n, _, f in load_vectors()]


def outcome(items: list) -> list[str]:
    return [i.decoded.type_name if isinstance(i, p.Accepted) else i.code.name for i in items]


def whole() -> list[str]:
    return outcome(list(p.Deframer().feed(STREAM)))


def test_the_vector_stream_decodes_in_order():
    want = [f["error"] if "error" in f else f["type"] for _, _, f in load_vectors()]
    assert whole() == want


def test_every_single_split_point_gives_the_same_frames():
    ref = whole()
    for cut in range(len(STREAM) + 1):
        d = p.Deframer()
        items = list(d.feed(STREAM[:cut])) + list(d.feed(STREAM[cut:]))
        assert outcome(items) == ref, cut


def test_byte_by_byte_feeding():
    d = p.Deframer()
    items = [i for b in STREAM for i in d.feed(bytes([b]))]
    assert outcome(items) == whole()
    assert d.counters["bytes"] == len(STREAM)


@given(st.lists(st.integers(0, len(STREAM)), max_size=20))
@settings(max_examples=100, deadline=None)
def test_random_chunking_gives_the_same_frames(cuts):
    cuts = sorted(set(cuts))
    d = p.Deframer()
    items, start = [], 0
    for c in [*cuts, len(STREAM)]:
        items += d.feed(STREAM[start:c])
        start = c
    assert outcome(items) == whole()


def samples(n: int, seq0: int = 0) -> list[bytes]:
    return [p.encode(p.Sample(10_000 * k, (k, 2 * k, 3, 4, 5, 1023), 10, 0), seq0 + k) for k in range(n)]


def test_attaching_mid_frame_rejects_the_fragment_then_resyncs():
    frames = samples(5)
    stream = b"".join(frames)[7:]  # start in the middle of frame 0
    items = list(p.Deframer().feed(stream))
    assert isinstance(items[0], p.Rejected)
    assert [i.decoded.seq for i in items[1:]] == [1, 2, 3, 4]


def test_garbage_between_frames_is_counted_and_never_a_sample():
    rng = random.Random(3)
    frames = samples(50)
    stream = bytearray()
    for k, f in enumerate(frames):
        stream += f
        if k % 5 == 2:
            stream += bytes(rng.randrange(1, 256) for _ in range(rng.randrange(1, 120))) + b"\x00"
    d = p.Deframer()
    items = list(d.feed(bytes(stream)))
    accepted = [i.decoded for i in items if isinstance(i, p.Accepted)]
    # A random run can pass COBS, but the CRC keeps it from being a sample (1 in 65536 chance;
    # the seed is fixed).
    assert [a.seq for a in accepted] == list(range(50))
    assert sum(isinstance(i, p.Rejected) for i in items) == 10


def test_every_single_bit_flip_is_caught_and_the_next_frame_survives():
    frames = samples(3)
    for byte in range(len(frames[1]) - 1):  # the delimiter itself is tested below
        for bit in range(8):
            bad = bytearray(frames[1])
            bad[byte] ^= 1 << bit
            items = list(p.Deframer().feed(frames[0] + bytes(bad) + frames[2]))
            seqs = [i.decoded.seq for i in items if isinstance(i, p.Accepted)]
            assert seqs == [0, 2], (byte, bit)


def test_a_lost_delimiter_costs_the_two_frames_it_joined():
    frames = samples(4)
    stream = frames[0] + frames[1][:-1] + frames[2] + frames[3]
    items = list(p.Deframer().feed(stream))
    assert [i.decoded.seq for i in items if isinstance(i, p.Accepted)] == [0, 3]


def test_an_endless_run_without_delimiter_stays_bounded_and_reports_too_long():
    d = p.Deframer()
    for _ in range(100):
        assert list(d.feed(b"\x11" * 1000)) == []
    assert d.pending_bytes > 0 and len(d._pending) <= p.frames.MAX_ENCODED
    items = list(d.feed(b"\x00" + samples(1)[0]))
    assert outcome(items) == ["TOO_LONG", "SAMPLE"]


frame_values = st.one_of(
    st.builds(
        p.Sample,
        st.integers(0, 2**32 - 1),
        st.tuples(*[st.integers(0, 4095)] * 6),
        st.sampled_from([10, 11, 12]),
        st.integers(0, 31),
    ),
    st.builds(p.Pong, st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1)),
    st.builds(p.Error, st.integers(0, 255), st.integers(0, 255)),
    st.builds(p.SetRate, st.integers(0, 65535)),
    st.builds(p.SetDeviceId, st.integers(0, 2**32 - 1)),
    st.builds(
        p.WriteCal,
        st.just(1),
        st.tuples(*[st.tuples(st.floats(width=32), st.floats(width=32, allow_nan=False))] * 6),
    ),
    st.builds(p.Start),
    st.builds(p.GetStats),
)


@given(st.lists(st.tuples(frame_values, st.integers(0, 65535)), min_size=1, max_size=20))
@settings(max_examples=200, deadline=None)
def test_round_trip(frames):
    wire = b"".join(p.encode(f, s) for f, s in frames)
    items = list(p.Deframer().feed(wire))
    got = [(i.decoded.frame, i.decoded.seq) for i in items]
    assert [(repr(f), s) for f, s in got] == [(repr(f), s) for f, s in frames]  # repr: NaN == NaN


@given(st.binary(max_size=600), st.lists(st.integers(1, 600), max_size=10))
@settings(max_examples=300, deadline=None)
def test_random_bytes_only_ever_give_typed_results(data, cuts):
    d = p.Deframer()
    start = 0
    for c in [*sorted(cuts), len(data)]:
        for item in d.feed(data[start:c]):
            assert isinstance(item, p.Accepted | p.Rejected)
            if isinstance(item, p.Rejected):
                assert isinstance(item.error, p.FrameError)
                assert isinstance(item.code, p.ErrorCode)
        start = max(start, c)


@given(st.binary(max_size=80))
@settings(max_examples=300, deadline=None)
def test_decode_body_raises_only_frame_error(raw):
    with contextlib.suppress(p.FrameError):
        p.decode_body(raw)


def test_a_port_opened_mid_stream_discards_the_first_fragment_without_an_error():
    frames = samples(3)
    d = p.Deframer(mid_stream=True)
    items = list(d.feed(b"".join(frames)[11:]))
    assert isinstance(items[0], p.Discarded) and items[0].wire == frames[0][11:]
    assert [i.seq for i in items[1:]] == [1, 2]
    assert d.counters["discarded_bytes"] == len(frames[0]) - 12 and not any(
        k.startswith("BAD") for k in d.counters
    )
    d.reset()  # reopened: the next fragment is discarded again
    assert isinstance(next(iter(d.feed(frames[0][5:]))), p.Discarded)


def test_a_port_opened_at_a_frame_boundary_loses_nothing():
    frames = samples(3)
    items = list(p.Deframer(mid_stream=True).feed(b"".join(frames)))
    assert [i.seq for i in items] == [0, 1, 2]
