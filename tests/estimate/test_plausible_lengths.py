"""No flag on a length no arm has (estimate/plausible.py), and the planar methods off the plane.

The cases are twin paths where the flags were false before: HT's grasp circle won by the resting
samples (l_h2 = 1 mm, "determined"), and fit's shoulder on an arm abducted 20 deg.
"""

import dataclasses
import sys
from pathlib import Path

from dummyarm.estimate import estimate
from dummyarm.estimate.flags import Flag
from dummyarm.estimate.plane_check import block_off_plane, off_plane_mm
from dummyarm.estimate.plausible import block_implausible
from dummyarm.twin.paths import TwinPathSpec

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from tests.support.trust_3d import _noisy  # the trust bench's own noise draws


def test_a_forearm_of_a_millimetre_is_not_determined():
    """HT on this path once returned l_h2 = 1 mm flagged determined (the resting samples' tiny
    circle won the vote). Since the wrist damper was raised from 0.30 N m s the twin's path
    differs and the same seed gives an l_h2 far off but undetermined on its interval; the rule is
    checked on what HT returned then."""
    path, _, _, _, _ = _noisy(TwinPathSpec(300.0, 190.0, 130.0, shoulder_rise_mm=15.0), 1)
    r = estimate(path, "ht")
    assert not (r.l1_determined or r.l2_determined or r.shoulder_determined)
    model = dataclasses.replace(r.model, l2_mm=1.0)
    then = dataclasses.replace(r, model=model, flags={q: Flag(True, "") for q in r.flags})
    blocked = block_implausible(then)
    assert not any(blocked.flags[q].determined for q in ("l1", "l2", "shoulder"))
    assert "no arm's" in blocked.flags["l2"].reason


def test_the_planar_methods_are_blocked_where_the_path_leaves_the_plane():
    path, path3, _, _, _ = _noisy(TwinPathSpec(300.0, 190.0, 130.0, abduction_deg=20.0), 0)
    off = off_plane_mm(path3)
    assert off > 30.0
    r = block_off_plane(estimate(path, "fit"), off)
    assert not (r.l1_determined or r.l2_determined or r.shoulder_determined)
    assert "leaves the sagittal plane" in r.warnings[0]
    flat, flat3, _, _, _ = _noisy(TwinPathSpec(300.0, 190.0, 130.0), 0)
    assert off_plane_mm(flat3) < 5.0  # the twin's grasp gives a few mm off S on a lift in it
    assert block_off_plane(estimate(flat, "fit"), off_plane_mm(flat3)).l2_determined
