"""docs/foxglove-layout.json's message paths, resolved on decoded messages as Foxglove would."""

from __future__ import annotations

import json
import re
from pathlib import Path

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json"


def message_paths() -> list[str]:
    """Every plotted path (`/topic.field.sub[i]`) and the topics the other panels read."""
    doc = json.loads(LAYOUT.read_text())
    paths = []
    for panel_id, config in doc["configById"].items():
        if panel_id.startswith("Plot!"):
            paths += [p["value"] for p in config["paths"]]
        elif panel_id.startswith("RosOut!"):
            paths.append(config["topicToRender"] + ".msg")
        elif panel_id.startswith("3D!"):
            paths += [layer["topic"] + ".data" for layer in config["layers"].values() if layer.get("topic")]
    return paths


def split(path: str) -> tuple[str, list[str | int]]:
    topic, _, rest = path.partition(".")
    steps: list[str | int] = []
    for part in rest.split("."):
        name, *indices = re.split(r"\[|\]\[|\]", part.rstrip("]"))
        steps.append(name)
        steps += [int(i) for i in indices if i]
    return topic, steps


def resolve(message: object, steps: list[str | int]) -> object:
    value = message
    for step in steps:
        value = value[step] if isinstance(step, int) else getattr(value, step)
    return value
