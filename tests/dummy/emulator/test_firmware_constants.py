"""One source for the firmware's numbers: the emulator's come from the headers the C code uses."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

from dummyarm.dummy import emulator, sampling
from dummyarm.dummy import firmware_constants as fw
from dummyarm.dummy import protocol as p

ROOT = Path(__file__).resolve().parents[3]


def _generator():
    spec = importlib.util.spec_from_file_location(
        "gen_firmware_constants", ROOT / "tools/gen_firmware_constants.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_generated_module_is_what_the_headers_say():
    gen = _generator()
    assert Path(fw.__file__).read_text(encoding="utf-8") == gen.render(), (
        "firmware_constants.py is stale: run `python tools/gen_firmware_constants.py`"
    )
    # The parser is not blind to what it is there for: the limits the emulator needs are found.
    assert {"DA_TICK_HZ", "DA_MAX_RATE_X16_HZ", "DA_ADC_BITS_X4", "BOARD_BAUD"} <= gen.constants().keys()


def test_the_emulator_limits_are_the_firmwares():
    assert emulator.TICK_HZ == fw.DA_TICK_HZ == 250_000
    assert sampling.MAX_RATE_HZ == {1: 1000, 4: 500, 16: 125}
    assert emulator.OVERSAMPLING_BITS == {1: 10, 4: 11, 16: 12}
    assert emulator.BAUD == fw.BOARD_BAUD and emulator.CHANNELS == fw.DA_JOINTS
    device = emulator.DummyDevice(lambda t_s: (0,) * 6)
    assert device.rate_hz == fw.DA_RATE_DEFAULT_HZ and device.device_id == fw.DA_UNSET_DEVICE_ID


def _c_name(frame_class: type) -> str:
    snake = re.sub(r"(?<!^)(?=[A-Z])", "_", frame_class.__name__).upper()
    return f"DA_CMD_{snake}" if frame_class.TYPE & 0x80 else f"DA_{snake}"


def test_the_host_protocol_agrees_with_the_firmware_on_every_number():
    # dummyarm.dummy.protocol is written from docs/protocol.md on its own; here it meets the C.
    assert p.VERSION == fw.DA_PROTOCOL_VERSION and p.MAX_BODY == fw.DA_MAX_BODY
    assert {t: vars(fw)[_c_name(cls)] for t, cls in p.FRAME_TYPES.items()} == {t: t for t in p.FRAME_TYPES}
    assert {v for n, v in vars(fw).items() if n.startswith("DA_CMD_")} == p.COMMAND_TYPES
    assert {f"DA_ERR_{c.name}": c.value for c in p.ErrorCode} == {
        n: v for n, v in vars(fw).items() if n.startswith("DA_ERR_")
    }
    assert {f"DA_FLAG_{f.name}": f.value for f in p.SampleFlag} == {
        n: v for n, v in vars(fw).items() if n.startswith("DA_FLAG_")
    }
