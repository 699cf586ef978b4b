"""Slice printed parts with a real slicer (PrusaSlicer's command line) and read back what the
G-code says it uses: filament length, volume and mass, and the estimated print time.

`prusa-slicer --export-gcode --load hardware/print.ini -o PART.gcode PART.stl` per part, two at a
time; PrusaSlicer writes its totals as comments at the end of the G-code.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from dummyarm.errors import DummyarmError

SLICERS = {"prusa": "prusa-slicer"}
PARALLEL_SLICES = 2
SLICE_TIMEOUT_S = 900
TAIL_BYTES = 64 * 1024  # the totals are in the last few kB of the G-code
DURATION = re.compile(r"(?:(\d+)d)?\s*(?:(\d+)h)?\s*(?:(\d+)m)?\s*(?:(\d+)s)?")


@dataclass(frozen=True)
class Sliced:
    mass_kg: float
    filament_mm: float
    volume_mm3: float
    print_time_s: float
    gcode: Path


def slicer_program(name: str) -> str:
    """The executable of slicer `name`, or a one-line error saying how to install it."""
    if name not in SLICERS:
        raise DummyarmError(f"unknown slicer {name!r}; known: {', '.join(SLICERS)}")
    exe = shutil.which(SLICERS[name])
    if exe is None:
        raise DummyarmError(
            f"{SLICERS[name]} is not installed: apt-get install prusa-slicer (tools/deps.sh installs it)"
        )
    return exe


def slicer_version(name: str) -> str:
    out = subprocess.run([slicer_program(name), "--help"], capture_output=True, text=True, check=False)
    first = next((line for line in out.stdout.splitlines() if line.startswith("PrusaSlicer-")), "")
    return first.split(" ")[0] or SLICERS[name]


def _seconds(text: str) -> float:
    m = DURATION.fullmatch(text.strip())
    if m is None or not any(m.groups()):
        raise ValueError(text)
    d, h, mi, s = (int(g or 0) for g in m.groups())
    return ((d * 24 + h) * 60 + mi) * 60 + s


def read_gcode_totals(gcode: Path) -> Sliced:
    """Filament and time from PrusaSlicer's closing comments."""
    with gcode.open("rb") as f:
        f.seek(max(0, gcode.stat().st_size - TAIL_BYTES))
        tail = f.read().decode("utf-8", "replace")
    found = dict(re.findall(r"^; ([^=\n]+?) = ([^\n]*)$", tail, re.MULTILINE))
    try:
        return Sliced(
            mass_kg=float(found["filament used [g]"]) / 1000,
            filament_mm=float(found["filament used [mm]"]),
            volume_mm3=float(found["filament used [cm3]"]) * 1000,
            print_time_s=_seconds(found["estimated printing time (normal mode)"]),
            gcode=gcode,
        )
    except (KeyError, ValueError):
        raise DummyarmError(f"{gcode.name}: no filament and time totals in the G-code") from None


def slice_parts(
    stls: dict[str, Path], config: Path, out: Path, slicer: str = "prusa", cache: Path | None = None
) -> dict[str, Sliced]:
    """Slice every STL (name -> path) with `config`, writing out/NAME.gcode. With a `cache`
    folder, the totals of an STL already sliced with the same config and slicer are read from
    there instead (no G-code is written for those: for checks that need the numbers only)."""
    exe = slicer_program(slicer)
    version = slicer_version(slicer) if cache is not None else ""

    def one(name: str) -> tuple[str, Sliced]:
        key = None
        if cache is not None:
            digest = hashlib.sha256(stls[name].read_bytes() + config.read_bytes() + version.encode())
            key = cache / f"{digest.hexdigest()}.json"
            if key.exists():
                return name, Sliced(**json.loads(key.read_text(encoding="utf-8")) | {"gcode": Path()})
        name, result = _slice_one(exe, slicer, name, stls[name], config, out)
        if key is not None:
            cache.mkdir(parents=True, exist_ok=True)
            fields = {k: v for k, v in dataclasses.asdict(result).items() if k != "gcode"}
            key.write_text(json.dumps(fields), encoding="utf-8")
        return name, result

    with ThreadPoolExecutor(PARALLEL_SLICES) as pool:
        return dict(pool.map(one, stls))


def _slice_one(exe: str, slicer: str, name: str, stl: Path, config: Path, out: Path) -> tuple[str, Sliced]:
    gcode = out / f"{name}.gcode"
    cmd = [exe, "--export-gcode", "--load", str(config), "-o", str(gcode), str(stl)]
    try:
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=SLICE_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        raise DummyarmError(f"{name}: {SLICERS[slicer]} did not finish in {SLICE_TIMEOUT_S} s") from None
    if run.returncode != 0 or not gcode.exists():
        last = (run.stderr.strip() or run.stdout.strip() or "no output").splitlines()[-1]
        raise DummyarmError(f"{name}: {SLICERS[slicer]} failed: {last}")
    return name, read_gcode_totals(gcode)
