"""Write a built model: every part as STL and 3MF (in print orientation, on the bed) and
STEP (in the assembly frame at the zero pose), the BOM, and renders of the assembly.

Files are written to a temporary folder next to the output and moved in only when every
part has passed its checks, so a failed build never leaves half a set behind.
"""

from __future__ import annotations

import csv
import locale
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from build123d import Mesher, Solid, export_step

from dummyarm.errors import DummyarmError
from dummyarm.hardware.mesh import ANGULAR_TOLERANCE_RAD, DEFAULT_TOLERANCE_MM, print_pose, to_mesh
from dummyarm.hardware.model import Model, PartMass, PrintedPart, size_shot


def print_settings_text(model: Model) -> str:
    v = model.settings.values
    return (
        f"{v.get('filament_type', 'PLA')}, {v['layer_height']} mm layers, {v['perimeters']} perimeters, "
        f"{v['top_solid_layers']}/{v['bottom_solid_layers']} top/bottom layers, {v['fill_density']} "
        f"{v.get('fill_pattern', '')} infill ({model.settings.source.name})"
    )


def print_orientation(pp: PrintedPart, bed_mm: tuple[float, float, float]) -> Solid:
    """The part turned so `pp.up` points up, resting on the bed, centred on it."""
    return print_pose(pp.solid, pp.up, bed_mm)[0]


def check_fits_bed(name: str, solid: Solid, bed_mm: tuple[float, float, float]) -> None:
    size = solid.bounding_box().size
    if bed_mm[0] < size.X or bed_mm[1] < size.Y or bed_mm[2] < size.Z:
        raise DummyarmError(
            f"{name} is {size.X:.0f} x {size.Y:.0f} x {size.Z:.0f} mm and does not fit the "
            f"{bed_mm[0]:g} x {bed_mm[1]:g} x {bed_mm[2]:g} mm bed"
        )


NOT_PRINTED = {"filament_m": "", "print_time_h": "", "printed_figures_from": ""}


def bom_rows(model: Model) -> list[dict[str, str]]:
    """One row per printed part (with the filament, time and mass of printing it, and whether
    those come from the mass model or a slicer), per bought item and link, and per shot bag."""
    p = model.params
    settings = print_settings_text(model)
    rows = []
    for pp in model.parts.values():
        assert pp.mass is not None
        rows.append(
            {
                "part": f"{pp.name} (printed)",
                "quantity": "1",
                "source_or_print_settings": f"{settings}, supports: {pp.supports}",
                "mass_kg": f"{pp.mass.mass_kg:.4f}",
                "link": pp.link,
                "filament_m": f"{pp.mass.filament_mm / 1000:.2f}",
                "print_time_h": f"{pp.mass.print_time_s / 3600:.2f}",
                "printed_figures_from": pp.mass.source,
            }
        )
    merged: dict[tuple[str, str], list] = {}
    for fitted in model.bought:
        key = (fitted.item.name, fitted.link)
        entry = merged.setdefault(key, [fitted.item, 0])
        entry[1] += fitted.item.quantity
    for (name, link), (item, qty) in merged.items():
        rows.append(
            {
                "part": name,
                "quantity": str(qty),
                "source_or_print_settings": item.source,
                "mass_kg": f"{item.mass_kg * qty:.4f}",
                "link": link,
                **NOT_PRINTED,
            }
        )
    for holder, kg in model.shot_kg.items():
        rows.append(
            {
                "part": f"{p.weights['material']}, into {holder}",
                "quantity": "1",
                "source_or_print_settings": f"weigh {kg * 1000:.0f} g on a kitchen scale",
                "mass_kg": f"{kg:.4f}",
                "link": model.parts[holder].link,
                **NOT_PRINTED,
            }
        )
    side = p.mount["profile_mm"]
    rows.append(
        {
            "part": f"aluminium profile {side:g}x{side:g} mm, 200 or 350 mm long",
            "quantity": "1",
            "source_or_print_settings": "profile supplier; clamp it to the table with two G-clamps",
            "mass_kg": "",
            "link": "base",
            **NOT_PRINTED,
        }
    )
    return rows


def write_bom(model: Model, path: Path) -> None:
    rows = bom_rows(model)
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def write_parts(
    model: Model,
    out: Path,
    formats: tuple[str, ...] = ("stl", "3mf", "step"),
    names: list[str] | None = None,
    suffix: str = "",
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
) -> None:
    """Write the parts (all, or `names`) into the folder out."""
    bed = tuple(float(v) for v in model.params.print["bed_mm"])
    for name in names or list(model.parts):
        pp = model.parts[name]
        placed = print_orientation(pp, bed)
        check_fits_bed(name, placed, bed)
        stem = f"{name}{suffix}"
        if "stl" in formats:
            to_mesh(placed, name, tolerance_mm).export(out / f"{stem}.stl")
        if "3mf" in formats:
            with process_locale_kept():
                mesher = Mesher()
                mesher.add_shape(
                    placed, linear_deflection=tolerance_mm, angular_deflection=ANGULAR_TOLERANCE_RAD
                )
                mesher.write(str(out / f"{stem}.3mf"))
        if "step" in formats and not export_step(pp.solid, str(out / f"{stem}.step")):
            raise DummyarmError(f"{name}: STEP export failed")


def use_slicer_masses(model: Model, sliced: dict, source: str) -> None:
    """Take each part's mass, filament and time from the slicer (the centre of mass stays the
    model's: a slicer reports none), and size the shot again."""
    for name, result in sliced.items():
        pp = model.parts[name]
        assert pp.mass is not None
        pp.mass = PartMass(result.mass_kg, pp.mass.centre_mm, result.filament_mm, result.print_time_s, source)
    size_shot(model)


@contextmanager
def process_locale_kept() -> Iterator[None]:
    """Restore the process locale after lib3mf, whose writer resets it to "C" (which would turn
    every later default text encoding in this process into ASCII)."""
    saved = locale.setlocale(locale.LC_ALL)
    try:
        yield
    finally:
        locale.setlocale(locale.LC_ALL, saved)


@contextmanager
def staged(out: Path) -> Iterator[Path]:
    """A temporary folder inside out whose files move into out only if the block succeeds."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # a file of that name, a read-only place
        raise DummyarmError(f"cannot create the output folder {out}: {e.strerror}") from None
    with tempfile.TemporaryDirectory(dir=out, prefix=".build-") as tmp:
        yield Path(tmp)
        for f in sorted(Path(tmp).iterdir()):
            os.replace(f, out / f.name)


def build_dir(model: Model, out: Path, slicer: str | None = None) -> list[str]:
    """Everything for one arm size: parts in three formats, bom.csv and the renders; with a
    slicer, also one G-code per part, whose filament mass replaces the model's (the shot is
    sized again from it)."""
    from dummyarm.hardware.render import render_all

    with staged(out) as tmp:
        write_parts(model, tmp)
        if slicer is not None:
            from dummyarm.hardware.slicer import slice_parts, slicer_version

            sliced = slice_parts(
                {n: tmp / f"{n}.stl" for n in model.parts}, model.settings.source, tmp, slicer
            )
            use_slicer_masses(model, sliced, slicer_version(slicer))
        write_bom(model, tmp / "bom.csv")
        render_all(model, tmp)
        names = sorted(f.name for f in tmp.iterdir())
    return names
