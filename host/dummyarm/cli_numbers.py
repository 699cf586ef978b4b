"""Numeric command-line options, checked as they are parsed: finite and in range, or a one-line
error naming the option, before any port, socket or directory exists (argparse exits 2)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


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
