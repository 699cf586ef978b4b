"""identify's output going nowhere (`dummyarm identify ... 2>&1 | head`) must not stop the loop
that holds the arm: the status line and the signal notice swallow a closed pipe."""

import contextlib
import os
import sys

from dummyarm.identify import cli


def _status(t_s: float) -> dict:
    return {
        "t_s": t_s,
        "phase": "lifting",
        "lift_deg": 10.0,
        "l1_mm": 300.0,
        "l1_halfwidth_mm": 4.0,
        "l1_determined": True,
        "l2_mm": 200.0,
        "l2_halfwidth_mm": 1.0,
        "force_n": 12.0,
    }


def test_status_lines_into_a_pipe_whose_reader_left(monkeypatch):
    r, w = os.pipe()
    os.close(r)  # the reader (head) has exited: every write now fails with EPIPE
    stream = os.fdopen(w, "w", buffering=1)
    monkeypatch.setattr(sys, "stderr", stream)
    show = cli._status_printer()
    for i in range(5):
        show(_status(float(i)))  # raised BrokenPipeError before, ending identify unlowered
    cli._say("SIGINT: stopping and lowering the arm")
    monkeypatch.undo()
    with contextlib.suppress(BrokenPipeError):
        stream.close()


def test_status_lines_reach_an_open_pipe(monkeypatch):
    r, w = os.pipe()
    stream = os.fdopen(w, "w", buffering=1)
    monkeypatch.setattr(sys, "stderr", stream)
    show = cli._status_printer()
    show(_status(0.0))
    show(_status(0.2))  # within the second: not repeated into a pipe
    show(_status(1.5))
    monkeypatch.undo()
    stream.close()
    with os.fdopen(r) as f:
        lines = f.read().splitlines()
    assert len(lines) == 2 and all("l_h1 300.0" in line for line in lines)
