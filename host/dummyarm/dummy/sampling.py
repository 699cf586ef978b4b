"""The sample rates the firmware accepts, from its generated constants: one check for the host
(`--rate-hz`, `DummyCommands.set_rate`) and the emulated firmware alike.

The rate is DA_RATE_MIN_HZ..DA_RATE_MAX_HZ, and oversampling lowers the ceiling: each sample then
takes 4 or 16 conversions of every channel (DA_MAX_RATE_X4_HZ, DA_MAX_RATE_X16_HZ).
"""

from __future__ import annotations

from dummyarm.dummy import firmware_constants as fw
from dummyarm.errors import DummyarmError

RATE_RANGE_HZ = (fw.DA_RATE_MIN_HZ, fw.DA_RATE_MAX_HZ)
MAX_RATE_HZ = {1: fw.DA_MAX_RATE_X1_HZ, 4: fw.DA_MAX_RATE_X4_HZ, 16: fw.DA_MAX_RATE_X16_HZ}


def sampling_allowed(rate_hz: int, oversampling: int) -> bool:
    """True when the firmware samples at `rate_hz` with `oversampling` conversions per sample."""
    lo, hi = RATE_RANGE_HZ
    return lo <= rate_hz <= hi and rate_hz <= MAX_RATE_HZ.get(oversampling, 0)


def check_rate_hz(rate_hz: int, oversampling: int = 1) -> int:
    """`rate_hz` when the firmware accepts it at `oversampling`, else a one-line error saying why."""
    lo, hi = RATE_RANGE_HZ
    if not lo <= rate_hz <= hi:
        raise DummyarmError(f"the firmware samples at {lo}..{hi} Hz; {rate_hz} Hz is out of range")
    if not sampling_allowed(rate_hz, oversampling):
        raise DummyarmError(
            f"with {oversampling}x oversampling the firmware samples at most at "
            f"{MAX_RATE_HZ.get(oversampling, 0)} Hz; {rate_hz} Hz is too fast"
        )
    return rate_hz
