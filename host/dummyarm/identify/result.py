"""What `dummyarm identify` reports: the estimate at the stop, why it stopped, the lift and time used.

Saved as identify.json in the session directory (the schema is in docs/identify.md).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from dummyarm.capture.record import CaptureResult
from dummyarm.identify import limits
from dummyarm.identify.commander import RAMP_S

RESULT_NAME = "identify.json"


@dataclass
class Outcome:
    doc: dict[str, Any]
    out_dir: Path
    capture: CaptureResult

    @property
    def reason(self) -> str | None:
        return self.doc["stop"]["reason"]

    @classmethod
    def of(cls, loop: Any, cfg: Any, out_dir: Path, problem: str | None, capture: CaptureResult) -> Outcome:
        cmd, path, est = loop.commander, loop.path, loop.estimate
        stop = cmd.stopped if cmd is not None else None
        line_s = path.line_duration_s(RAMP_S) if path is not None else None
        turn = None
        if loop.psi_at_stop is not None and loop.psi0 is not None:
            turn = math.degrees(loop.psi_at_stop - loop.psi0)
        lowering_s = None
        if loop.t_rest_ns is not None and loop.t_stop_ns is not None:
            lowering_s = (loop.t_rest_ns - loop.t_stop_ns) * 1e-9
        doc: dict[str, Any] = {
            "stop": {
                "reason": None if stop is None else stop.reason,
                "detail": problem if stop is None else stop.detail,
                "time_s": None if stop is None else stop.t_s,
                "commanded_lift_deg": None if stop is None or path is None else path.lift_deg(stop.s),
                "measured_forearm_turn_deg": turn,
                "elbow_arc_deg": None if est is None else est.diagnostics.get("elbow_arc_deg"),
                "force_n": loop.force_at_stop_n,
            },
            "motion": cmd.summary() if hasattr(cmd, "summary") else _line_summary(cmd, path),
            "full_line": {
                "lift_deg": None if path is None else path.lift_deg(1.0),
                "time_s": line_s,
            },
            "determined": limits.determined(loop.snapshot, cfg.rules),
            "snapshot_at_stop": None if loop.snapshot is None else dataclasses.asdict(loop.snapshot),
            "target_mm": cfg.rules.target_mm,
            # a person's allowances the online estimate and the fit at the stop made (0: the dummy)
            "allowances_mm": {
                "grasp_slip": cfg.grasp_slip_mm,
                "shoulder_motion": cfg.shoulder_motion_mm,
                "tissue": cfg.tissue_mm,
            },
            "estimate": None if est is None else est.to_json(),
            "lowered": bool(loop.lowered),
            "lowering_time_s": lowering_s,
            # after the lowering, until the robot's measured joints were still (None: never, or no rest)
            "rest_settle_s": loop.rest.settle_s,
            "problem": problem,
            "peak_force_n": loop.peak_force_n,
            "force_excursions": [dataclasses.asdict(e) for e in loop.force_watch.excursions],
            "peak_joint_speed_share": None if loop.speed is None else loop.speed.peak_share,
            "peak_joint_speed_share_after_stop": None
            if loop.after_stop_speed is None
            else loop.after_stop_speed.peak_share,
            # measured joints over the speed rule while the grasp closed on its commanded pose
            "catch_up": None
            if loop.speed is None
            else {"samples": loop.speed.catch_ups, "peak_joint_speed_share": loop.speed.catch_up_share},
            "commanding": _commanding(loop, capture),
            "speed_fraction": cfg.speed_fraction,
            "sagittal": None if path is None else path.frame.to_json(),
            "rules": {k: getattr(cfg.rules, k) for k in cfg.rules.__dataclass_fields__},
            "session_ended_cleanly": capture.ended_cleanly,
            # the dummy's own sensors, recorded beside the robot; None: a robot-only session
            "ground_truth": None if capture.meta.get("dummy") is None else "dummy",
        }
        (out_dir / RESULT_NAME).write_text(json.dumps(doc, indent=1, default=_jsonable), encoding="utf-8")
        return cls(doc, out_dir, capture)

    def summary(self) -> str:
        """Lines for the terminal."""
        d, st = self.doc, self.doc["stop"]
        lines = []
        if st["reason"] is None:
            lines.append(f"identify: no lift ({st['detail']})")
        elif d["motion"]["kind"] == "active":
            line_s = d["full_line"]["time_s"]
            share = f": {100 * st['time_s'] / line_s:.0f} %" if line_s else ""
            lines.append(
                f"stopped: {st['reason']} ({st['detail']}) after {st['time_s']:.1f} s of the active motion "
                f"(the whole eq. 3 line takes {line_s:.1f} s at this speed{share})"
            )
        else:
            lines.append(
                f"stopped: {st['reason']} ({st['detail']}) after {st['time_s']:.1f} s and "
                f"{st['commanded_lift_deg']:.1f} deg of the line's {d['full_line']['lift_deg']:.0f} deg "
                f"(the whole line takes {d['full_line']['time_s']:.1f} s)"
            )
        est = d["estimate"]
        snap = d["snapshot_at_stop"]
        if est is not None and not d["determined"] and (snap is None or snap["elbow_travel_mm"] < 20.0):
            moved = 0.0 if snap is None else snap["elbow_travel_mm"]
            lines.append(
                f"l_h2 {_num(est['l2_mm'])} mm; l_h1 not determined: the elbow had moved {moved:.0f} mm "
                "(the shoulder is seen only once it lifts)"
            )
        elif est is not None:
            ci1, ci2 = est["l1_ci95_mm"] or [None, None], est["l2_ci95_mm"] or [None, None]
            lines.append(
                f"l_h1 {_num(est['l1_mm'])} mm [{_num(ci1[0])}, {_num(ci1[1])}], "
                f"l_h2 {_num(est['l2_mm'])} mm [{_num(ci2[0])}, {_num(ci2[1])}] (95 %); "
                f"{'determined' if d['determined'] else 'NOT determined'}"
            )
        e3 = (d["motion"].get("sweep") or {}).get("estimate_3d")
        if e3 is not None:  # --3d: the planar fit above also saw the sweep; fit3d is the estimate
            sh = ", ".join(_num(e3[f"shoulder_{a}_mm"]) for a in "xyz")
            ci1 = e3["l1_ci95_mm"] or [None, None]
            flags = ", ".join(q for q in ("l1", "l2", "shoulder") if e3[f"{q}_determined"]) or "none"
            lines.append(
                f"fit3d (lift and sweep): l_h1 {_num(e3['l1_mm'])} mm [{_num(ci1[0])}, {_num(ci1[1])}], "
                f"l_h2 {_num(e3['l2_mm'])} mm, shoulder ({sh}) mm in S; determined: {flags}"
            )
        if d["ground_truth"] is None:
            lines.append(
                "no dummy in this session (no --serial): the estimate is the robot's path alone, "
                "with no ground truth to compare it to"
            )
        for e in d["force_excursions"]:
            lines.append(
                f"force over the {d['rules']['max_force_n']:g} N limit while {e['phase']}: "
                f"{e['peak_n']:.1f} N at {e['t_start_s']:.2f} s, {e['samples']} sample(s)"
                + (
                    "; the lowering was held until it fell"
                    if e["held"]
                    else ""
                    if e["phase"] == "lifting"
                    else "; not held: the lowering moved with the force, not into it"
                )
            )
        c = d["commanding"]
        for h in c["host_stalls"]:
            lines.append(
                f"the host stalled for {h['duration_s']:.1f} s (identify took no FRI message meanwhile; "
                "the robot held the last command and the motion resumed from there)"
            )
        for f in c["foreign_senders"]:
            lines.append(
                f"{f['count']} FRI datagram(s) from {f['sender']}, not the controller {c['controller']}: "
                "not answered, not used"
            )
        if c["refused"]:
            counts = ", ".join(f"{v} {k}" for k, v in c["refused"].items())
            lines.append(f"controller messages refused as implausible ({counts}): not acted on")
        lines.append(
            "lowered to rest"
            + (f" in {d['lowering_time_s']:.1f} s" if d["lowering_time_s"] is not None else "")
            if d["lowered"]
            else f"NOT lowered: {d['problem']}"
        )
        return "\n".join(lines + recording_lines(self.capture))


def recording_lines(capture: CaptureResult) -> list[str]:
    """Why the recording did not end cleanly (meta.json's `problems`): identify then exits 1 even
    when the arm was lowered, and the terminal must say why, not the exit status alone."""
    if capture.ended_cleanly:
        return []
    return [
        f"the recording ended with {len(capture.problems)} problem(s), so identify exits 1 (the session "
        "is kept; meta.json lists them as `problems`):",
        *(f"  - {problem}" for problem in capture.problems),
    ]


def _line_summary(cmd: Any, path: Any) -> dict[str, Any]:
    """The eq. 3 line's share of identify.json's `motion`: its commanded joints' travel, up and back."""
    if cmd is None or path is None:
        return {"kind": "paper", "joint_travel_deg": None}
    k = min(math.ceil(cmd.s_max * (len(path.s) - 1)), len(path.s) - 1)
    travel = 2.0 * float(np.sum(np.abs(np.diff(path.joints_rad[: k + 1], axis=0))))
    return {"kind": "paper", "joint_travel_deg": math.degrees(travel)}


def _commanding(loop: Any, capture: CaptureResult) -> dict[str, Any]:
    """What the loop acted on and what it held back: the controller, the foreign senders, the
    messages the judge refused, the backlog that moved nothing, the steps the speed bound held back
    and the host's own stalls."""
    robot = capture.meta.get("robot") or {}
    info = robot.get("info") or {}
    return {
        "controller": info.get("controller"),
        "foreign_senders": info.get("foreign_senders", []),
        "refused": dict(loop.judge.refused),
        "first_refusals": loop.judge.first_refusals,
        "stale_messages": loop.stale,
        "steps_limited": 0 if loop.bound is None else loop.bound.limited,
        "replies_limited": (robot.get("stats") or {}).get("commands_limited", 0),
        "host_stalls": [dataclasses.asdict(h) for h in loop.host_stalls],
        "estimator_failure": loop.fit_failed,
    }


def _num(v: float | None) -> str:
    return "-" if v is None else f"{v:.1f}"


def _jsonable(v: Any) -> Any:
    if hasattr(v, "tolist"):
        return v.tolist()
    if isinstance(v, tuple):
        return list(v)
    raise TypeError(f"not JSON: {type(v).__name__}")
