"""The hardware parameter file: one source for CAD, twin and calibration.

It ships inside the package (dummyarm/data/params.toml, read through importlib.resources, so a
wheel has it too); in a checkout hardware/params.toml is a link to that same file.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from dummyarm.errors import DummyarmError

PACKAGED: Traversable = resources.files("dummyarm").joinpath("data", "params.toml")


@dataclass(frozen=True)
class Joint:
    name: str
    block: str
    range_deg: tuple[float, float]
    adc_pin: str
    cal_counts: tuple[int, int]
    cal_deg: tuple[float, float]
    # what the printed joint resists turning with (the twin applies them): dry friction torque,
    # viscous damping and the reflected inertia of what turns with it
    friction_nm: float = 0.0
    damping_nms: float = 0.0
    armature_kg_m2: float = 0.0

    @property
    def adc_channel(self) -> int:
        return int(self.adc_pin.removeprefix("A"))

    @property
    def nominal_gain_rad_per_count(self) -> float:
        """Slope of the two-point calibration, rad per 10-bit count."""
        (c0, c1), (a0, a1) = self.cal_counts, self.cal_deg
        return math.radians(a1 - a0) / (c1 - c0)

    @property
    def nominal_offset_rad(self) -> float:
        return math.radians(self.cal_deg[0]) - self.nominal_gain_rad_per_count * self.cal_counts[0]


@dataclass(frozen=True)
class HardwareParams:
    l1_mm: float
    l2_mm: float
    l1_range_mm: tuple[float, float]
    l2_range_mm: tuple[float, float]
    forearm_length_mm: float
    hand_length_mm: float
    m1_kg: float
    m2_kg: float
    bone_diameter_mm: float
    shoulder_height_mm: float
    elbow_rest_height_mm: float
    ring: dict[str, float]
    joints: tuple[Joint, ...]
    potentiometer: dict[str, float]
    print: dict[str, object]
    source: Path
    mount: dict[str, float] = dataclasses.field(default_factory=dict)
    weights: dict[str, object] = dataclasses.field(default_factory=dict)
    friction: dict[str, object] = dataclasses.field(default_factory=dict)

    def joint(self, name: str) -> Joint:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)

    def with_lengths(self, l1_mm: float | None = None, l2_mm: float | None = None) -> HardwareParams:
        """The same dummy with another humerus length or ring position, checked against the ranges."""
        new = dataclasses.replace(
            self,
            l1_mm=self.l1_mm if l1_mm is None else float(l1_mm),
            l2_mm=self.l2_mm if l2_mm is None else float(l2_mm),
        )
        new.validate()
        return new

    def validate(self) -> None:
        for name, value, (lo, hi) in (
            ("l1", self.l1_mm, self.l1_range_mm),
            ("l2", self.l2_mm, self.l2_range_mm),
        ):
            if not lo <= value <= hi:
                raise DummyarmError(f"{name} = {value:g} mm is outside the dummy's range {lo:g}..{hi:g} mm")
        if self.l2_mm + self.ring["width_mm"] / 2 > self.forearm_length_mm:
            raise DummyarmError(
                f"l2 = {self.l2_mm:g} mm puts the ring past the forearm ({self.forearm_length_mm:g} mm)"
            )
        if len(self.joints) != 6:
            raise DummyarmError(f"{self.source}: expected 6 joints, found {len(self.joints)}")
        for j in self.joints:
            if min(j.friction_nm, j.damping_nms, j.armature_kg_m2) < 0.0:
                raise DummyarmError(
                    f"{self.source}: joint {j.name} has a negative friction, damping or armature"
                )


def load(path: str | os.PathLike[str] | None = None) -> HardwareParams:
    """Read the parameter file: `path`, else $DUMMYARM_PARAMS, else the packaged one."""
    chosen = path or os.environ.get("DUMMYARM_PARAMS")
    p = Path(chosen) if chosen else PACKAGED
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DummyarmError(f"hardware parameter file not found: {p}") from None
    except tomllib.TOMLDecodeError as e:
        raise DummyarmError(f"{p} is not valid TOML: {e}") from None
    try:
        arm = doc["arm"]
        joints = tuple(
            Joint(
                name=j["name"],
                block=j["block"],
                range_deg=tuple(j["range_deg"]),
                adc_pin=j["adc_pin"],
                cal_counts=tuple(j["cal_counts"]),
                cal_deg=tuple(j["cal_deg"]),
                friction_nm=float(j.get("friction_nm", 0.0)),
                damping_nms=float(j.get("damping_nms", 0.0)),
                armature_kg_m2=float(j.get("armature_kg_m2", 0.0)),
            )
            for j in doc["joints"]
        )
        params = HardwareParams(
            l1_mm=float(arm["l1_mm"]),
            l2_mm=float(arm["l2_mm"]),
            l1_range_mm=tuple(arm["l1_range_mm"]),
            l2_range_mm=tuple(arm["l2_range_mm"]),
            forearm_length_mm=float(arm["forearm_length_mm"]),
            hand_length_mm=float(arm["hand_length_mm"]),
            m1_kg=float(arm["m1_kg"]),
            m2_kg=float(arm["m2_kg"]),
            bone_diameter_mm=float(arm["bone_diameter_mm"]),
            shoulder_height_mm=float(arm["shoulder_height_mm"]),
            elbow_rest_height_mm=float(arm["elbow_rest_height_mm"]),
            ring=dict(doc["ring"]),
            joints=joints,
            potentiometer=dict(doc["potentiometer"]),
            print=dict(doc["print"]),
            source=Path(str(p)),  # a real file: pip installs packages unzipped
            mount=dict(doc.get("mount", {})),
            weights=dict(doc.get("weights", {})),
            friction=dict(doc.get("friction", {})),
        )
    except KeyError as e:
        raise DummyarmError(f"{p}: missing entry {e}") from None
    params.validate()
    return params
