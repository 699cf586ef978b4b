"""The trust bench's 3D and person conditions (issue #20), on paths the twin's physics made.

3D: the dummy abducted 0/20/40 deg and rotated 0/15 deg as the lift starts, both joints free with
their friction (the robot's eq. 3 line stays in its own XZ plane, so the lift pulls the arm off
its plane). Person: the shoulder centre rising 5/15/30 mm at 45 deg of elevation, and 4 mm of
soft tissue under the ring. Every path gets 0.2 mm and 0.1 deg of noise per sample. ht, ls and fit
see the path in S (x, z, psi), told how far it left S as `dummyarm estimate SESSION` tells them
(plane_check.py), fit3d the 3D path; each is run at the dummy's default (no shoulder motion;
fit3d models the dummy's shoulder chain) and as `--subject person` (the intervals allow 30 mm of
shoulder motion; fit3d's shoulder is a ball).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from dummyarm.arm.path import GraspPath, GraspPath3D
from dummyarm.errors import DummyarmError
from dummyarm.estimate import estimate
from dummyarm.estimate.plane_check import block_off_plane, off_plane_mm
from dummyarm.estimate.shoulder_motion import PERSON_SHOULDER_MOTION_MM
from dummyarm.estimate.tissue import PERSON_TISSUE_MM
from dummyarm.twin.paths import TwinPathSpec, twin_path, twin_path_3d

SIZES = ((300.0, 190.0, 130.0), (270.0, 180.0, 100.0), (330.0, 200.0, 160.0), (285.0, 200.0, 160.0))
POSTURES = tuple((a, r) for a in (0.0, 20.0, 40.0) for r in (0.0, 15.0))
PERSONS = ((5.0, 0.0), (15.0, 0.0), (30.0, 0.0), (0.0, 4.0))  # (shoulder rise, tissue) mm
NOISE_MM, NOISE_DEG = 0.2, 0.1
METHODS = ("ht", "ls", "fit", "fit3d")
BUDGETS = (("dummy", 0.0, 0.0), ("person", PERSON_SHOULDER_MOTION_MM, PERSON_TISSUE_MM))
TOLERANCE_MM = 10.0
SEEDS = 2  # noise draws per twin path at the full size


def conditions(quick: bool) -> Iterator[tuple[str, TwinPathSpec]]:
    sizes = SIZES[:1] if quick else SIZES
    postures = ((40.0, 15.0),) if quick else POSTURES
    persons = PERSONS[1:2] if quick else PERSONS
    for l1, l2, k in sizes:
        for a, r in postures:
            yield f"abd{a:.0f}/rot{r:.0f}", TwinPathSpec(l1, l2, k, abduction_deg=a, rotation_deg=r)
        for rise, tissue in persons:
            name = f"rise{rise:.0f}" if rise else f"tissue{tissue:.0f}"
            yield name, TwinPathSpec(l1, l2, k, shoulder_rise_mm=rise or None, tissue_mm=tissue or None)


def _noisy(spec: TwinPathSpec, seed: int) -> tuple[GraspPath, GraspPath3D, float, float, np.ndarray]:
    path, _ = twin_path(spec)
    path3, truth3 = twin_path_3d(spec)
    rng = np.random.default_rng(seed)
    n = len(path)
    xyz = path3.xyz_mm + rng.normal(0.0, NOISE_MM, (n, 3))
    axis = path3.forearm_axis + rng.normal(0.0, np.radians(NOISE_DEG), (n, 3))
    p3 = GraspPath3D(path3.t_s, xyz, axis)
    axis = p3.forearm_axis
    p2 = GraspPath(path.t_s, xyz[:, 0], xyz[:, 2], np.unwrap(np.arctan2(axis[:, 2], axis[:, 0])))
    return p2, p3, spec.l1_mm, spec.l2_mm, truth3.shoulder_xyz_mm


def _row(r, l1: float, l2: float, shoulder: np.ndarray) -> tuple:
    if r.method == "fit3d":
        got = np.array([r.shoulder_x_mm, r.shoulder_y_mm, r.shoulder_z_mm])
        sh_err = float(np.linalg.norm(got - shoulder))
    else:
        sh_err = float(np.hypot(r.shoulder_x_mm - shoulder[0], r.shoulder_z_mm - shoulder[2]))
    ci = r.l1_ci95_mm
    covered = None if ci is None or np.isnan(ci[0]) else bool(ci[0] <= l1 <= ci[1])
    return (
        abs(r.l1_mm - l1),
        abs(r.l2_mm - l2),
        sh_err,
        r.l1_determined,
        r.l2_determined,
        r.shoulder_determined,
        covered,
    )


def run(quick: bool = False) -> dict[tuple[str, str, str], list[tuple]]:
    rows: dict[tuple[str, str, str], list[tuple]] = {}
    seeds = 1 if quick else SEEDS
    for i, (cond, spec) in enumerate(c for c in conditions(quick) for _ in range(seeds)):
        p2, p3, l1, l2, shoulder = _noisy(spec, i)
        for method in METHODS:
            for subject, budget, tissue in BUDGETS:
                key = (cond, method, subject)
                try:
                    r = estimate(
                        p3 if method == "fit3d" else p2,
                        method,
                        shoulder_motion_mm=budget,
                        tissue_mm=tissue,
                        subject=subject,
                    )
                    r = block_off_plane(r, off_plane_mm(p3))  # as `dummyarm estimate SESSION` does
                except DummyarmError:
                    rows.setdefault(key, []).append(None)
                    continue
                rows.setdefault(key, []).append(_row(r, l1, l2, shoulder))
    return rows


def _mean(values: list[float]) -> float:
    v = np.array([x for x in values if np.isfinite(x)])
    return float(v.mean()) if v.size else float("nan")


def report(rows: dict[tuple[str, str, str], list[tuple]]) -> int:
    """Print the table; return the number of false "determined" values over every cell."""
    print(
        f"\n3D and person conditions (twin; noise {NOISE_MM:g} mm, {NOISE_DEG:g} deg; tolerance "
        f"{TOLERANCE_MM:g} mm; person = intervals for {PERSON_SHOULDER_MOTION_MM:g} mm of shoulder motion)"
    )
    head = ("condition", "method", "subject", "n", "|dl1|", "|dl2|", "|dsh|", "l1 det", "l1 false")
    head += ("l1 cov", "l2 det", "l2 false", "sh det", "sh false")
    print("{:12} {:6} {:7} {:>3} {:>6} {:>6} {:>6} {:>7} {:>8} {:>7} {:>7} {:>8} {:>7} {:>8}".format(*head))
    total_false = 0
    for (cond, method, subject), got in rows.items():
        ok = [g for g in got if g is not None]
        if not ok:
            print(f"{cond:12} {method:6} {subject:7} {len(got):>3} (every path refused)")
            continue
        a = np.array([g[:3] for g in ok], float)
        falses = []
        for k, col in ((0, 3), (1, 4), (2, 5)):
            det = np.array([g[col] for g in ok])
            falses.append(int(np.sum(det & ~(a[:, k] <= TOLERANCE_MM))))
        total_false += sum(falses)
        cov = [g[6] for g in ok if g[6] is not None]
        share = [np.mean([g[col] for g in ok]) for col in range(6)]
        print(
            f"{cond:12} {method:6} {subject:7} {len(got):>3} {_mean(a[:, 0]):>6.1f} {_mean(a[:, 1]):>6.1f} "
            f"{_mean(a[:, 2]):>6.1f} {share[3]:>7.0%} {falses[0]:>8} "
            f"{(np.mean(cov) if cov else np.nan):>7.0%} {share[4]:>7.0%} {falses[1]:>8} {share[5]:>7.0%} "
            f"{falses[2]:>8}"
        )
    print(f"false 'determined' over the 3D and person conditions: {total_false}")
    return total_false
