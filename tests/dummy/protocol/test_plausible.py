"""Any frame that passes the CRC, whatever it holds, is decoded, refused or counted: never a
traceback, and never a joint angle the dummy cannot have."""

import numpy as np
from dummyarm.dummy.calibration import nominal
from dummyarm.dummy.protocol import Info, Sample, encode
from dummyarm.dummy.protocol.plausible import MAX_COUNTS, impossible
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.support.file_dummy_link import FileDummyLink

u16, u32, u8 = st.integers(0, 0xFFFF), st.integers(0, 0xFFFFFFFF), st.integers(0, 0xFF)
samples = st.builds(Sample, u32, st.tuples(*[u16] * 6), u8, u8)
infos = st.builds(
    Info, u8, u8, u8, u8, u32, u32, u16, u32, u8, u8, u32, st.tuples(*[u8] * 6), u8
)  # a period of 0, a rate of 65535: whatever a CRC can carry
frames = st.lists(st.tuples(st.one_of(samples, samples, infos), u16), max_size=60)


def test_the_firmware_s_own_ranges_pass_and_one_past_them_does_not():
    for bits, top in MAX_COUNTS.items():
        assert impossible(Sample(0, (top,) * 6, bits, 0)) is None
        assert impossible(Sample(0, (top + 1, 0, 0, 0, 0, 0), bits, 0)) == "impossible_counts"
    assert [impossible(Sample(0, (0,) * 6, b, 0)) for b in (9, 13, 255)] == ["impossible_adc_bits"] * 3


@settings(max_examples=150, deadline=None)
@given(frames)
def test_no_valid_crc_frame_crashes_the_link_or_becomes_an_impossible_angle(tmp_path_factory, stream):
    path = tmp_path_factory.mktemp("wire") / "raw.bin"
    path.write_bytes(b"".join(encode(frame, seq) for frame, seq in stream))
    calibration = nominal()
    with FileDummyLink(path) as link:
        delivered = list(link)
    sent = [f for f, _ in stream if isinstance(f, Sample)]
    refused = sum(impossible(f) is not None for f in sent)
    assert len(delivered) == len(sent) - refused
    assert link.stats["impossible_adc_bits"] + link.stats["impossible_counts"] == refused
    for s in delivered:
        angles = calibration.angles_rad(s.adc, s.adc_bits)
        assert np.all(np.abs(angles) <= 2 * np.pi)
