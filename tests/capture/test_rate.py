"""`capture --rate-hz`: the firmware's SET_RATE over the real pty, checked against its limits."""

from __future__ import annotations

import numpy as np
import pytest
from dummyarm.cli import main
from dummyarm.dummy.emulated_port import EmulatedDummy
from dummyarm.dummy.emulator import DummyDevice, still
from dummyarm.dummy.links.serial import SerialDummyLink
from dummyarm.dummy.sampling import check_rate_hz
from dummyarm.errors import DummyarmError
from dummyarm.session.reader import load

from tests.support.capture_helpers import device_us_of


def test_capture_sets_the_firmware_rate_and_the_session_samples_at_it(tmp_path):
    out = tmp_path / "s"
    with EmulatedDummy(DummyDevice(still([500.0] * 6))) as emu:
        assert main(
            ["capture", "--serial", emu.port, "--out", str(out), "--rate-hz", "250", "--duration", "1.5"]
        ) in (0, 1)
    session = load(out)
    assert session.meta["dummy"]["info"]["rate_hz"] == 250
    steps_us = np.diff(device_us_of(session))
    assert np.median(steps_us) == 4000  # the device's own clock: one sample every 4 ms


def test_the_firmware_limit_at_oversampling_is_checked_before_the_command_is_sent():
    with pytest.raises(DummyarmError, match="at most at 500 Hz"):
        check_rate_hz(800, oversampling=4)
    with EmulatedDummy(DummyDevice(still([500.0] * 6))) as emu, SerialDummyLink(emu.port) as link:
        link.set_oversampling(16)
        with pytest.raises(DummyarmError, match="at most at 125 Hz; 200 Hz is too fast"):
            link.set_rate(200)
        link.set_rate(100)
        assert link.info.rate_hz == 100 and link.info.oversampling == 16
