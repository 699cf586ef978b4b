"""Fixed port numbers made per pytest-xdist worker, for the few transports that cannot bind port 0.

A UDP multicast group is joined by every socket bound to its port, so two workers on one group
and port would hear each other's frames; each worker gets its own port instead.
"""

from __future__ import annotations

import os


def worker_index() -> int:
    """0 outside pytest-xdist; N in its worker gwN."""
    return int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw") or 0)


def worker_port(base: int) -> int:
    """`base` for the first worker, the next ports for the others."""
    return base + worker_index()
