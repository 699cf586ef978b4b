"""The simavr harness (firmware/sim, built by `make sim`) that runs the real firmware ELF.

Where the harness and the ELF are, and the one function that starts them: the twin's
firmware-in-the-loop dummy, the tests and the benchmarks all go through `launch_harness`.
Both are the paths given, else the firmware build that dummyarm.firmware_build finds
($DUMMYARM_FIRMWARE_BUILD, else the checkout's build/).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

from dummyarm.errors import DummyarmError
from dummyarm.firmware_build import HOW_TO_BUILD, firmware_build


def harness_path(sim: str | os.PathLike[str] | None = None) -> Path:
    """The harness executable: `sim`, else the firmware build's."""
    return Path(sim) if sim is not None else firmware_build().sim


def firmware_elf(elf: str | os.PathLike[str] | None = None) -> Path:
    """The firmware ELF the harness runs: `elf`, else the firmware build's dummyarm.elf."""
    return Path(elf) if elf is not None else firmware_build().elf()


def missing_binaries(
    sim: str | os.PathLike[str] | None = None, elf: str | os.PathLike[str] | None = None
) -> list[Path]:
    """Which of the harness and the ELF are not built (empty when both are)."""
    return [p for p in (harness_path(sim), firmware_elf(elf)) if not p.is_file()]


def launch_harness(
    *args: str,
    elf: str | os.PathLike[str] | None = None,
    sim: str | os.PathLike[str] | None = None,
    **popen: Any,
) -> subprocess.Popen:
    """Start the harness on the ELF with harness options `args` (`--uart pty`, `--mv ...`);
    `popen` goes to subprocess.Popen (stdin, stdout, pass_fds, ...)."""
    missing = missing_binaries(sim, elf)
    if missing:
        names = " and ".join(str(p) for p in missing)
        raise DummyarmError(f"the simavr firmware harness needs {names}: {HOW_TO_BUILD}")
    return subprocess.Popen([str(harness_path(sim)), str(firmware_elf(elf)), *args], **popen)
