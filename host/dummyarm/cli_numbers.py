"""Numeric command-line options, checked as they are parsed: finite and in range, or a one-line
error naming the option, before any port, socket or directory exists (argparse exits 2).
The vector, address and axis options every command shares are read here too."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from dummyarm.errors import DummyarmError


def number(
    low: float | None = None,
    high: float | None = None,
    *,
    above: bool = False,
    integer: bool = False,
    unit: str = "",
) -> Callable[[str], float]:
    """An argparse `type`: a finite number (an integer if `integer`) in [low, high]; `above`
    makes low exclusive. "inf" and "nan" are refused: a duration of inf has no end to finalise."""
    unit_text = f" {unit}" if unit else ""
    if low is not None and high is not None:
        wanted = (
            f"{'above' if above else 'from'} {low:g} {'to' if not above else 'and up to'} {high:g}{unit_text}"
        )
    elif low is not None:
        wanted = f"{'above' if above else 'at least'} {low:g}{unit_text}"
    elif high is not None:
        wanted = f"at most {high:g}{unit_text}"
    else:
        wanted = "finite"
    kind = "a whole number" if integer else "a number"

    def parse(text: str) -> float:
        try:
            value = int(text, 0) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {kind} {wanted}; got {text!r}") from None
        bad = not math.isfinite(value)
        bad = bad or (low is not None and (value <= low if above else value < low))
        bad = bad or (high is not None and value > high)
        if bad:
            raise argparse.ArgumentTypeError(f"must be {kind} {wanted}; got {text!r}")
        return value

    parse.__name__ = "integer" if integer else "number"  # argparse names the type in its messages
    return parse


def parse_vector(text: str, what: str) -> tuple[float, float, float]:
    """Option `what` as three numbers X,Y,Z."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise DummyarmError(f"{what} must be three numbers X,Y,Z; got {text!r}")
    return values  # type: ignore[return-value]


def parse_fri_address(text: str) -> tuple[str, int]:
    """`--fri [HOST:]PORT` as (host, port); no host: every interface."""
    host, _, port_text = text.rpartition(":")
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not 1 <= port <= 65535:
        raise DummyarmError(
            f"--fri takes [HOST:]PORT with PORT 1..65535, e.g. 30200 or 192.170.10.1:30200; got {text!r}"
        )
    return host or "0.0.0.0", port


def parse_forearm_axis(text: str) -> tuple[float, float, float]:
    """`--forearm-axis X,Y,Z`: a nonzero direction of the TCP frame."""
    axis = parse_vector(text, "--forearm-axis")
    norm = math.hypot(*axis)
    if not math.isfinite(norm) or norm == 0.0:
        raise DummyarmError(f"--forearm-axis must be a nonzero direction X,Y,Z; got {text!r}")
    return axis
