"""`dummyarm hardware build`: the printable dummy for any arm size in range."""

from __future__ import annotations

import argparse
from pathlib import Path

from dummyarm import params as hw_params
from dummyarm.cli_numbers import number
from dummyarm.errors import DummyarmError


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
    b.add_argument("--out", type=Path, help="output folder")
    b.add_argument(
        "--paper-set", type=Path, metavar="DIR", help="write the paper's six configurations' STL set into DIR"
    )
    b.add_argument(
        "--params",
        type=Path,
        help="hardware parameter file (default: $DUMMYARM_PARAMS, else the packaged params.toml)",
    )
    b.set_defaults(func=run_build)


def run_build(args: argparse.Namespace) -> int:
    p = hw_params.load(args.params)
    for option, folder in (("--out", args.out), ("--paper-set", args.paper_set)):
        if folder is not None and folder.exists() and not folder.is_dir():  # refuse before the CAD
            raise DummyarmError(f"{option} {folder} exists and is not a folder")
    if args.paper_set is not None:
        if args.out or args.l1 is not None or args.l2 is not None:
            raise DummyarmError("--paper-set writes fixed sizes; do not combine it with --l1/--l2/--out")
        from dummyarm.hardware.paper_set import write_paper_set

        for name in write_paper_set(p, args.paper_set):
            print(args.paper_set / name)
        return 0
    if args.out is None:
        raise DummyarmError("say where to write the files: --out DIR")
    from dummyarm.hardware.export import build_dir
    from dummyarm.hardware.model import build_model

    model = build_model(p.with_lengths(args.l1, args.l2))
    for name in build_dir(model, args.out):
        print(args.out / name)
    print(
        f"upper arm {model.link_mass_kg('upper_arm'):.3f} kg (m1 {p.m1_kg}), "
        f"forearm and hand {model.link_mass_kg('forearm'):.3f} kg (m2 {p.m2_kg}); shot: "
        + ", ".join(f"{k} {v * 1000:.0f} g" for k, v in model.shot_kg.items())
    )
    return 0
