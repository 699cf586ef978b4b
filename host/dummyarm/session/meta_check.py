"""Every field of meta.json that a reader uses, checked for its kind before anything reads it.

A damaged or hand-edited meta.json (a string where S's origin is, a list for the whole file,
null gains) is then one line naming the field and what it holds, never a traceback deep in a
loader. Fields a session of this version always writes are required; the rest are checked
where present.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

Check = Callable[[Any, str], str | None]  # (value, its path) -> what is wrong, or None


def _bad(where: str, value: Any, expected: str) -> str:
    shown = json.dumps(value, default=repr)
    shown = shown if len(shown) <= 40 else shown[:37] + "..."
    return f"field {where} is {shown}, expected {expected}"


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def number(v: Any, where: str) -> str | None:
    return None if _is_number(v) else _bad(where, v, "a finite number")


def integer(v: Any, where: str) -> str | None:
    return None if isinstance(v, int) and not isinstance(v, bool) else _bad(where, v, "an integer")


def string(v: Any, where: str) -> str | None:
    return None if isinstance(v, str) else _bad(where, v, "a string")


def boolean(v: Any, where: str) -> str | None:
    return None if isinstance(v, bool) else _bad(where, v, "true or false")


def optional(check: Check) -> Check:
    return lambda v, where: None if v is None else check(v, where)


def list_of(item: Check, length: int | None = None, what: str = "a list") -> Check:
    def check(v: Any, where: str) -> str | None:
        if not isinstance(v, list) or (length is not None and len(v) != length):
            return _bad(where, v, what)
        return next((p for i, x in enumerate(v) if (p := item(x, f"{where}[{i}]"))), None)

    return check


def numbers(length: int) -> Check:
    return list_of(number, length, f"a list of {length} numbers")


def counts(v: Any, where: str) -> str | None:
    """A table of counters (name -> integer), as stats and counts are."""
    if not isinstance(v, dict):
        return _bad(where, v, "an object of counts")
    return next((p for k, x in v.items() if (p := integer(x, f"{where}.{k}"))), None)


def fields(spec: Mapping[str, Check], required: Sequence[str] = ()) -> Check:
    def check(v: Any, where: str) -> str | None:
        if not isinstance(v, dict):
            return _bad(where, v, "an object")
        for name in required:
            if name not in v:
                return f"field {where}.{name} is missing"
        for name, sub in spec.items():
            if name in v and (p := sub(v[name], f"{where}.{name}")):
                return p
        return None

    return check


_TIMELINE = fields({"quarantined": integer, "backlog_drained": integer, "segments": integer})
_CALIBRATION = fields(
    {
        "source": string,
        "device_id": optional(integer),
        "names": list_of(string, 6, "a list of 6 joint names"),
        "gain_rad_per_count": numbers(6),
        "offset_rad": numbers(6),
        "refused": list_of(string),
    },
    required=("source", "names", "gain_rad_per_count", "offset_rad"),
)
_FRI_DECODER = fields(
    {"tcp_offset_m": numbers(3), "tcp_quaternion_wxyz": numbers(4), "use_measured_cartesian_pose": boolean},
    required=("tcp_offset_m", "tcp_quaternion_wxyz", "use_measured_cartesian_pose"),
)
_CAN_DECODER = fields({"profile": string, "euler_seq": string}, required=("profile", "euler_seq"))


def _decoder(v: Any, where: str) -> str | None:
    if p := fields({"kind": optional(string)}, required=("kind",))(v, where):
        return p
    kind_check = {"fri": _FRI_DECODER, "can": _CAN_DECODER}.get(v["kind"])
    return None if kind_check is None else kind_check(v, where)


_SESSION = fields(
    {
        "session_id": string,
        "host_to_unix_ns": integer,
        "started_host_ns": integer,
        "ended_host_ns": integer,
        "started_unix_s": number,
        "duration_s": number,
        "ended_cleanly": boolean,
        "problems": list_of(string),
        "events": list_of(string),
        "forearm_axis": numbers(3),
        "params_file": optional(string),
        "sagittal": optional(
            fields(
                {
                    "origin_m": numbers(3),
                    "rotation_base_to_s": list_of(numbers(3), 3, "a 3 x 3 matrix"),
                    "forearm_axis": numbers(3),
                    "grasp_time_host_ns": integer,
                },
                required=("origin_m", "rotation_base_to_s", "forearm_axis", "grasp_time_host_ns"),
            )
        ),
        "dummy": optional(
            fields(
                {
                    "joint_names": list_of(string),
                    "calibration": _CALIBRATION,
                    "stats": counts,
                    "timeline": _TIMELINE,
                },
                required=("calibration",),
            )
        ),
        "robot": optional(
            fields(
                {"decoder": _decoder, "config": fields({}), "stats": counts, "timeline": _TIMELINE},
                required=("decoder",),
            )
        ),
        "counts": counts,
        "first_host_ns": counts,
        "last_host_ns": counts,
    },
    required=("session_id", "host_to_unix_ns", "started_host_ns"),
)


def check(doc: Any) -> str | None:
    """What is wrong with meta.json's contents `doc` (one line naming the field), or None."""
    problem = _SESSION(doc, "meta")
    return None if problem is None else problem.replace("field meta.", "field ", 1)
