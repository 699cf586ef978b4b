"""Mass, centre of mass and inertia of the dummy's moving bodies, from the CAD: the printed parts
(mass and centre from the print model or a slicer, inertia of the solid's shape scaled to that
mass), the lead shot spread through its chamber (the assembly guide pads the free space), and the
bought parts as point masses where they are fitted.

The twin's bodies are the groups of parts that move together: `humerus` (everything moved by
shoulder flexion), `forearm` (by elbow flexion or pronation) and `hand` (by wrist flexion).
`twin_inertials` writes them for the twin (host/dummyarm/twin/dummy_inertials.json), each
relative to its body's joint point, so the twin needs no build123d.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dummyarm.hardware.model import Model
from dummyarm.hardware.parts import hand
from dummyarm.hardware.parts import weight_holder as wh

TWIN_BODIES = {
    "humerus": ("shoulder_flexion",),
    "forearm": ("elbow_flexion", "forearm_pronation"),
    "hand": ("wrist_flexion",),
}
LINK_BODIES = {"upper_arm": ("humerus",), "forearm": ("forearm", "hand")}
KG_MM2_PER_KG_M2 = 1e6


@dataclass(frozen=True)
class MassProperties:
    mass_kg: float
    centre_mm: tuple[float, float, float]  # assembly frame at the zero pose
    inertia_kg_mm2: np.ndarray  # 3 x 3, about centre_mm, assembly axes

    def __add__(self, other: MassProperties) -> MassProperties:
        m = self.mass_kg + other.mass_kg
        c = (self.mass_kg * np.array(self.centre_mm) + other.mass_kg * np.array(other.centre_mm)) / m
        total = np.zeros((3, 3))
        for part in (self, other):
            d = np.array(part.centre_mm) - c
            total += part.inertia_kg_mm2 + part.mass_kg * (d @ d * np.eye(3) - np.outer(d, d))
        return MassProperties(m, (float(c[0]), float(c[1]), float(c[2])), total)


def _point(mass_kg: float, at_mm: tuple[float, float, float]) -> MassProperties:
    return MassProperties(mass_kg, tuple(float(v) for v in at_mm), np.zeros((3, 3)))


def _printed(model: Model, name: str) -> MassProperties:
    pp = model.parts[name]
    assert pp.mass is not None
    shape = np.array(pp.solid.matrix_of_inertia)  # density 1 (mass = volume), about the centroid
    return MassProperties(pp.mass.mass_kg, pp.mass.centre_mm, shape * pp.mass.mass_kg / pp.solid.volume)


def _shot(model: Model, holder: str) -> MassProperties:
    m = model.shot_kg[holder]
    centre = model.shot_centre_mm(holder)
    if holder == "hand":
        x0, x1, y0, y1, z0, z1 = hand.paddle(model.params, model.layout).chamber()
        a, b, c = x1 - x0, y1 - y0, z1 - z0
        inertia = m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    else:  # an annulus along x
        h = model.holders[holder]
        r_in, r_out = wh.inner_wall_r(model.layout), h.outer_r - model.layout.dims.wall
        length = h.x1 - h.x0 - wh.BASE_MM
        radial = (r_in**2 + r_out**2) / 2
        inertia = m * np.diag([radial, radial / 2 + length**2 / 12, radial / 2 + length**2 / 12])
    return MassProperties(m, centre, inertia)


def body_mass_properties(model: Model, body: str) -> MassProperties:
    joints = TWIN_BODIES[body]
    pieces = [_printed(model, n) for n, pp in model.parts.items() if pp.moved_by in joints]
    pieces += [
        _shot(model, holder)
        for holder in model.shot_kg
        if model.parts[holder].moved_by in joints and model.shot_kg[holder] > 0
    ]
    pieces += [
        _point(f.item.mass_kg * f.item.quantity, f.at_mm) for f in model.bought if f.moved_by in joints
    ]
    total = pieces[0]
    for piece in pieces[1:]:
        total = total + piece
    return total


def link_mass_properties(model: Model, link: str) -> MassProperties:
    bodies = [body_mass_properties(model, b) for b in LINK_BODIES[link]]
    total = bodies[0]
    for b in bodies[1:]:
        total = total + b
    return total


# Where each twin body's frame starts (dummyarm.twin.mjcf puts them there).
BODY_ORIGIN_X = {
    "humerus": lambda model: 0.0,
    "forearm": lambda model: model.layout.elbow_axis_x,
    "hand": lambda model: model.layout.wrist_axis_x,
}


def twin_body(model: Model, body: str) -> dict[str, object]:
    """One body for the twin: mass, centre relative to the body's joint point (mm), and the
    inertia tensor about the centre (kg m^2: xx, yy, zz, xy, xz, yz), assembly axes."""
    mp = body_mass_properties(model, body)
    origin = (BODY_ORIGIN_X[body](model), 0.0, 0.0)
    i = mp.inertia_kg_mm2 / KG_MM2_PER_KG_M2
    return {
        "mass_kg": round(float(mp.mass_kg), 6),
        "centre_mm": [round(c - o, 3) for c, o in zip(mp.centre_mm, origin, strict=True)],
        "inertia_kg_m2": [round(float(v), 9) for v in (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])],
    }


# Bodies and the length each depends on: the humerus' parts change with l1 only, the forearm's
# and hand's with l2 only (the forearm holder's length sets the ring, and its shot the hand's).
BODY_LENGTH = {"humerus": "l1_mm", "forearm": "l2_mm", "hand": "l2_mm"}


def twin_inertials(models: dict[tuple[float, float], Model]) -> dict[str, object]:
    """The twin's three bodies over the built sizes, each on the grid of the length it depends on
    (the twin interpolates between them)."""
    any_model = next(iter(models.values()))
    doc: dict[str, object] = {
        "about": "the dummy's moving bodies from its CAD (dummyarm.hardware.massprops); regenerate with "
        "`python tools/twin_inertials.py`; a test keeps this file current",
        "m1_kg": any_model.params.m1_kg,
        "m2_kg": any_model.params.m2_kg,
        "slicer_config": any_model.settings.source.name,
    }
    for body, length in BODY_LENGTH.items():
        index = 0 if length == "l1_mm" else 1
        by_length = {size[index]: model for size, model in sorted(models.items())}
        doc[body] = {length: sorted(by_length)} | {
            "bodies": [twin_body(by_length[v], body) for v in sorted(by_length)]
        }
    return doc
