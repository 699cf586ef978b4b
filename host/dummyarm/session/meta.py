"""meta.json: written atomically (temp file, rename), so a reader never sees half of it, and its
last write fsync'ed;
with room kept for its last write (`ReservedMeta`), so a full disk still leaves one that says
what happened; read back with every field it holds checked (`dummyarm.session.meta_check`)."""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import errno
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from dummyarm.errors import DummyarmError
from dummyarm.session.meta_check import check

FORMAT = 1


def write(path: str | os.PathLike[str], doc: dict[str, Any], *, durable: bool = True) -> None:
    """Replace `path` with `doc` as JSON; on failure the previous file stays as it was.

    `durable` fsyncs before the rename. A capture's periodic writes leave it out: on a loaded disk
    one fsync stalled the capture loop for 11 s (and its streams then looked silent); the rename
    alone keeps them whole for every reader, and only the last write must outlive a power cut."""
    replace_text(path, json.dumps(doc, indent=2, sort_keys=True, default=_jsonable) + "\n", durable=durable)


def replace_text(path: str | os.PathLike[str], text: str, *, durable: bool = True) -> None:
    """Replace `path` with `text` through a temp file and a rename; fsync'ed first if `durable`."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            if durable:
                f.flush()
                os.fsync(f.fileno())
        tmp.replace(p)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise


# Room kept beside meta.json for its last write. A session's meta.json stays far below it: 200
# events and 200 quarantined samples per stream are listed at most, some 60 KB.
RESERVE_BYTES = 1 << 20
_NO_SPACE = (errno.ENOSPC, errno.EDQUOT)


def no_space(e: OSError) -> bool:
    return e.errno in _NO_SPACE


class ReservedMeta:
    """meta.json whose last write cannot be refused for want of space.

    At the start a file of RESERVE_BYTES is allocated beside it (`meta.json.reserve`); when the
    last write finds the disk full, the reserve is given up for it. Periodic writes do not touch
    it: one that fails ends the capture, whose last write then has the room. Allocating it is the
    first write of a session, so a disk full from the start is refused before any file exists.
    """

    def __init__(self, path: Path, reserve_bytes: int = RESERVE_BYTES) -> None:
        self.path = path
        self.reserve = path.with_name(path.name + ".reserve")
        # Under a file-size limit a file larger than the limit is refused; meta.json stays below it.
        reserve_bytes = min(reserve_bytes, _file_size_limit())
        try:
            with open(self.reserve, "wb") as f:
                _allocate(f, reserve_bytes)
        except OSError as e:
            self.reserve.unlink(missing_ok=True)
            if no_space(e):
                raise DummyarmError(
                    f"no space left on the disk of {path.parent}: a capture needs at least "
                    f"{reserve_bytes // 1024} KiB free to start; free some space"
                ) from None
            raise

    def write(self, doc: dict[str, Any], *, last: bool = False) -> None:
        try:
            write(self.path, doc, durable=last)
        except OSError as e:
            if not (last and no_space(e) and self.reserve.exists()):
                raise
            self.reserve.unlink()
            write(self.path, doc)
        if last:
            self.release()

    def release(self) -> None:
        with contextlib.suppress(OSError):
            self.reserve.unlink(missing_ok=True)


def _file_size_limit() -> int:
    """RLIMIT_FSIZE (the `ulimit -f` of a shell) in bytes where there is one."""
    try:
        import resource  # not on Windows
    except ImportError:
        return RESERVE_BYTES
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    return RESERVE_BYTES if soft == resource.RLIM_INFINITY else soft


def _allocate(f: Any, n: int) -> None:
    """Make `f` own n bytes of disk: posix_fallocate where the system has it (Linux, BSD), else
    by writing zeros (macOS, Windows, file systems that do not support it)."""
    if hasattr(os, "posix_fallocate"):
        try:
            os.posix_fallocate(f.fileno(), 0, n)
            return
        except OSError as e:
            if e.errno not in (errno.EOPNOTSUPP, errno.EINVAL):
                raise
    block = bytes(min(n, 1 << 16))
    for start in range(0, n, len(block) or 1):
        f.write(block[: n - start])
    f.flush()
    os.fsync(f.fileno())


def read(path: str | os.PathLike[str]) -> dict[str, Any]:
    """meta.json as a dict, every field checked; DummyarmError naming the first that is wrong."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DummyarmError(f"{p} not found: not a capture session") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise DummyarmError(f"{p} is not readable JSON: {e}") from None
    if not isinstance(doc, dict):
        raise DummyarmError(f"{p}: not a dummyarm session (a JSON {type(doc).__name__}, not an object)")
    if doc.get("format") != FORMAT:
        raise DummyarmError(f"{p}: not a dummyarm session (format {doc.get('format')!r}, expected {FORMAT})")
    problem = check(doc)
    if problem is not None:
        raise DummyarmError(f"{p}: {problem}")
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
