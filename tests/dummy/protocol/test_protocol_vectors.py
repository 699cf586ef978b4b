"""Every vector of tests/vectors/protocol.txt, decoded and encoded by dummyarm.dummy.protocol."""

from __future__ import annotations

import pytest
from dummyarm.dummy import protocol as p

from tests.support.link_helpers import load_vectors

VECTORS = load_vectors()
GOOD = [v for v in VECTORS if "error" not in v[2]]
BAD = [v for v in VECTORS if "error" in v[2]]


def ints(s: str) -> tuple[int, ...]:
    return tuple(int(x) for x in s.split(","))


def table(s: str) -> tuple[tuple[float, float], ...]:
    return tuple((float(g), float(o)) for g, o in (pair.split(":") for pair in s.split(",")))


def frame_from_fields(f: dict[str, str]) -> p.Frame:
    """Build the frame a vector line describes, independently of the decoder."""
    kind = f["type"]
    n = {k: int(v) for k, v in f.items() if v.lstrip("-").isdigit()}
    if kind == "SAMPLE":
        return p.Sample(n["t_us"], ints(f["adc"]), n["bits"], n["flags"])
    if kind == "INFO":
        major, minor, patch = ints(f["fw"].replace(".", ","))
        return p.Info(
            n["protocol"], major, minor, patch, n["build_id"], n["device_id"], n["rate_hz"], n["period_us"],
            n["oversampling"], n["streaming"], n["baud"], ints(f["pins"]), n["reset_cause"],
        )  # fmt: skip
    if kind == "CAL":
        return p.Cal(n["valid"], n["format"], table(f["cal"]) if "cal" in f else ((0.0, 0.0),) * 6)
    if kind == "WRITE_CAL":
        return p.WriteCal(n["format"], table(f["cal"]))
    cls = {p.type_name(t): c for t, c in p.FRAME_TYPES.items()}[kind]
    return cls(**{k: v for k, v in n.items() if k != "seq"})


@pytest.mark.parametrize(("name", "wire", "fields"), GOOD, ids=[v[0] for v in GOOD])
def test_encode_gives_the_vector_bytes(name, wire, fields):
    assert p.encode(frame_from_fields(fields), int(fields["seq"])) == wire


@pytest.mark.parametrize(("name", "wire", "fields"), GOOD, ids=[v[0] for v in GOOD])
def test_decode_gives_the_vector_meaning(name, wire, fields):
    items = list(p.Deframer().feed(wire))
    assert len(items) == 1 and isinstance(items[0], p.Accepted)
    decoded = items[0].decoded
    assert decoded.type_name == fields["type"]
    assert decoded.seq == int(fields["seq"])
    assert decoded.frame == frame_from_fields(fields)
    assert items[0].wire == wire


@pytest.mark.parametrize(("name", "wire", "fields"), BAD, ids=[v[0] for v in BAD])
def test_bad_vectors_are_rejected_with_their_code(name, wire, fields):
    deframer = p.Deframer()
    items = list(deframer.feed(wire))
    assert len(items) == 1 and isinstance(items[0], p.Rejected)
    assert items[0].code.name == fields["error"]
    assert deframer.counters[fields["error"]] == 1
    with pytest.raises(p.FrameError) as e:
        p.decode_wire(wire[:-1])
    assert e.value.code.name == fields["error"]


def test_longer_payloads_are_accepted_and_the_extra_ignored():
    """Versioning rule: fields are only added at the end; old receivers ignore them."""
    import binascii
    import struct

    from cobs import cobs

    body = struct.pack("<BBH", 1, 0x04, 3) + bytes([0x81, 0xAA, 0xBB])
    wire = cobs.encode(body + struct.pack("<H", binascii.crc_hqx(body, 0xFFFF))) + b"\x00"
    (item,) = p.Deframer().feed(wire)
    assert item.decoded.frame == p.Ack(0x81)


def test_short_payload_is_bad_length_with_its_type_and_seq():
    import binascii
    import struct

    from cobs import cobs

    body = struct.pack("<BBH", 1, 0x83, 77) + b"\x10"  # SET_RATE needs two bytes
    raw = body + struct.pack("<H", binascii.crc_hqx(body, 0xFFFF))
    with pytest.raises(p.FrameError) as e:
        p.decode_wire(cobs.encode(raw))
    assert (e.value.code, e.value.command, e.value.seq) == (p.ErrorCode.BAD_LENGTH, 0x83, 77)
