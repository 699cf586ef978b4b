"""What the firmware can put in a SAMPLE, so the host can tell a sample it never could send.

A frame that passed its CRC is what arrived as the sender framed it, not proof that the dummyarm
firmware sampled it: a foreign or faulty firmware, or a bench tool writing to the port, frames
values the sampler cannot produce. The sampler (firmware/src/sampler.cpp) sends `adc_bits`
10, 11 or 12 (x1, x4, x16 oversampling; `da_adc_bits` in firmware/lib/dalink), and each count is
the sum of `oversampling` 10-bit conversions shifted right by 0, 1 or 2, so at most
1023 << (adc_bits - 10). Such samples are refused as ground truth and counted by reason
(`REASONS`); their raw frame is recorded like any other.
"""

from __future__ import annotations

from dummyarm.dummy.firmware_constants import DA_ADC_BITS_X1, DA_ADC_BITS_X4, DA_ADC_BITS_X16
from dummyarm.dummy.protocol.frames import Sample

ADC_MAX = 1023  # the ATmega2560's converter: 10 bits
MAX_COUNTS = {
    bits: ADC_MAX << (bits - DA_ADC_BITS_X1) for bits in (DA_ADC_BITS_X1, DA_ADC_BITS_X4, DA_ADC_BITS_X16)
}

# stats key -> what it means, for meta.json's problems
REASONS = {
    "impossible_adc_bits": f"adc_bits other than {', '.join(map(str, MAX_COUNTS))}",
    "impossible_counts": "a count above the converter's range (1023 << (adc_bits - 10))",
}


def impossible(frame: Sample) -> str | None:
    """The key in `REASONS` for why the firmware cannot have sent `frame`, or None."""
    top = MAX_COUNTS.get(frame.adc_bits)
    if top is None:
        return "impossible_adc_bits"
    if max(frame.adc) > top:
        return "impossible_counts"
    return None


def describe(stats: dict[str, int]) -> str | None:
    """One line for the refused samples counted in a link's `stats`, or None when there were none."""
    found = [(stats.get(key, 0), text) for key, text in REASONS.items() if stats.get(key, 0)]
    if not found:
        return None
    total = sum(n for n, _ in found)
    parts = "; ".join(f"{n} with {text}" for n, text in found)
    return f"{total} samples the firmware cannot send, refused as ground truth (kept raw only): {parts}"
