"""meta.json: written atomically (temp file, fsync, rename), so a reader never sees half of it."""

from __future__ import annotations

import dataclasses
import enum
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from dummyarm.errors import DummyarmError

FORMAT = 1


def write(path: str | os.PathLike[str], doc: dict[str, Any]) -> None:
    """Replace `path` with `doc` as JSON; on failure the previous file stays as it was."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=2, sort_keys=True, default=_jsonable)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        tmp.replace(p)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise


def read(path: str | os.PathLike[str]) -> dict[str, Any]:
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DummyarmError(f"{p} not found: not a capture session") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DummyarmError(f"{p} is not readable JSON: {e}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise DummyarmError(f"{p}: not a dummyarm session (format {doc.get('format')!r}, expected {FORMAT})")
    return doc


def _jsonable(value: Any) -> Any:
    """numpy scalars and arrays, tuples of them, paths and dataclasses, for device info."""
    if isinstance(value, (np.ndarray, np.generic)):
        return value.tolist()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)  # its fields, not its ClassVars (a frame's TYPE, layout)
    if isinstance(value, (Path, bytes)):
        return str(value) if isinstance(value, Path) else value.hex()
    if isinstance(value, enum.Enum):
        return value.name
    return repr(value)
