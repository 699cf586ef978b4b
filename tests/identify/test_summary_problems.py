"""identify's summary says why it exits 1 when the recording ended with problems.

The summary is built from the identify.json document and the capture's result; here a lowered
arm whose recording quarantined samples (as meta.json's `problems` word it) must list them in
their own lines, and a clean recording must add nothing.
"""

from __future__ import annotations

from pathlib import Path

from dummyarm.capture.record import CaptureResult
from dummyarm.identify.result import Outcome

PROBLEMS = [  # as capture.session_timeline words them
    "robot: 1 samples quarantined (kept raw only); first at 3.214 s: ahead of the clock model by 134.2 ms",
    "dummy: the device clock jumped 1 time(s); timeline segments",
]


def _doc() -> dict:
    """identify.json's keys the summary reads: an active lift stopped on its target, lowered."""
    return {
        "stop": {"reason": "determined", "detail": "l_h1 +-1.0 mm", "time_s": 40.0},
        "motion": {"kind": "active"},
        "full_line": {"time_s": 160.0},
        "estimate": None,
        "determined": True,
        "snapshot_at_stop": None,
        "ground_truth": "dummy",
        "force_excursions": [],
        "rules": {"max_force_n": 40.0},
        "commanding": {"host_stalls": [], "foreign_senders": [], "refused": {}},
        "lowered": True,
        "lowering_time_s": 30.0,
        "problem": None,
    }


def test_the_summary_lists_the_recordings_problems_it_exits_1_for(tmp_path: Path) -> None:
    capture = CaptureResult(tmp_path, {}, ended_cleanly=False, problems=PROBLEMS)
    lines = Outcome(_doc(), tmp_path, capture).summary().splitlines()
    header = lines.index(
        "the recording ended with 2 problem(s), so identify exits 1 (the session is kept; meta.json "
        "lists them as `problems`):"
    )
    assert lines[header - 1] == "lowered to rest in 30.0 s"  # after what the arm did
    assert lines[header + 1 :] == [f"  - {p}" for p in PROBLEMS]


def test_a_clean_recording_adds_nothing_to_the_summary(tmp_path: Path) -> None:
    capture = CaptureResult(tmp_path, {}, ended_cleanly=True, problems=[])
    lines = Outcome(_doc(), tmp_path, capture).summary().splitlines()
    assert lines[-1] == "lowered to rest in 30.0 s"
    assert not any("problem" in line for line in lines)
