"""The live viewer of one command: rerun's web viewer served from this process, or the native one spawned.

A command may write several recordings (identify: identify.rrd and session.rrd, one recording id);
they share one viewer: the first recording opens it (`--view serve`: it hosts the gRPC relay, and
rerun's web viewer is served beside it; `--view spawn`: the native viewer is started), the others
connect to it. Everything that can fail for a reason the user can fix is checked when the
LiveViewer is made, before the command creates its session directory.

The served view's relay lives in the recording that opened it, and goes when that recording is
disconnected: the page then shows rerun's "Data source failed" toast, which a person reads as a
fault at the end of a run that went well. So when the command runs in a terminal, the recording
that hosts the relay is kept (`keep`) and the command ends with `hold`: the page stays live,
with the whole session, until Ctrl-C. Run from a script (stdin not a terminal), nothing waits.
"""

from __future__ import annotations

import shutil
import signal
import socket
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import quote

from dummyarm.errors import DummyarmError

MODES = ("spawn", "serve")
GRPC_PORT = 9876  # rerun's own defaults; a free port when they are taken
WEB_PORT = 9090
HOST = "127.0.0.1"  # loopback: a lab machine's viewer is not offered to the network


def _port(preferred: int) -> int:
    """`preferred` if it is free on HOST, else one the system picks."""
    for port in (preferred, 0):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind((HOST, port))
            except OSError:
                continue
            return s.getsockname()[1]
    raise DummyarmError(f"no free TCP port on {HOST} for the live viewer")


def viewer_executable() -> str | None:
    """The `rerun` viewer beside this interpreter (a venv's bin/, activated or not), else on PATH."""
    beside = Path(sys.executable).parent / ("rerun.exe" if sys.platform == "win32" else "rerun")
    if beside.is_file():
        return str(beside)
    return shutil.which("rerun")


def _print(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class LiveViewer:
    """One viewer for a command's recordings; `sink()` gives each recording its way there."""

    def __init__(self, mode: str, announce: Callable[[str], None] = _print) -> None:
        if mode not in MODES:
            raise DummyarmError(f"--view must be one of {', '.join(MODES)}; got {mode!r}")
        self.mode, self.announce = mode, announce
        self.holds = mode == "serve" and sys.stdin is not None and sys.stdin.isatty()
        self._kept: list[Any] = []  # the recording that hosts the served view's relay, once ended
        self.grpc_uri: str | None = None
        self.web_url: str | None = None
        self.executable: str | None = None
        if mode == "spawn":
            self.executable = viewer_executable()
            if self.executable is None:
                raise DummyarmError(
                    "--view spawn: no rerun viewer beside this Python "
                    f"({Path(sys.executable).parent}/rerun) or on PATH; install rerun-sdk into this "
                    "environment, or use --view serve and open the address it prints"
                )

    def sink(self) -> Any:
        """A sink for one more recording: the first opens the viewer, the later ones connect to it."""
        import rerun as rr  # here: every command imports this module, drawing or not (a second)

        if self.grpc_uri is not None:
            return rr.GrpcSink(self.grpc_uri)
        port = _port(GRPC_PORT)
        if self.mode == "spawn":
            assert self.executable is not None
            rr.spawn(port=port, connect=False, executable_path=self.executable)
            self.grpc_uri = f"rerun+http://{HOST}:{port}/proxy"
            self.announce(f"live view: the rerun viewer ({self.executable}) on {self.grpc_uri}")
            return rr.GrpcSink(self.grpc_uri)
        relay = rr.RelayServerSink(HOST, port)
        self.grpc_uri = relay.uri
        web_port = _port(WEB_PORT)
        rr.serve_web_viewer(bind_ip=HOST, web_port=web_port, open_browser=False, connect_to=self.grpc_uri)
        # hide_welcome_screen: else the page fetches rerun's examples manifest from app.rerun.io
        # (seen in Chromium's network log) and, offline, shows "Failed to load examples"
        self.web_url = f"http://{HOST}:{web_port}/?url={quote(self.grpc_uri, safe='')}&hide_welcome_screen"
        self.announce(f"live view: {self.web_url}  (native viewer: rerun --connect {self.grpc_uri})")
        return relay

    def keep(self, rec: Any) -> bool:
        """Whether `rec`, at its command's end, stays connected until `hold` ends (it may host the
        served view's relay); a recording not kept is disconnected by its owner as usual."""
        if not self.holds:
            return False
        self._kept.append(rec)
        return True

    def hold(self, saved: str) -> None:
        """At the command's end: keep the served view live until Ctrl-C or SIGTERM, then close it.
        `saved` says where the session is (the last line a person reads before the wait)."""
        if not self._kept:
            return
        self.announce(
            f"live view: still at {self.web_url} with the whole session ({saved}); Ctrl-C closes it"
        )
        done = threading.Event()
        previous = {s: signal.signal(s, lambda *_: done.set()) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            done.wait()
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
            for rec in self._kept:
                rec.flush()
                rec.disconnect()
            self._kept.clear()
