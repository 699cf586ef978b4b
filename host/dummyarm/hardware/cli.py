"""`dummyarm hardware build`: the printable dummy for any arm size in range."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from dummyarm import params as hw_params
from dummyarm.cli_numbers import number
from dummyarm.errors import DummyarmError

if TYPE_CHECKING:
    from dummyarm.hardware.model import Model


def register(subparsers: argparse._SubParsersAction) -> None:
    hw = subparsers.add_parser("hardware", help="printable hardware: CAD, BOM, renders")
    sub = hw.add_subparsers(dest="hardware_command", required=True, metavar="ACTION")
    b = sub.add_parser(
        "build",
        help="write STL/3MF/STEP of every part, bom.csv and renders for one arm size",
        description="Build the dummy for humerus length l1 and grasp distance l2 (mm).",
    )
    b.add_argument(
        "--l1",
        type=number(0.0, above=True, unit="mm"),
        help="humerus length, shoulder to elbow axis, mm (default: params file)",
    )
    b.add_argument(
        "--l2",
        type=number(0.0, above=True, unit="mm"),
        help="grasp distance, elbow axis to ring centre, mm (default: params file)",
    )
    b.add_argument("--out", type=Path, help="output folder (default: none; required unless --paper-set)")
    b.add_argument(
        "--paper-set",
        type=Path,
        metavar="DIR",
        help="write the paper's six configurations' STL set into DIR (default: no)",
    )
    b.add_argument(
        "--params",
        type=Path,
        help="hardware parameter file (default: $DUMMYARM_PARAMS, else the packaged params.toml)",
    )
    b.add_argument(
        "--slicer",
        choices=["prusa"],
        help="also slice every part (prusa: PrusaSlicer's CLI, with the print.ini beside params.toml): "
        "one G-code per part, and masses, filament and print times from the slicer (default: no slicing)",
    )
    b.set_defaults(func=run_build)


def run_build(args: argparse.Namespace) -> int:
    p = hw_params.load(args.params)
    for option, folder in (("--out", args.out), ("--paper-set", args.paper_set)):
        if folder is not None and folder.exists() and not folder.is_dir():  # refuse before the CAD
            raise DummyarmError(f"{option} {folder} exists and is not a folder")
    if args.paper_set is not None:
        if args.out or args.l1 is not None or args.l2 is not None or args.slicer:
            raise DummyarmError(
                "--paper-set writes fixed sizes; do not combine it with --l1/--l2/--out/--slicer"
            )
        from dummyarm.hardware.paper_set import write_paper_set

        for name in write_paper_set(p, args.paper_set):
            print(args.paper_set / name)
        return 0
    if args.out is None:
        raise DummyarmError("say where to write the files: --out DIR")
    if args.slicer:
        from dummyarm.hardware.slicer import slicer_program

        slicer_program(args.slicer)  # not installed: say so before the CAD
    from dummyarm.hardware.export import build_dir
    from dummyarm.hardware.model import build_model

    model = build_model(p.with_lengths(args.l1, args.l2))
    for name in build_dir(model, args.out, args.slicer):
        print(args.out / name)
    print(link_summary(model))
    return 0


def link_summary(model: Model) -> str:
    """Each link's printed, bought and shot mass, its total against the paper's, and its centre."""
    from dummyarm.hardware.massprops import link_mass_properties

    lines = []
    for link, target, label in (
        ("upper_arm", model.params.m1_kg, "upper arm (m1)"),
        ("forearm", model.params.m2_kg, "forearm and hand (m2)"),
    ):
        printed = sum(pp.mass.mass_kg for pp in model.parts.values() if pp.link == link)
        shot = sum(kg for h, kg in model.shot_kg.items() if model.parts[h].link == link)
        bought = model.link_mass_kg(link) - printed - shot
        x, y, z = link_mass_properties(model, link).centre_mm
        lines.append(
            f"{label}: printed {printed * 1000:.0f} g + bought {bought * 1000:.0f} g + shot "
            f"{shot * 1000:.0f} g = {model.link_mass_kg(link):.3f} kg (target {target} kg); "
            f"centre of mass ({x:.1f}, {y:.1f}, {z:.1f}) mm"
        )
    sources = sorted({pp.mass.source for pp in model.parts.values()})
    lines.append(
        "shot: "
        + ", ".join(f"{k} {v * 1000:.0f} g" for k, v in model.shot_kg.items())
        + f"; printed masses from: {', '.join(sources)}"
    )
    return "\n".join(lines)
