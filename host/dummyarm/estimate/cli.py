"""`dummyarm estimate INPUT --method ht|ls|fit|fit3d|all [--json] [--grasp-slip-mm S]
[--subject dummy|person] [--shoulder-motion-mm M]`."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from dummyarm.arm.path import (
    CSV3D_COLUMNS,
    LENGTH_UNITS_MM,
    PSI_UNITS_RAD,
    GraspPath,
    GraspPath3D,
    read_csv,
    read_csv3d,
)
from dummyarm.arm.truth import Truth
from dummyarm.errors import DummyarmError
from dummyarm.estimate.api import METHODS, METHODS_2D, estimate
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM, check_grasp_slip
from dummyarm.estimate.flags import DEFAULT_TOLERANCE_MM
from dummyarm.estimate.metrics import table1_metrics
from dummyarm.estimate.path import check_units
from dummyarm.estimate.plane_check import block_off_plane, off_plane_mm
from dummyarm.estimate.result import EstimateResult
from dummyarm.estimate.shoulder_motion import PERSON_SHOULDER_MOTION_MM, SUBJECTS, check_shoulder_motion
from dummyarm.estimate.tissue import PERSON_TISSUE_MM


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "estimate",
        help="estimate the arm's lengths and shoulder from a grasp path",
        description="Estimate l_h1, l_h2 and the shoulder from the grasp point's path "
        "(Ruiz-Ruiz et al. 2021). INPUT is a session directory or a CSV with header t,x,z,psi "
        "(s, mm, mm, rad); a CSV with t,x,y,z,ux,uy,uz (unit forearm axis) is fitted in 3D.",
    )
    p.add_argument("input", metavar="INPUT", type=Path, help="a session directory or a grasp-path CSV")
    p.add_argument(
        "--method",
        choices=(*METHODS, "all"),
        default="all",
        help="the estimator; all: every 2-D method side by side",
    )
    p.add_argument("--json", action="store_true", help="print a JSON array, one object per method")
    p.add_argument("--psi-unit", choices=tuple(PSI_UNITS_RAD), default="rad", help="unit of the CSV's psi")
    p.add_argument(
        "--length-unit", choices=tuple(LENGTH_UNITS_MM), default="mm", help="unit of the CSV's x, y, z"
    )
    p.add_argument(
        "--tolerance-mm",
        type=float,
        default=DEFAULT_TOLERANCE_MM,
        help="a length or the shoulder is flagged determined only when it is within this (default 10)",
    )
    p.add_argument(
        "--grasp-slip-mm",
        type=float,
        default=DEFAULT_GRASP_SLIP_MM,
        metavar="S",
        help="the slip of the grasp along the forearm during the lift that fit's and fit3d's 95 %% "
        f"intervals allow for (default {DEFAULT_GRASP_SLIP_MM:g}: the printed ring is held by friction "
        "alone; pass less only for a grasp checked not to slip)",
    )
    p.add_argument(
        "--subject",
        choices=tuple(SUBJECTS),
        default="dummy",
        help="whose arm: the dummy's shoulder is fixed in S, and off it fit3d models the dummy's own "
        "shoulder chain (its offset abduction and rotation axes, from the hardware parameters); a "
        "person's is a ball that rises with the humerus "
        f"(the intervals allow {PERSON_SHOULDER_MOTION_MM:g} mm of shoulder motion unless "
        f"--shoulder-motion-mm says otherwise, and l_h2 is determined only where the resting elbow "
        f"shows it beside {PERSON_TISSUE_MM:g} mm of soft tissue at the grasp)",
    )
    p.add_argument(
        "--shoulder-motion-mm",
        type=float,
        default=None,
        metavar="M",
        help="how far the shoulder may move over the lift; every method's l1 and shoulder intervals "
        "allow for it (default: 0 for the dummy, the --subject person figure for a person)",
    )
    p.set_defaults(func=run)


def shoulder_motion_of(args: argparse.Namespace) -> float:
    """The shoulder-motion budget (mm) of --subject and --shoulder-motion-mm, checked."""
    given = args.shoulder_motion_mm
    return check_shoulder_motion(SUBJECTS[args.subject] if given is None else given)


def _is_3d_csv(path: Path) -> bool:
    try:
        with open(path, encoding="utf-8-sig") as f:  # -sig: spreadsheets write a BOM
            header = {h.strip() for h in f.readline().split(",")}
    except OSError as e:
        raise DummyarmError(f"cannot read {path}: {e.strerror}") from e
    except UnicodeDecodeError:
        raise DummyarmError(f"{path} is not a text CSV file (not UTF-8)") from None
    return "psi" not in header and set(CSV3D_COLUMNS) <= header


def _session_path_3d(session: Any, grasp: GraspPath) -> GraspPath3D:
    """The session's grasp path in 3D: the TCP's poses from the grasp on, in S (mm), with the
    forearm axis the TCP frame's --forearm-axis expressed in S (what fit3d fits)."""
    from dummyarm.arm.frame import orientations_in_plane, points_in_plane

    robot, frame = session.robot, session.frame
    keep = robot.t_ns >= session.grasp_time_ns
    quaternion_s = orientations_in_plane(frame, robot.quaternion_wxyz[keep])
    axis = Rotation.from_quat(quaternion_s, scalar_first=True).apply(np.asarray(frame.forearm_axis))
    t_s = (robot.t_ns[keep] - session.grasp_time_ns) * 1e-9
    return GraspPath3D(t_s, points_in_plane(frame, robot.position_m[keep]), axis, notes=grasp.notes)


def session_chain(path: Path) -> Any:
    """The dummy's shoulder chain (fit3d's) from the parameter file a session recorded, if it is
    still there; else the packaged one's, with a note. None for a CSV (fit3d takes the packaged)."""
    from dummyarm.estimate.dummy_chain import dummy_chain

    if not path.is_dir():
        return None
    try:
        source = json.loads((path / "meta.json").read_text(encoding="utf-8")).get("params_file")
    except (OSError, ValueError, AttributeError):
        source = None
    if source and Path(source).is_file():
        return dummy_chain(str(source))
    if source:
        print(
            f"note: {source} (the session's parameter file) is gone: fit3d takes the packaged "
            "dummy's shoulder chain",
            file=sys.stderr,
        )
    return dummy_chain()


def load_input(
    path: Path, psi_unit: str = "rad", length_unit: str = "mm"
) -> tuple[GraspPath | GraspPath3D, Truth | None]:
    """The path from a session directory (with its truth, if any) or a CSV file."""
    grasp, truth, _ = load_input_3d(path, psi_unit, length_unit)
    return grasp, truth


def load_input_3d(
    path: Path, psi_unit: str = "rad", length_unit: str = "mm", three_d: bool = False
) -> tuple[GraspPath | GraspPath3D, Truth | None, float]:
    """`load_input`, with a session's path in 3D when `three_d` (for fit3d), and how far a
    session's grasp left S (mm; 0 for a CSV, whose path in S says nothing of it: plane_check.py)."""
    if path.is_dir():
        from dummyarm.session.layout import TRUTH_NAME
        from dummyarm.session.reader import grasp_path_of, load, truth_of, warn_if_inconsistent

        session = load(path)  # once: the path and its truth come from one read
        warn_if_inconsistent(session)
        grasp = grasp_path_of(session)
        path3d = _session_path_3d(session, grasp)
        truth = truth_of(session)
        if truth is None and (path / TRUTH_NAME).is_file():
            print(f"note: {path} recorded no dummy: no ground truth to compare with", file=sys.stderr)
        return (path3d if three_d else grasp), truth, off_plane_mm(path3d)
    if not path.exists():
        raise DummyarmError(f"{path}: no such file or session directory")
    grasp = read_csv3d(path, length_unit) if _is_3d_csv(path) else read_csv(path, psi_unit, length_unit)
    check_units(grasp, length_unit)  # here, where the unit the user gave is known, for every method
    return grasp, None, 0.0


def run_methods(
    grasp: GraspPath | GraspPath3D,
    method: str,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
    shoulder_motion_mm: float = 0.0,
    tissue_mm: float = 0.0,
    subject: str = "dummy",
    **options: object,
) -> list[EstimateResult]:
    budgets = {
        "grasp_slip_mm": grasp_slip_mm,
        "shoulder_motion_mm": shoulder_motion_mm,
        "tissue_mm": tissue_mm,
        "subject": subject,
    }
    if isinstance(grasp, GraspPath3D):
        if method not in ("fit3d", "all"):
            raise DummyarmError(f"a 3D path (t,x,y,z,ux,uy,uz) is fitted by 'fit3d', not {method!r}")
        return [estimate(grasp, "fit3d", tolerance_mm=tolerance_mm, **budgets, **options)]
    names = list(METHODS_2D) if method == "all" else [method]
    return with_disagreements([estimate(grasp, m, tolerance_mm=tolerance_mm, **budgets) for m in names])


def with_disagreements(results: list[EstimateResult]) -> list[EstimateResult]:
    """Each result, warned wherever another method's determined value differs beyond both tolerances."""
    out = []
    for r in results:
        extra = []
        for o in results:
            if o is r:
                continue
            for qty, a, b in (
                ("l1", r.l1_mm, o.l1_mm),
                ("l2", r.l2_mm, o.l2_mm),
                (
                    "shoulder",
                    0.0,
                    float(np.hypot(r.shoulder_x_mm - o.shoulder_x_mm, r.shoulder_z_mm - o.shoulder_z_mm)),
                ),
            ):
                both = getattr(r, f"{qty}_determined") and getattr(o, f"{qty}_determined")
                if both and abs(a - b) > r.tolerance_mm + o.tolerance_mm:
                    extra.append(
                        f"{qty} disagrees with {o.method} by {abs(a - b):.1f} mm, beyond both tolerances "
                        f"(+-{r.tolerance_mm:g} mm each): at least one of them is wrong"
                    )
        out.append(dataclasses.replace(r, warnings=r.warnings + tuple(extra)) if extra else r)
    return out


def _json_num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _fmt(v: float | None, nd: int = 1) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.{nd}f}"


def _ci(p: tuple[float, float] | None) -> str:
    return "-" if p is None else f"±{(p[1] - p[0]) / 2:.1f}"


def run(args: argparse.Namespace) -> int:
    if not (0.0 < args.tolerance_mm < 1000.0):
        raise DummyarmError(f"--tolerance-mm must be in (0, 1000) mm; got {args.tolerance_mm:g}")
    check_grasp_slip(args.grasp_slip_mm)  # before reading: a bad option fails at once
    motion = shoulder_motion_of(args)
    grasp, truth, off_mm = load_input_3d(args.input, args.psi_unit, args.length_unit, args.method == "fit3d")
    tissue = PERSON_TISSUE_MM if args.subject == "person" else 0.0
    three_d = isinstance(grasp, GraspPath3D) and args.subject == "dummy"
    options = {"chain": session_chain(args.input)} if three_d and args.input.is_dir() else {}
    results = run_methods(
        grasp, args.method, args.tolerance_mm, args.grasp_slip_mm, motion, tissue, args.subject, **options
    )
    results = [block_off_plane(r, off_mm) for r in results]
    metrics = [
        table1_metrics(r, truth) if truth is not None and r.method != "fit3d" else None for r in results
    ]
    if args.json:
        out = []
        for r, m in zip(results, metrics, strict=True):
            obj = r.to_json()
            obj["metrics"] = None if m is None else {k: _json_num(v) for k, v in vars(m).items()}
            out.append(obj)
        print(json.dumps(out, indent=2, allow_nan=False, default=lambda v: None))
        return 0
    print(f"{len(grasp.t_s)} samples from {args.input}")
    head = ("method", "l1 mm", "95%", "l2 mm", "95%", "shoulder x", "z mm", "determined", "ms")
    print("{:6} {:>8} {:>7} {:>8} {:>7} {:>11} {:>7} {:>12} {:>8}".format(*head))
    for r in results:
        det = ",".join(q for q in ("l1", "l2", "shoulder") if getattr(r, f"{q}_determined")) or "none"
        print(
            f"{r.method:6} {_fmt(r.l1_mm):>8} {_ci(r.l1_ci95_mm):>7} {_fmt(r.l2_mm):>8} "
            f"{_ci(r.l2_ci95_mm):>7} {_fmt(r.shoulder_x_mm):>11} {_fmt(r.shoulder_z_mm):>7} "
            f"{det:>12} {r.runtime_s * 1e3:>8.2f}"
        )
    for r in results:
        for w in r.warnings:
            print(f"  {r.method}: {w}")
    if truth is not None:
        s = (truth.shoulder_x_mm, truth.shoulder_z_mm)
        print(
            f"truth: l1 {truth.l1_mm:.1f} mm, l2 {truth.l2_mm:.1f} mm, shoulder ({s[0]:.1f}, {s[1]:.1f}) mm"
        )
        print(
            f"{'method':6} {'mu q1':>8} {'mu q2 rad':>10} {'mu elbow':>9} {'sd elbow':>9} {'shoulder mm':>12}"
        )
        for r, m in zip(results, metrics, strict=True):
            if m is not None:
                print(
                    f"{r.method:6} {_fmt(m.mu_q1_rad, 4):>8} {_fmt(m.mu_q2_rad, 4):>10} "
                    f"{_fmt(m.mu_elbow_mm, 2):>9} {_fmt(m.sigma_elbow_mm, 2):>9} "
                    f"{_fmt(m.shoulder_error_mm, 2):>12}"
                )
    return 0
