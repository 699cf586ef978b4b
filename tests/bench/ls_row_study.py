"""Why the twin's LS row is far from the paper's: path features and LS's sensitivity, with joint friction.

For the six Table 1 arms (twin, robot stiffness 100 N/m, 40 % speed) and for stiffer printed
joints (dry friction 0.3 and 0.6 N m, damping 0.5 N m s on shoulder and elbow flexion, set on the
compiled model by `dummyarm.twin.paths`), prints: the forearm angle psi where the elbow starts to
lift (q_h1 up 1 deg), the lift's span, how far psi turns during the lift, the share of samples
before it; LS (eq. 28 over every sample, as the paper) beside the paper's; and LS's l_h1 over the
lift samples alone with the true l_h2 and its sensitivity d l_h1 / d l_h2 there, which is what
turns LS's forearm error into its humerus error. Run: `python tests/bench/ls_row_study.py`.
"""

from __future__ import annotations

import numpy as np
from dummyarm.estimate import estimate
from dummyarm.estimate.circle import ls_circle
from dummyarm.estimate.pose import elbow_from_grasp
from dummyarm.reproduce.table import paper_rows
from dummyarm.twin.paths import TwinPathSpec, twin_path

ARMS = [(330, 200), (330, 180), (300, 200), (300, 180), (270, 200), (270, 180)]
VARIANTS = {
    "twin as is": {},
    "friction 0.3 N m": {"joint_friction_nm": 0.3},
    "friction 0.6 N m": {"joint_friction_nm": 0.6},
    "damping 0.5 N m s": {"joint_damping_nms": 0.5},
}


def main() -> None:
    paper = {(r["l_h1"], r["l_h2"]): r for r in paper_rows() if r["method"] == "LS"}
    head = (
        "arm",
        "lift@psi",
        "span",
        "dpsi",
        "turn%",
        "LS l2",
        "(paper)",
        "LS l1",
        "(paper)",
        "l1 lift",
        "dl1/dl2",
    )
    for name, extra in VARIANTS.items():
        print(f"\n{name}")
        print("{:8} {:>8} {:>5} {:>5} {:>6} {:>7} {:>8} {:>7} {:>8} {:>8} {:>8}".format(*head))
        for l1, l2 in ARMS:
            path, truth = twin_path(TwinPathSpec(l1, l2, 100.0, **extra))
            rise = np.rad2deg(truth.q1_rad - truth.q1_rad[0])
            lift = rise > 1.0
            i = int(np.argmax(lift))
            psi = np.rad2deg(path.psi_rad[lift])
            ls = estimate(path, "ls")
            r = [
                ls_circle(elbow_from_grasp(path.xz_mm[lift], path.psi_rad[lift], l2 + d)).r_mm
                for d in (-5.0, 0.0, 5.0)
            ]
            p = paper[(l1, l2)]
            print(
                f"{l1}/{l2:<4} {np.rad2deg(path.psi_rad[i]):>8.0f} {rise.max():>5.1f} {np.ptp(psi):>5.1f} "
                f"{i / len(path):>6.0%} {ls.l2_mm:>7.1f} {p['l_h2_est']:>8.1f} {ls.l1_mm:>7.1f} "
                f"{p['l_h1_est']:>8.1f} {r[1]:>8.1f} {(r[2] - r[0]) / 10.0:>8.1f}"
            )
    print("\npaper: LS l_h2 +16..+33 mm off and l_h1 -28..+9 mm off, so |d l1/d l2| < ~1.5 on its bench")


if __name__ == "__main__":
    main()
