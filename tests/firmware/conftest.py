"""Fixtures for the firmware-in-simavr tests; the helpers live in simboard.py."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.simboard import PTY_MV, PtyDevice, require_binaries


@pytest.fixture
def device(tmp_path: Path) -> Iterator[PtyDevice]:
    require_binaries()
    dev = PtyDevice(tmp_path, "--mv", ",".join(str(mv) for mv in PTY_MV))
    try:
        yield dev
    finally:
        dev.close()
