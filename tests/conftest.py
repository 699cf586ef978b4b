"""How the suite is shared out among pytest-xdist workers (`make pytest`, `--dist loadgroup`).

A test file goes to one worker, so its module fixtures are made once and the tests that share a
port or a pty never overlap. The hardware tests go together, as their session fixtures (the CAD
builds of every size) are the slowest to make; each bench at its smallest size goes to any free
worker, as they share nothing.
"""

from __future__ import annotations

from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        path = Path(str(item.path)).resolve().relative_to(TESTS)
        if path.name == "test_benches_quick.py":
            continue
        group = "hardware" if path.parts[0] == "hardware" else path.as_posix()
        item.add_marker(pytest.mark.xdist_group(group))
