"""Why the twin's LS row is far from the paper's: path features and LS's sensitivity, with joint friction.

For the six Table 1 arms (twin, robot stiffness 100 N/m, 40 % speed), with the dummy's joints as
params.toml gives them (the pots' catalogue torque plus the bearings' design value, the wrist
damper), with the twin's earlier joints (0.02 N m, 0.02 N m s), and with stiffer printed joints
(dry friction 0.3 and 0.6 N m, damping 0.5 N m s; all three on shoulder and elbow flexion, set on
the compiled model by `dummyarm.twin.paths`), and with a stiffer robot (160 and 400 N/m: longer
lifts), prints the path features of
`dummyarm.reproduce.ls_row` (the forearm angle psi where the elbow starts to lift, the lift's
span, how far psi turns during the lift, the share of samples before it), LS (eq. 28 over every
sample, as the paper) beside the paper's, and LS's l_h1 over the lift samples alone with the true
l_h2 and its sensitivity d l_h1 / d l_h2 there, which is what turns LS's forearm error into its
humerus error. Run: `python tests/bench/ls_row_study.py [--quick]` (--quick: one arm, one variant).
"""

from __future__ import annotations

import itertools
import sys

import numpy as np
from dummyarm.estimate import estimate
from dummyarm.reproduce.ls_row import features
from dummyarm.reproduce.table import paper_rows
from dummyarm.twin.paths import TwinPathSpec, twin_path

ARMS = [(330, 200), (330, 180), (300, 200), (300, 180), (270, 200), (270, 180)]
VARIANTS = {
    "params.toml joints (pots + bearings, wrist damper)": {},
    "earlier twin joints 0.02 N m, 0.02 N m s": {"joint_friction_nm": 0.02, "joint_damping_nms": 0.02},
    "friction 0.3 N m": {"joint_friction_nm": 0.3},
    "friction 0.6 N m": {"joint_friction_nm": 0.6},
    "damping 0.5 N m s": {"joint_damping_nms": 0.5},
    "robot x/z stiffness 160 N/m (longer lift)": {"stiffness_n_m": 160.0},
    "robot x/z stiffness 400 N/m": {"stiffness_n_m": 400.0},
}


def main() -> None:
    paper = {(r["l_h1"], r["l_h2"]): r for r in paper_rows() if r["method"] == "LS"}
    head = (
        "arm",
        "lift@psi",
        "span",
        "dpsi",
        "before",
        "LS l2",
        "(paper)",
        "LS l1",
        "(paper)",
        "l1 lift",
        "dl1/dl2",
    )
    quick = "--quick" in sys.argv[1:]
    arms = ARMS[:1] if quick else ARMS
    for name, extra in itertools.islice(VARIANTS.items(), 1 if quick else None):
        print(f"\n{name}")
        print("{:8} {:>8} {:>5} {:>5} {:>6} {:>7} {:>8} {:>7} {:>8} {:>8} {:>8}".format(*head))
        errors = []
        for l1, l2 in arms:
            path, truth = twin_path(TwinPathSpec(l1, l2, **{"stiffness_n_m": 100.0, **extra}))
            f = features(path.x_mm, path.z_mm, path.psi_rad, truth.q1_rad, l2)
            ls = estimate(path, "ls")
            p = paper[(l1, l2)]
            errors.append(ls.l1_mm - l1)
            print(
                f"{l1}/{l2:<4} {f.lift_at_psi_deg:>8.0f} {f.lift_span_deg:>5.1f} "
                f"{f.psi_turn_in_lift_deg:>5.1f} {f.before_lift_share:>6.0%} {ls.l2_mm:>7.1f} "
                f"{p['l_h2_est']:>8.1f} {ls.l1_mm:>7.1f} "
                f"{p['l_h1_est']:>8.1f} {f.l1_lift_true_l2_mm:>8.1f} {f.dl1_dl2:>8.1f}"
            )
        print(f"mean LS l_h1 error {np.mean(errors):+.1f} mm (paper -10.2 mm)")
    print("\npaper: LS l_h2 +16..+33 mm off and l_h1 -28..+3 mm off, so |d l1/d l2| < ~1.1 on its bench")


if __name__ == "__main__":
    main()
