"""Regenerate host/dummyarm/twin/dummy_inertials.json: the twin's humerus, forearm and hand
masses, centres of mass and inertias from the CAD (needs the hardware extra, build123d), at the
paper's six sizes and the two corners of the size range."""

from __future__ import annotations

import json
from pathlib import Path

from dummyarm.hardware.massprops import twin_inertials
from dummyarm.hardware.model import build_model
from dummyarm.hardware.paper_set import RANGE_CORNERS_MM, paper_models
from dummyarm.params import load

OUT = Path(__file__).resolve().parents[1] / "host" / "dummyarm" / "twin" / "dummy_inertials.json"


def main() -> None:
    params = load()
    models = paper_models(params) | {s: build_model(params.with_lengths(*s)) for s in RANGE_CORNERS_MM}
    OUT.write_text(json.dumps(twin_inertials(models), indent=1) + "\n", encoding="utf-8")
    print(OUT)


if __name__ == "__main__":
    main()
