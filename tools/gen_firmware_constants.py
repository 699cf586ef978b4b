"""Write host/dummyarm/dummy/firmware_constants.py from the firmware's headers.

The emulated dummy must behave as the firmware does, so it takes its numbers (rate limits,
resolutions, frame types, flags, the baud) from the same #defines and enums the C code is
compiled with, through this generated module: an installed package has no C headers to parse.
tests/dummy/emulator/test_firmware_constants.py fails when the module is not what this writes.

    python tools/gen_firmware_constants.py
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEADERS = (ROOT / "firmware/lib/dalink/dalink.h", ROOT / "firmware/src/board_config.h")
OUT = ROOT / "host/dummyarm/dummy/firmware_constants.py"
# Plain integer literals only: a define that is an expression (DA_MAX_WIRE) is not a constant
# the host needs, and evaluating C here would be a second implementation of it.
DEFINE = re.compile(r"^#define\s+((?:DA|BOARD)_\w+)\s+(0x[0-9A-Fa-f]+|\d+)[uUlL]*\s*(?:/\*.*\*/)?\s*$")
ENUM_ITEM = re.compile(r"^\s*(DA_\w+)\s*=\s*(0x[0-9A-Fa-f]+|\d+),?\s*$")


def constants() -> dict[str, str]:
    """Every integer #define and enum item of the headers, in their order, as written there."""
    found: dict[str, str] = {}
    for header in HEADERS:
        for line in header.read_text(encoding="utf-8").splitlines():
            m = DEFINE.match(line) or ENUM_ITEM.match(line)
            if m:
                found[m.group(1)] = m.group(2)
    return found


def render() -> str:
    lines = [
        '"""The firmware\'s constants, generated from the headers the C code is compiled with:',
        "",
        *(f"- {h.relative_to(ROOT)}" for h in HEADERS),
        "",
        "Do not edit: change the header, then run `python tools/gen_firmware_constants.py`.",
        '"""',
        "",
    ]
    for name, value in constants().items():
        lines.append(f"{name} = {value}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    OUT.write_text(render(), encoding="utf-8")
    print(f"wrote {OUT.relative_to(ROOT)}")
