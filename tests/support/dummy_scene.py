"""The twin's dummy alone in a MuJoCo scene: its MJCF (the CAD's joint origins and axes) under
MuJoCo's forward kinematics, for paths that the estimators' own chain did not make."""

from __future__ import annotations

import dataclasses
import math

import mujoco
from dummyarm import params as hw
from dummyarm.twin.mjcf import dummy_body


def dummy_scene(l1_mm: float, l2_mm: float, heading_deg: float = 0.0) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The dummy of these lengths, seated turned `heading_deg` about the vertical."""
    p = dataclasses.replace(hw.load(), l1_mm=l1_mm, l2_mm=l2_mm)
    body = dummy_body(p, heading_rad=math.radians(heading_deg))
    xml = (
        '<mujoco><compiler angle="degree" autolimits="true"/><default>'
        '<default class="dummy"><geom contype="0" conaffinity="0"/></default>'
        '<default class="visual"><geom contype="0" conaffinity="0" mass="0"/></default>'
        f"</default><worldbody>{body}</worldbody></mujoco>"
    )
    model = mujoco.MjModel.from_xml_string(xml)
    return model, mujoco.MjData(model)
