"""An online estimate the stop rules read as determined, for tests of what acts on one."""

from __future__ import annotations

from dummyarm.identify.online import Snapshot


def determined_snapshot(**fields: object) -> Snapshot:
    """A 300/200 arm determined to within +-2 mm, its elbow moved 40 mm; `fields` replace any value."""
    values: dict[str, object] = {
        "t_s": 10.0,
        "l1_mm": 300.0,
        "l1_halfwidth_mm": 2.0,
        "l2_mm": 200.0,
        "l2_halfwidth_mm": 2.0,
        "flagged_determined": True,
        "elbow_travel_mm": 40.0,
        "q1_deg": 20.0,
        "q2_deg": 60.0,
        "shoulder_xz_mm": (-300.0, -40.0),
        "elbow_xz_mm": (-185.0, 140.0),
        "grasp_xz_mm": (0.0, 200.0),
        "l2_flagged": True,
        "shoulder_halfwidth_mm": 2.0,
        "shoulder_flagged": True,
    }
    values.update(fields)
    return Snapshot(**values)
