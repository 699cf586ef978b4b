"""What keeps a session from having ended cleanly, beyond its timeline: the dummy's own faults
(samples the firmware cannot send, seq jumps that prove no loss, a calibration passed over) and
devices that all fell silent. Each is one line of meta.json's `problems`."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from dummyarm.dummy.calibration import Calibration
from dummyarm.dummy.protocol import plausible


def dummy_problems(stats: Mapping[str, int], calibration: Calibration | None) -> list[str]:
    out = []
    refused = plausible.describe(dict(stats))
    if refused is not None:
        out.append(f"dummy: {refused}")
    jumps = stats.get("seq_discontinuities", 0)
    if jumps:
        out.append(
            f"dummy: the sample counter jumped {jumps} time(s) further than the time since the last "
            "sample allows; not counted as loss (lost_samples counts only what the counter proves)"
        )
    if calibration is not None:
        out += [f"dummy: {reason}" for reason in calibration.refused]
    return out


def silence_problem(
    streams: Iterable[str],
    last_received_ns: Mapping[str, int],
    started_host_ns: int,
    now_ns: int,
    silence_s: float,
) -> str | None:
    """A line when every stream of the session has been silent for `silence_s` at `now_ns` (the
    session's end), else None. One device that stopped while another goes on is an event, not a
    problem: a robot's session often ends first."""
    streams = list(streams)
    limit_ns = silence_s * 1e9
    if not streams or not all(now_ns - last_received_ns.get(k, started_host_ns) > limit_ns for k in streams):
        return None
    parts = []
    for kind in streams:
        last = last_received_ns.get(kind)
        parts.append(
            f"{kind} nothing received at all"
            if last is None
            else f"{kind} nothing since {(last - started_host_ns) * 1e-9:.3f} s"
        )
    heard = [last_received_ns[k] for k in streams if k in last_received_ns]
    quiet_s = (now_ns - max(heard, default=started_host_ns)) * 1e-9
    return f"every device fell silent ({', '.join(parts)}); the last {quiet_s:.1f} s recorded nothing"
