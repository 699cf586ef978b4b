"""Device id and calibration survive a power cycle, and a damaged table reads as invalid.

Each run is a fresh boot of the firmware on the same EEPROM image (the harness's --eeprom).
"""

from __future__ import annotations

import math
from pathlib import Path

from dummyarm.dummy.protocol import (
    Ack,
    Cal,
    GetInfo,
    Info,
    ReadCal,
    SampleFlag,
    SetDeviceId,
    WriteCal,
    encode,
)

from tests.support.simboard import Capture, decode, require_binaries, run_sim

TABLE = tuple((0.0044748 * (j + 1), -1.9868 + 0.5 * j) for j in range(6))


def boot(eeprom: Path, commands: bytes) -> Capture:
    require_binaries()
    out, _ = run_sim("--duration", "0.5", "--eeprom", str(eeprom), commands=commands)
    return decode(out)


def test_settings_persist_across_power_cycles(tmp_path: Path) -> None:
    eeprom = tmp_path / "eeprom.bin"
    # Back to back, no waiting for answers: the receive path keeps up with a full line.
    burst = encode(SetDeviceId(23), 1) + encode(WriteCal(1, TABLE), 2)
    burst += b"".join(encode(GetInfo(), seq) for seq in range(3, 8))
    first = boot(eeprom, burst)
    assert not first.rejected
    assert [(r.seq, type(r.frame)) for r in first.replies()[1:]] == [
        (1, Ack),
        (2, Ack),
        *((seq, Info) for seq in range(3, 8)),
    ]
    assert eeprom.stat().st_size == 4096

    second = boot(eeprom, encode(ReadCal(), 9))
    boot_info, cal = second.replies()
    assert isinstance(boot_info.frame, Info) and boot_info.frame.device_id == 23
    assert isinstance(cal.frame, Cal) and cal.frame.valid == 1
    assert all(
        math.isclose(g, wg, rel_tol=1e-6) and math.isclose(o, wo, rel_tol=1e-6)
        for (g, o), (wg, wo) in zip(cal.frame.table, TABLE, strict=True)
    )
    assert all(s.frame.flags & SampleFlag.CAL_STORED for s in second.samples)

    image = bytearray(eeprom.read_bytes())
    image[0x10] ^= 0x01  # one bit of a gain flips
    eeprom.write_bytes(bytes(image))
    third = boot(eeprom, encode(ReadCal(), 10))
    boot_info, cal = third.replies()
    assert boot_info.frame.device_id == 23
    assert cal.frame == Cal(0, 0, ((0.0, 0.0),) * 6)
    assert not any(s.frame.flags & SampleFlag.CAL_STORED for s in third.samples)
