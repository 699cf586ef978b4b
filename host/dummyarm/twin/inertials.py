"""The dummy's body masses, centres of mass and inertias for the twin, from the CAD.

They are computed by dummyarm.hardware.massprops (printed parts as a slicer lays them down,
lead shot, bought parts) and kept in dummy_inertials.json next to this module, so the twin runs
without build123d; tools/twin_inertials.py regenerates the file and a test keeps it current.
Between the built sizes each quantity is interpolated linearly in the length its body depends on.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np

from dummyarm.errors import DummyarmError
from dummyarm.params import HardwareParams

FILE = "dummy_inertials.json"
MASS_RTOL = 1e-6


@dataclass(frozen=True)
class BodyInertial:
    mass_kg: float
    centre_m: tuple[float, float, float]  # from the body's frame origin (its joint point), CAD axes
    inertia_kg_m2: tuple[float, ...]  # xx, yy, zz, xy, xz, yz about the centre (MJCF fullinertia)


@cache
def _document() -> dict:
    return json.loads(resources.files("dummyarm.twin").joinpath(FILE).read_text(encoding="utf-8"))


def dummy_inertials(params: HardwareParams) -> dict[str, BodyInertial]:
    """humerus, forearm and hand for params' l1 and l2."""
    doc = _document()
    for key, value in (("m1_kg", params.m1_kg), ("m2_kg", params.m2_kg)):
        if abs(doc[key] - value) > MASS_RTOL * value:
            raise DummyarmError(
                f"the twin's dummy inertials are for {key[:2]} = {doc[key]} kg, the parameter file says "
                f"{value} kg: regenerate them with `python tools/twin_inertials.py`"
            )
    out = {}
    for body in ("humerus", "forearm", "hand"):
        table = doc[body]
        length = "l1_mm" if "l1_mm" in table else "l2_mm"
        grid = np.array(table[length])
        at = params.l1_mm if length == "l1_mm" else params.l2_mm
        if not grid[0] <= at <= grid[-1]:
            raise DummyarmError(
                f"{length[:2]} = {at:g} mm is outside the twin's {grid[0]:g}..{grid[-1]:g} mm"
            )
        rows = table["bodies"]

        def interp(values: list[float], at: float = at, grid: np.ndarray = grid) -> float:
            return float(np.interp(at, grid, values))

        out[body] = BodyInertial(
            mass_kg=interp([r["mass_kg"] for r in rows]),
            centre_m=tuple(interp([r["centre_mm"][i] for r in rows]) / 1000 for i in range(3)),
            inertia_kg_m2=tuple(interp([r["inertia_kg_m2"][i] for r in rows]) for i in range(6)),
        )
    return out
