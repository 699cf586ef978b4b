"""Where the firmware ELF and the simavr harness are: one lookup for the twin, the CLI and the tests.

Both are built from a checkout with `make firmware sim` (into its build/ folder); a wheel carries
neither, because they are native programs built with Debian's avr-gcc and libsimavr. The lookup
takes $DUMMYARM_FIRMWARE_BUILD (a build/ folder) if set, else the build/ of the checkout this
package is imported from (an editable install, `make venv`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import dummyarm
from dummyarm.errors import DummyarmError

ENV_VAR = "DUMMYARM_FIRMWARE_BUILD"
HOW_TO_BUILD = (
    f"build them in a dummyarm checkout with `make firmware sim` and set {ENV_VAR} to its build/ folder"
)


@dataclass(frozen=True)
class FirmwareBuild:
    """The outputs of `make firmware sim` under one build/ folder."""

    root: Path

    @property
    def sim(self) -> Path:
        """The simavr harness that runs an ELF as an ATmega2560 (firmware/sim)."""
        return self.root / "sim" / "dummyarm-sim"

    def elf(self, name: str = "dummyarm") -> Path:
        """A firmware image: `dummyarm`, `dummyarm-250000`, `dummyarm-1000000` or `legacy`."""
        return self.root / "firmware" / f"{name}.elf"

    def missing(self, *elf_names: str) -> str | None:
        """One line saying which of the harness and the ELFs (default: dummyarm) are not built."""
        paths = [self.sim, *(self.elf(n) for n in elf_names or ("dummyarm",))]
        absent = [str(p) for p in paths if not p.is_file()]
        if not absent:
            return None
        return f"{', '.join(absent)} not found: {HOW_TO_BUILD}"

    def require(self, *elf_names: str) -> FirmwareBuild:
        problem = self.missing(*elf_names)
        if problem:
            raise DummyarmError(problem)
        return self


def checkout_root() -> Path | None:
    """The source checkout the package is imported from (editable install), else None."""
    package_dir = Path(dummyarm.__file__).resolve().parent
    for folder in package_dir.parents[:2]:  # host/, then the checkout
        if (folder / "firmware" / "firmware.mk").is_file():
            return folder
    return None


def firmware_build() -> FirmwareBuild:
    """The build/ folder to run the firmware from: $DUMMYARM_FIRMWARE_BUILD, else the checkout's."""
    configured = os.environ.get(ENV_VAR)
    if configured:
        return FirmwareBuild(Path(configured).expanduser())
    root = checkout_root()
    if root is None:
        raise DummyarmError(
            "the simavr harness and the firmware ELF are not part of a wheel install: " + HOW_TO_BUILD
        )
    return FirmwareBuild(root / "build")
