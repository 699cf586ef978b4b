"""The trust table: every method on the twin family, beside the paper's Table 1.

The family (`dummyarm.twin.paths.family_specs`: l_h1 270..330 x l_h2 180..200 mm x three robot
stiffnesses, elbow rises of ~22, 36 and 44 deg) is made once by the twin's physics and cached
under build/twin_paths/ (about 2 s a path the first time). Each clean path is perturbed as a bench
would (`dummyarm.estimate.perturb`): measurement noise, lifts cut short at 5-20 deg, outliers, a
lost stretch of samples, a slipping grasp, play in the grasp. Per method and quantity it prints
the mean |error|, the share flagged determined, the false-determined rate (determined but off by
more than the tolerance; target <= 1 %) and the 95 % intervals' coverage, then the disagreement
between methods. Run: `python tests/bench/estimate_trust.py [--quick]`.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Iterator

import numpy as np
from dummyarm.errors import DummyarmError
from dummyarm.estimate import estimate
from dummyarm.estimate.perturb import add_noise, add_outliers, backlash, drop_gap, slip, truncate_to_lift
from dummyarm.twin.paths import family_specs, twin_path

METHODS = ("ht", "ls", "fit")
PAPER_MEAN_ABS_MM = {"ht": (11.0, 1.8, 13.7), "ls": (18.2, 20.5, 12.1)}  # Table 1: |dl1|, |dl2|, shoulder


def cases(rng: np.random.Generator, path, truth) -> Iterator[tuple[str, object, object]]:
    def noisy(p, t, mm=0.3, rad=0.002):
        return add_noise(p, t, rng, mm, rad)

    yield ("clean", *noisy(path, truth, 0.1, 0.001))
    yield ("noise", *noisy(path, truth, 0.6, 0.004))
    for lift in (5.0, 10.0, 15.0, 20.0):
        yield (f"lift{lift:.0f}", *noisy(*truncate_to_lift(path, truth, lift)))
    yield ("outliers", *noisy(*add_outliers(path, truth, rng, 0.03)))
    yield ("gap", *noisy(*drop_gap(path, truth, 10.0, 60)))
    yield ("slip", *noisy(*slip(path, truth, 2.0)))
    yield ("backlash", *noisy(*backlash(path, truth, np.deg2rad(0.5))))


def family(quick: bool = False) -> Iterator[tuple[str, object, object]]:
    specs = family_specs()
    if quick:
        specs = specs[::4]
    for i, spec in enumerate(specs):
        path, truth = twin_path(spec)
        rng = np.random.default_rng(i)
        for name, p, t in cases(rng, path, truth):
            yield f"{spec.l1_mm:.0f}/{spec.l2_mm:.0f}/K{spec.stiffness_n_m:.0f}/{name}", p, t


def _errors(r, t) -> tuple[float, float, float]:
    return (
        r.l1_mm - t.l1_mm,
        r.l2_mm - t.l2_mm,
        float(np.hypot(r.shoulder_x_mm - t.shoulder_x_mm, r.shoulder_z_mm - t.shoulder_z_mm)),
    )


def _covered(r, t) -> tuple[bool | None, bool | None, bool | None]:
    def inside(ci, v):
        return None if ci is None or not np.all(np.isfinite(ci)) else bool(ci[0] <= v <= ci[1])

    sx, sz = inside(r.shoulder_x_ci95_mm, t.shoulder_x_mm), inside(r.shoulder_z_ci95_mm, t.shoulder_z_mm)
    return inside(r.l1_ci95_mm, t.l1_mm), inside(r.l2_ci95_mm, t.l2_mm), None if sx is None else (sx and sz)


def run(quick: bool = False) -> dict[str, dict[str, list]]:
    rows: dict[str, list] = {m: [] for m in METHODS}
    disagree = 0
    n_paths = 0
    for name, p, t in family(quick):
        n_paths += 1
        got = {}
        for m in METHODS:
            try:
                r = estimate(p, m)
            except DummyarmError as e:
                rows[m].append((name, None, str(e)))
                continue
            got[m] = r
            rows[m].append((name, r, t))
        det = [(m, r) for m, r in got.items() if r.l1_determined]
        for i in range(len(det)):
            for j in range(i + 1, len(det)):
                if abs(det[i][1].l1_mm - det[j][1].l1_mm) > det[i][1].tolerance_mm + det[j][1].tolerance_mm:
                    disagree += 1
    print(f"trust table: {n_paths} twin paths, tolerance 10 mm (paper: 6 dummy experiments)")
    print(
        f"{'method':6} {'qty':8} {'mean|d| all':>11} {'mean|d| det':>11} {'determined':>10} "
        f"{'false det':>9} {'coverage':>9} {'paper mean|d|':>13}"
    )
    for m in METHODS:
        ok = [(r, t) for _, r, t in rows[m] if r is not None]
        for k, qty in enumerate(("l1", "l2", "shoulder")):
            flag = [getattr(r, f"{qty}_determined") for r, _ in ok]
            err = np.array([abs(_errors(r, t)[k]) for r, t in ok])
            det = np.array(flag)
            fin = np.isfinite(err)
            false = int(np.sum(det & fin & (err > 10.0)) + np.sum(det & ~fin))
            cov = [c for c in (_covered(r, t)[k] for r, t in ok) if c is not None]
            paper = PAPER_MEAN_ABS_MM.get(m)
            print(
                f"{m:6} {qty:8} {np.nanmean(err):>11.1f} "
                f"{np.nanmean(err[det]) if det.any() else np.nan:>11.1f} "
                f"{det.mean():>10.1%} {false / max(det.sum(), 1):>9.2%} "
                f"{(np.mean(cov) if cov else np.nan):>9.1%} {(f'{paper[k]:.1f}' if paper else '-'):>13}"
            )
        failed = sum(1 for _, r, _ in rows[m] if r is None)
        if failed:
            print(f"{m:6} {failed} path(s) refused with an error (no estimate)")
    print(f"paths where two methods' determined l_h1 disagree beyond their tolerances: {disagree}")
    return rows


def targets(rows) -> None:
    """The issue's accuracy targets on the subsets they name."""
    print("\ntargets on twin paths (lifts >= 20 deg for HT, >= 25 deg for fit; clean and noise cases)")
    for m, lift_min in (("ht", 20.0), ("fit", 25.0)):
        sel = []
        for name, r, t in rows[m]:
            if r is None or name.split("/")[-1] not in ("clean", "noise"):
                continue
            if np.rad2deg(np.ptp(t.q1_rad)) >= lift_min:
                sel.append(_errors(r, t))
        e = np.abs(np.array(sel))
        print(
            f"{m:4} n={len(e):3d}  mean |dl1| {e[:, 0].mean():5.1f} mm  |dl2| {e[:, 1].mean():5.2f} mm  "
            f"shoulder {e[:, 2].mean():5.1f} mm"
        )


def main() -> None:
    warnings.simplefilter("ignore")
    rows = run("--quick" in sys.argv)
    targets(rows)
    if "--worst" in sys.argv:
        for m in METHODS:
            bad = [
                (name, _errors(r, t)[0], r.diagnostics.get("l1_halfwidth_mm"))
                for name, r, t in rows[m]
                if r is not None and r.l1_determined and abs(r.l1_mm - t.l1_mm) > 10
            ]
            print(m, "false l1:", bad[:20])


if __name__ == "__main__":
    main()
