"""`dummyarm reproduce --out DIR`: Table 1 and Figs. 4-6 of the paper, from the twin."""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from dummyarm.cli_numbers import number
from dummyarm.errors import DummyarmError
from dummyarm.reproduce.experiments import REPRODUCE_SPEED_FRACTION


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("reproduce", help="run the paper's six experiments in the twin and compare")
    p.add_argument("--out", required=True, type=Path, help="output directory (created)")
    p.add_argument(
        "--workers",
        type=number(1, 64, integer=True),
        default=min(2, os.cpu_count() or 1),
        help="parallel experiments",
    )
    p.add_argument(
        "--seed",
        type=number(0, integer=True),
        default=0,
        help="noise seed; experiment k uses seed + k (default 0)",
    )
    p.add_argument(
        "--speed-fraction",
        type=float,  # checked (0, 1] by check_speed_fraction before anything starts
        default=REPRODUCE_SPEED_FRACTION,
        help=f"robot joint speed limit as a fraction of the maximum (default {REPRODUCE_SPEED_FRACTION:g}; "
        "the paper: 0.025; docs/reproduction.md says why)",
    )
    p.add_argument(
        "--identify",
        default="3",
        metavar="EXPS",
        help="experiments to run `dummyarm identify --twin` on, e.g. 3, 1,4 or all; none to skip (default 3)",
    )
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")
    p.set_defaults(func=_run)


def _identify_experiments(text: str) -> tuple[int, ...]:
    if text == "none":
        return ()
    if text == "all":
        return (1, 2, 3, 4, 5, 6)
    try:
        exps = tuple(int(v) for v in text.split(","))
    except ValueError:
        exps = (0,)
    if not all(1 <= e <= 6 for e in exps):
        raise DummyarmError(
            f"--identify takes experiment numbers 1..6 (e.g. 3 or 1,4), all or none; got {text!r}"
        )
    return exps


def _run(args: argparse.Namespace) -> int:
    from dummyarm.reproduce import figures, ls_row, table
    from dummyarm.reproduce.experiments import EXPERIMENTS, run_all
    from dummyarm.robot.lbr_application import check_speed_fraction

    if args.workers < 1:
        raise DummyarmError(f"--workers must be 1 or more; got {args.workers}")
    speed = check_speed_fraction(args.speed_fraction)  # before the output directory and the workers
    identify_exps = _identify_experiments(args.identify)
    out: Path = args.out
    if out.is_dir() and any(out.iterdir()) and not args.force:
        raise DummyarmError(f"{out} is not empty; choose another --out or pass --force to overwrite it")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise DummyarmError(f"cannot create {out}: {e.strerror}") from None
    t0 = time.perf_counter()
    results = run_all(out / "sessions", workers=args.workers, speed_fraction=speed, seed=args.seed)
    rows = [row for r in results for row in r.rows]
    extra = {
        "speed_fraction": speed,
        "wall_s": {r.exp: round(r.wall_s, 2) for r in results},
        "sim_s": {r.exp: round(r.sim_s, 2) for r in results},
        "sessions": {r.exp: str(r.session_dir) for r in results},
    }
    table.write_json(rows, out / "table1.json", extra)
    md = (
        "# Table 1 in the twin (paper's values in parentheses)\n\n"
        + table.markdown(rows)
        + "\nMean signed length errors (paper's in parentheses):\n\n"
        + table.summary(rows)
    )
    paths = {r.exp: r.paths for r in results}
    md += (
        "\n## LS with the dummy's joint friction and wrist damper (params.toml), path features\n\n"
        + ls_row.markdown(paths, rows, table.paper_rows())
    )
    (out / "table1.md").write_text(md, encoding="utf-8")
    lengths = {exp: (l1, l2) for exp, l1, l2 in EXPERIMENTS}
    figures.fig4(paths[1], out / "fig4_grasp_path.png")
    figures.fig5(paths[1], out / "fig5_elbow_and_joints.png")
    six = [(e, *lengths[e], paths[e]) for e in sorted(paths)]
    figures.fig6(six, out / "fig6_paths.png")
    figures.rerun_recording(six, out / "reproduction.rrd")
    (out / "paths.json").write_text(json.dumps({str(k): v for k, v in paths.items()}), encoding="utf-8")
    if identify_exps:
        from dummyarm.reproduce import identify_row

        id_rows = identify_row.run(out / "sessions", identify_exps)
        md += (
            "\n## identify (the active motion, at the paper's 2.5 % of joint speed): the host lifts and "
            "stops once l_h1 and the shoulder are within +-5 mm\n\n" + identify_row.markdown(id_rows)
        )
        (out / "table1.md").write_text(md, encoding="utf-8")
        (out / "identify.json").write_text((out / "sessions" / "identify.json").read_text(), encoding="utf-8")
    print(md)
    elapsed = time.perf_counter() - t0
    print(f"{out}: table1.json, table1.md, fig4-6 PNG and SVG, reproduction.rrd, sessions/ ({elapsed:.0f} s)")
    return 0
