"""`dummyarm decode FILE`: raw serial bytes in, one JSON object per frame out.

Samples and the other frames go to stdout; every rejected frame, every seq gap and every sample
the firmware cannot send (it then carries "impossible": the reason) goes to stderr, with a summary
of the counts at the end. A rejected frame is never printed as a sample.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections import Counter
from typing import IO, Any

from dummyarm.dummy.protocol.deframer import Accepted, Deframer
from dummyarm.dummy.protocol.frames import Decoded, Sample
from dummyarm.dummy.protocol.plausible import REASONS, impossible
from dummyarm.dummy.protocol.sequence import SeqTracker
from dummyarm.errors import DummyarmError

CHUNK_BYTES = 1 << 16


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "decode",
        help="decode a raw serial capture of the dummy into JSON lines",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", help="raw bytes captured from the serial line ('-' reads stdin)")
    p.set_defaults(func=run)


def frame_json(decoded: Decoded | Accepted) -> dict[str, Any]:
    """A decoded frame as a JSON-able dict: `type`, `seq`, then the frame's fields."""
    fields = {f.name: getattr(decoded.frame, f.name) for f in dataclasses.fields(decoded.frame)}
    return {"type": decoded.type_name, "seq": decoded.seq, **fields}


def decode_stream(source: IO[bytes], out: IO[str], err: IO[str]) -> Counter[str]:
    """Decode `source` to JSON lines on `out`; report problems on `err`; return the counts."""
    deframer = Deframer()
    seqs = SeqTracker()
    counts: Counter[str] = Counter()
    index = 0  # frames and rejects so far, to locate a problem in the stream
    dumps = json.dumps
    while chunk := source.read(CHUNK_BYTES):
        lines = []
        for item in deframer.feed(chunk):
            index += 1
            if not isinstance(item, Accepted):
                counts["rejected"] += 1
                counts[item.code.name] += 1
                print(f"frame #{index}: rejected ({item.error})", file=err)
                continue
            decoded = item
            counts[decoded.type_name] += 1
            line = frame_json(decoded)
            if isinstance(decoded.frame, Sample) and (reason := impossible(decoded.frame)) is not None:
                counts["impossible"] += 1
                line["impossible"] = reason
                print(f"frame #{index}: a SAMPLE the firmware cannot send ({REASONS[reason]})", file=err)
            if isinstance(decoded.frame, Sample):
                lost = seqs.update(decoded.seq)
                if lost:
                    counts["gaps"] += 1
                    counts["lost_samples"] += lost
                    print(
                        f"frame #{index}: seq gap, {lost} sample(s) lost before seq {decoded.seq}", file=err
                    )
            lines.append(dumps(line))
        if lines:
            out.write("\n".join(lines) + "\n")
    if deframer.pending_bytes:
        counts["truncated_bytes"] = deframer.pending_bytes
        print(f"end: {deframer.pending_bytes} byte(s) of an unfinished frame", file=err)
    return counts


def summary(counts: Counter[str]) -> str:
    frames = sum(v for k, v in counts.items() if k.isupper() and k not in _ERROR_NAMES)
    parts = [f"{frames} frames ({counts['SAMPLE']} samples)"]
    errors = ", ".join(f"{k} {counts[k]}" for k in sorted(_ERROR_NAMES) if counts[k])
    parts.append(f"{counts['rejected']} rejected" + (f" ({errors})" if errors else ""))
    parts.append(f"{counts['gaps']} seq gaps ({counts['lost_samples']} samples lost)")
    if counts["impossible"]:
        parts.append(f"{counts['impossible']} samples the firmware cannot send")
    if counts["truncated_bytes"]:
        parts.append(f"{counts['truncated_bytes']} trailing bytes")
    return "decode: " + "; ".join(parts)


_ERROR_NAMES = frozenset(
    ("BAD_CRC", "BAD_LENGTH", "UNKNOWN_TYPE", "OUT_OF_RANGE", "BAD_VERSION", "TOO_LONG", "BAD_COBS")
)


def run(args: argparse.Namespace) -> int:
    if args.file == "-":
        counts = decode_stream(sys.stdin.buffer, sys.stdout, sys.stderr)
    else:
        try:
            source = open(args.file, "rb")  # noqa: SIM115 - closed below, errors mapped here
        except OSError as e:
            raise DummyarmError(f"cannot read {args.file}: {e.strerror or e}") from None
        with source:
            try:
                counts = decode_stream(source, sys.stdout, sys.stderr)
            except OSError as e:
                raise DummyarmError(f"reading {args.file} failed: {e.strerror or e}") from None
    print(summary(counts), file=sys.stderr)
    return 0
